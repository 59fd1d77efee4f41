"""The paper's evaluation protocol: end, via-point and shape errors, timing, spread.

Per task: start ``[0, 1]``, goals ``[1, 0] + 0.3 r`` for digits (``r`` standard normal,
``n_goals`` of them), the task's mean start and mean end ``+ 0.3 r`` for other tasks; the
via-point is the midpoint of the untuned trajectory shifted by ``-0.2`` in x. Baselines
(:mod:`cvae_dmp.evaluation.baselines`) run on the same starts and goals.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cvae_dmp._files import check_output, write_text
from cvae_dmp.data import DIGITS, Dataset
from cvae_dmp.dynamics import DMPConfig, via_point_distance
from cvae_dmp.model import CVAEDMP, ModelConfig
from cvae_dmp.model.augment import canonical_spread

if TYPE_CHECKING:
    from cvae_dmp.evaluation.baselines import Baseline

__all__ = [
    "METRICS",
    "ProtocolCase",
    "evaluate",
    "evaluate_baseline",
    "markdown",
    "protocol_cases",
    "protocol_via_points",
    "spread_ratio",
    "task_anchor",
    "task_names",
    "write_report",
]

#: The per-task metrics of :func:`evaluate`, in table order. ``via_error`` and
#: ``shape_error`` are means over the trajectories, with their median, 95th percentile and
#: maximum beside them; ``via_missed`` counts the trajectories with a via-point error above
#: the fine-tune tolerance.
METRICS: tuple[str, ...] = (
    "end_error",
    "end_error_tuned",
    "via_error",
    "via_error_median",
    "via_error_p95",
    "via_error_max",
    "via_missed",
    "shape_error",
    "shape_error_median",
    "shape_error_p95",
    "shape_error_max",
    "shape_mse",
    "finetune_s",
    "spread_ratio",
)

#: Keys of a report of :func:`evaluate` that are not tasks.
_REPORT_KEYS = frozenset({"train", "baselines", "baseline_train_s"})

#: The paper's start and goal centre of the digit tasks (in 2-D).
DIGIT_START, DIGIT_GOAL = np.array([0.0, 1.0]), np.array([1.0, 0.0])


@dataclass(frozen=True)
class ProtocolCase:
    """The starts and random goals of one task.

    Attributes
    ----------
    start : ndarray, shape (n_goals, d)
    goals : ndarray, shape (n_goals, d)
    """

    start: np.ndarray
    goals: np.ndarray


def task_anchor(task: str, dataset: Dataset | None) -> tuple[np.ndarray, np.ndarray]:
    """The protocol's start and goal centre of a task (see :func:`protocol_cases`).

    Parameters
    ----------
    task : str
    dataset : Dataset or None
        Needed for a task that is not a digit.

    Returns
    -------
    start, goal : ndarray, shape (d,)

    Raises
    ------
    ValueError
        For a non-digit task without a data set.
    """
    if task in DIGITS and (dataset is None or dataset.n_dims == 2):
        return DIGIT_START, DIGIT_GOAL
    if dataset is None:
        raise ValueError(f"task {task!r} is not a digit: its start and goal need the Dataset")
    demos = dataset.of_task(task)
    return demos[:, 0].mean(0), demos[:, -1].mean(0)


def protocol_cases(
    tasks: Sequence[str], dataset: Dataset | None, n_goals: int, seed: int
) -> dict[str, ProtocolCase]:
    """The protocol's starts and goals of each task (shared by CVAEDMP and the baselines).

    Digit tasks (``"0"`` ... ``"9"`` in 2-D) start at ``[0, 1]`` with goals ``[1, 0] + 0.3 r``;
    other tasks start at the mean start of their demonstrations with goals at their mean
    end ``+ 0.3 r`` (``r`` standard normal, drawn in task order from one generator).

    Parameters
    ----------
    tasks : sequence of str
    dataset : Dataset or None
        Needed for tasks that are not digits.
    n_goals : int
        Goals per task, at least 1.
    seed : int

    Returns
    -------
    dict
        Task name to :class:`ProtocolCase`.

    Raises
    ------
    ValueError
        For ``n_goals < 1`` or a non-digit task without a data set.
    """
    if n_goals < 1:
        raise ValueError(f"n_goals must be >= 1, got {n_goals}")
    rng = np.random.default_rng(seed)
    cases = {}
    for task in tasks:
        start, centre = task_anchor(task, dataset)
        goals = centre + 0.3 * rng.standard_normal((n_goals, start.shape[0]))
        cases[task] = ProtocolCase(np.tile(start, (n_goals, 1)), goals)
    return cases


def _spread_ratio(
    generate: Callable[[np.ndarray, np.ndarray], np.ndarray],
    demos: np.ndarray,
    dmp: DMPConfig,
    n_per_demo: int,
) -> float:
    """Spread of ``generate(start, goal)`` at the demos' starts and goals over theirs."""
    reference = canonical_spread(demos, dmp)
    if reference == 0.0:
        return float("nan")
    start = np.repeat(demos[:, 0], n_per_demo, 0)
    goal = np.repeat(demos[:, -1], n_per_demo, 0)
    return canonical_spread(generate(start, goal), dmp) / reference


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
        About 1 when the latent carries the demonstrations' variety, 0 when it collapsed
        (NaN for a task with a single demonstration).
    """
    return _spread_ratio(
        lambda start, goal: model.generate(task, start, goal, sample=True).positions,
        dataset.of_task(task),
        model.dmp,
        n_per_demo,
    )


def _distribution(name: str, values: np.ndarray) -> dict[str, float]:
    """Mean, median, 95th percentile and maximum of ``values`` ``(n,)`` as ``name``, ``name_*``."""
    return {
        name: float(values.mean()),
        f"{name}_median": float(np.median(values)),
        f"{name}_p95": float(np.percentile(values, 95)),
        f"{name}_max": float(values.max()),
    }


def _metrics(
    y: np.ndarray,
    y_tuned: np.ndarray,
    goals: np.ndarray,
    via: np.ndarray,
    seconds: float,
    tolerance: float,
) -> dict[str, float]:
    """The protocol's errors of untuned ``y`` and tuned ``y_tuned`` ``(n, L, d)``.

    The via-point error of a trajectory is the largest distance of its via-points ``(n, M,
    d)``, its shape error the mean distance of its points to the untuned ones; their
    distributions over the trajectories are reported, and the number of trajectories with
    a via-point error above ``tolerance``.
    """
    shape = np.linalg.norm(y_tuned - y, axis=2)
    via_error = via_point_distance(y_tuned, via).max(1)
    return {
        "end_error": float(np.linalg.norm(y[:, -1] - goals, axis=1).mean()),
        "end_error_tuned": float(np.linalg.norm(y_tuned[:, -1] - goals, axis=1).mean()),
        **_distribution("via_error", via_error),
        "via_missed": int((via_error > tolerance).sum()),
        **_distribution("shape_error", shape.mean(1)),
        "shape_mse": float(np.square(shape).mean()),
        "finetune_s": seconds / len(y),
    }


def protocol_via_points(y: np.ndarray) -> np.ndarray:
    """The protocol's via-point of each trajectory: its midpoint shifted by -0.2 in x.

    Parameters
    ----------
    y : ndarray, shape (n, L, d)
        Untuned trajectories.

    Returns
    -------
    ndarray, shape (n, 1, d)
    """
    shift = np.zeros(y.shape[2])
    shift[0] = -0.2
    return y[:, y.shape[1] // 2][:, None] + shift


def evaluate_baseline(
    baseline: Baseline,
    dataset: Dataset,
    cases: dict[str, ProtocolCase],
    dmp: DMPConfig,
    tolerance: float = ModelConfig.finetune_tolerance,
) -> tuple[float, dict[str, dict[str, float]]]:
    """Fit a baseline and run the protocol on the given cases.

    Parameters
    ----------
    baseline : Baseline
    dataset : Dataset
        Its training data (the demonstrations, not augmented).
    cases : dict
        :func:`protocol_cases` of the tasks, the same as CVAEDMP's.
    dmp : DMPConfig
        The frame of the spread ratio (CVAEDMP's).
    tolerance : float
        The via-point tolerance of ``via_missed`` (CVAEDMP's fine-tune tolerance).

    Returns
    -------
    train_s : float
        Seconds of ``baseline.fit``.
    report : dict
        Per task, the metrics of :data:`METRICS`.
    """
    begin = time.perf_counter()
    baseline.fit(dataset)
    train_s = time.perf_counter() - begin
    report = {}
    for task, case in cases.items():
        untuned = baseline.generate(task, case.start, case.goals)
        via = protocol_via_points(untuned.positions)
        begin = time.perf_counter()
        tuned = baseline.finetune(untuned, via)
        elapsed = time.perf_counter() - begin
        report[task] = _metrics(untuned.positions, tuned, case.goals, via, elapsed, tolerance)
        report[task]["spread_ratio"] = _spread_ratio(
            lambda start, goal, task=task: baseline.generate(task, start, goal, True).positions,
            dataset.of_task(task),
            dmp,
            10,
        )
    return train_s, report


def evaluate(
    model: CVAEDMP,
    dataset_or_tasks: Dataset | Sequence[str],
    n_goals: int = 50,
    seed: int = 0,
    sample: bool = True,
    progress: bool = False,
    baselines: Sequence[Baseline] = (),
) -> dict[str, Any]:
    """Run the protocol for every task; train the model first if it is not trained.

    Parameters
    ----------
    model : CVAEDMP
    dataset_or_tasks : Dataset or sequence of str
        A data set (needed for training, for the spread ratio, for the starts and goals of
        non-digit tasks and for baselines) or task names.
    n_goals : int
        Random goals per task.
    seed : int
        Seed of the goals (see :func:`protocol_cases`).
    sample : bool
        Sample the latents of the untuned trajectories (else the mean latent).
    progress : bool
        Show training progress.
    baselines : sequence of Baseline
        Unfitted baselines (:func:`~cvae_dmp.evaluation.baselines.make_baselines`), fitted
        on the data set and run on the same goals.

    Returns
    -------
    dict
        Per task name, the metrics of :data:`METRICS` (``finetune_s``: wall time of the
        batched fine-tune per trajectory, recovery included; ``via_missed``: trajectories
        with a via-point error above ``model.config.finetune_tolerance``; ``unconverged``:
        those the fine-tune flagged as not converged, via-point or end; ``spread_ratio``:
        NaN without a data set);
        ``"train": {"train_s": ...}`` when the model was trained here; with baselines,
        ``"baselines": {name: {task: metrics}}`` and ``"baseline_train_s": {name: s}``.

    Raises
    ------
    ValueError
        Without a data set where one is needed, or for ``n_goals < 1``.
    """
    report: dict[str, Any] = {}
    dataset = dataset_or_tasks if isinstance(dataset_or_tasks, Dataset) else None
    if dataset is None and baselines:
        raise ValueError("evaluate: baselines need a Dataset to be fitted on")
    tasks = dataset.task_names if dataset is not None else tuple(dataset_or_tasks)
    cases = protocol_cases(tasks, dataset, n_goals, seed)
    if model.network is None:
        if dataset is None:
            raise ValueError("evaluate: an untrained model needs a Dataset to train on")
        begin = time.perf_counter()
        model.fit(dataset, progress=progress)
        report["train"] = {"train_s": time.perf_counter() - begin}
    for task, case in cases.items():
        untuned = model.generate(task, case.start, case.goals, sample=sample)
        via = protocol_via_points(untuned.positions)
        begin = time.perf_counter()
        tuned = model.finetune(untuned, via_points=via)
        elapsed = time.perf_counter() - begin
        tolerance = model.config.finetune_tolerance
        positions = tuned.trajectories.positions
        report[task] = _metrics(untuned.positions, positions, case.goals, via, elapsed, tolerance)
        report[task]["unconverged"] = int((~tuned.converged).sum())
        report[task]["spread_ratio"] = (
            spread_ratio(model, dataset, task) if dataset else float("nan")
        )
    if baselines:
        tolerance = model.config.finetune_tolerance
        results = {
            b.name: evaluate_baseline(b, dataset, cases, model.dmp, tolerance) for b in baselines
        }
        report["baselines"] = {name: table for name, (_, table) in results.items()}
        report["baseline_train_s"] = {name: seconds for name, (seconds, _) in results.items()}
    return report


def _row(task: str, method: str, values: dict[str, float]) -> str:
    return f"| {task} | {method} | " + " | ".join(f"{values[m]:.3g}" for m in METRICS) + " |"


def write_report(report: dict[str, Any], path: str | os.PathLike) -> tuple[Path, Path]:
    """Write a report of :func:`evaluate` as ``<path>.json`` and ``<path>.md``.

    The Markdown is :func:`markdown`'s.

    Parameters
    ----------
    report : dict
    path : str or os.PathLike
        Path without suffix (a suffix is replaced).

    Returns
    -------
    (Path, Path)
        The JSON and Markdown files, each written atomically.

    Raises
    ------
    FileError
        If either path is not a regular file (a FIFO, a device, a folder): nothing is
        written.
    """
    base = Path(path)
    base.parent.mkdir(parents=True, exist_ok=True)
    json_path, md_path = base.with_suffix(".json"), base.with_suffix(".md")
    for output in (json_path, md_path):  # neither is written where one cannot be
        check_output(output)
    write_text(json_path, json.dumps(report, indent=2) + "\n")
    write_text(md_path, markdown(report))
    return json_path, md_path


def markdown(report: dict[str, Any]) -> str:
    """A report of :func:`evaluate` as a Markdown table and training times.

    The table has a row per task and method (CVAEDMP as ``cvae_dmp``, then the baselines).

    Parameters
    ----------
    report : dict

    Returns
    -------
    str
    """
    baselines = report.get("baselines", {})
    rows = ["| task | method | " + " | ".join(METRICS) + " |", "|---" * (len(METRICS) + 2) + "|"]
    for task in task_names(report):
        rows.append(_row(task, "cvae_dmp", report[task]))
        rows += [_row(task, name, table[task]) for name, table in baselines.items()]
    rows.append("")
    flagged = {task: report[task].get("unconverged") for task in task_names(report)}
    if flagged and None not in flagged.values():
        counts = ", ".join(f"{task}: {count}" for task, count in flagged.items())
        rows.append(f"Fine-tunes flagged as not converged (cvae_dmp), per task: {counts}")
    if "train" in report:
        rows.append(f"Training: {report['train']['train_s']:.2f} s (cvae_dmp)")
    times = report.get("baseline_train_s", {})
    rows += [f"Training: {seconds:.2f} s ({name})" for name, seconds in times.items()]
    return "\n".join(rows) + "\n"


def task_names(report: dict[str, Any]) -> list[str]:
    """The task keys of a report of :func:`evaluate`, in order.

    Parameters
    ----------
    report : dict

    Returns
    -------
    list of str
    """
    return [key for key in report if key not in _REPORT_KEYS]
