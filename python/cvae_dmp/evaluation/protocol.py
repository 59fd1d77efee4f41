"""The paper's evaluation protocol: end, via-point and shape errors, timing, spread.

Per task: start ``[0, 1]``, goals ``[1, 0] + 0.3 r`` (``r`` standard normal, ``n_goals`` of
them); the via-point is the midpoint of the untuned trajectory shifted by ``-0.2`` in x.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cvae_dmp.data import Dataset
from cvae_dmp.dynamics import via_point_distance
from cvae_dmp.model import CVAEDMP
from cvae_dmp.model.frame import to_canonical

__all__ = ["METRICS", "evaluate", "spread_ratio", "write_report"]

#: The per-task metrics of :func:`evaluate`, in table order.
METRICS: tuple[str, ...] = (
    "end_error",
    "end_error_tuned",
    "via_error",
    "shape_error",
    "shape_mse",
    "finetune_s",
    "spread_ratio",
)


def _spread(y: np.ndarray, model: CVAEDMP) -> float:
    """RMS distance to the mean trajectory in the canonical frame of each trajectory."""
    t = torch.from_numpy(y)
    canonical = to_canonical(t, t[:, 0], t[:, -1], model.dmp)
    return float((canonical - canonical.mean(0)).square().sum(-1).mean().sqrt())


def spread_ratio(model: CVAEDMP, dataset: Dataset, task: str, n_per_demo: int = 10) -> float:
    """Spread of generated trajectories over the spread of the demonstrations of a task.

    Both are the RMS distance to their mean trajectory, in the canonical frame (start 0,
    goal ``S^{-1} (g - y0)``), so the comparison does not depend on starts and goals; the
    generated ones use the demonstrations' starts and goals, ``n_per_demo`` each.

    Parameters
    ----------
    model : CVAEDMP
    dataset : Dataset
    task : str
    n_per_demo : int

    Returns
    -------
    float
        About 1 when the latent carries the demonstrations' variety, 0 when it collapsed.
    """
    demos = dataset.of_task(task)
    start = np.repeat(demos[:, 0], n_per_demo, 0)
    goal = np.repeat(demos[:, -1], n_per_demo, 0)
    generated = model.generate(task, start, goal, sample=True).positions
    return _spread(generated, model) / _spread(demos, model)


def evaluate(
    model: CVAEDMP,
    dataset_or_tasks: Dataset | Sequence[str],
    n_goals: int = 50,
    seed: int = 0,
    sample: bool = True,
    progress: bool = False,
) -> dict[str, dict[str, float]]:
    """Run the protocol for every task; train the model first if it is not trained.

    Parameters
    ----------
    model : CVAEDMP
    dataset_or_tasks : Dataset or sequence of str
        A data set (needed for training and for the spread ratio) or task names.
    n_goals : int
        Random goals per task.
    seed : int
        Seed of the goals.
    sample : bool
        Sample the latents of the untuned trajectories (else the mean latent).
    progress : bool
        Show training progress.

    Returns
    -------
    dict
        Per task name, the metrics of :data:`METRICS` (``finetune_s``: wall time of the
        batched fine-tune per trajectory; ``spread_ratio``: NaN without a data set), and
        ``"train": {"train_s": ...}`` when the model was trained here.
    """
    report: dict[str, dict[str, float]] = {}
    dataset = dataset_or_tasks if isinstance(dataset_or_tasks, Dataset) else None
    if model.network is None:
        if dataset is None:
            raise ValueError("evaluate: an untrained model needs a Dataset to train on")
        begin = time.perf_counter()
        model.fit(dataset, progress=progress)
        report["train"] = {"train_s": time.perf_counter() - begin}
    tasks = dataset.task_names if dataset is not None else tuple(dataset_or_tasks)
    rng = np.random.default_rng(seed)
    start = np.array([0.0, 1.0])
    for task in tasks:
        goals = np.array([1.0, 0.0]) + 0.3 * rng.standard_normal((n_goals, 2))
        untuned = model.generate(task, start, goals, sample=sample)
        y = untuned.positions
        via = y[:, y.shape[1] // 2][:, None] + np.array([-0.2, 0.0])
        begin = time.perf_counter()
        tuned = model.finetune(untuned, via_points=via)
        elapsed = time.perf_counter() - begin
        y_tuned = tuned.trajectories.positions
        shape = np.linalg.norm(y_tuned - y, axis=2)
        report[task] = {
            "end_error": float(np.linalg.norm(y[:, -1] - goals, axis=1).mean()),
            "end_error_tuned": float(np.linalg.norm(y_tuned[:, -1] - goals, axis=1).mean()),
            "via_error": float(via_point_distance(y_tuned, via).mean()),
            "shape_error": float(shape.mean()),
            "shape_mse": float(np.square(shape).mean()),
            "finetune_s": elapsed / n_goals,
            "spread_ratio": spread_ratio(model, dataset, task) if dataset else float("nan"),
        }
    return report


def write_report(report: dict[str, dict[str, Any]], path: str | os.PathLike) -> tuple[Path, Path]:
    """Write a report of :func:`evaluate` as ``<path>.json`` and ``<path>.md``.

    Parameters
    ----------
    report : dict
    path : str or os.PathLike
        Path without suffix (a suffix is replaced).

    Returns
    -------
    (Path, Path)
        The JSON and Markdown files.
    """
    base = Path(path)
    json_path, md_path = base.with_suffix(".json"), base.with_suffix(".md")
    json_path.write_text(json.dumps(report, indent=2) + "\n")
    rows = ["| task | " + " | ".join(METRICS) + " |", "|---" * (len(METRICS) + 1) + "|"]
    for task, values in report.items():
        if task != "train":
            rows.append(f"| {task} | " + " | ".join(f"{values[m]:.3g}" for m in METRICS) + " |")
    if "train" in report:
        rows.append(f"\nTraining: {report['train']['train_s']:.2f} s")
    md_path.write_text("\n".join(rows) + "\n")
    return json_path, md_path
