"""The measurement behind the default ``scaling="similarity"`` (against ``"paper"``).

For each scaling, on the protocol's starts and goals (:func:`protocol_cases`):

- the single-demo DMP baseline: its end error and its *shape distance* to its own
  demonstration, ``min_s |b - s a|^2 / |b|^2`` over complex ``s`` (rotation and uniform
  scale, no reflection) of the centred trajectories as complex sequences ``a`` (demo) and
  ``b`` (generated): 0 for the same shape, 1 for no resemblance;
- CVAEDMP's full protocol (:func:`evaluate`) with that scaling, and the shape distance of
  its mean-latent trajectories to the task's first demonstration.

Run ``python -m cvae_dmp.evaluation.scaling --out results/scaling`` (writes ``.json`` and
``.md``).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cvae_dmp.data import Dataset
from cvae_dmp.dynamics import DMPConfig
from cvae_dmp.evaluation.baselines import SingleDemoDMP
from cvae_dmp.evaluation.protocol import evaluate, protocol_cases
from cvae_dmp.model import CVAEDMP

__all__ = ["compare_scalings", "shape_distance"]


def shape_distance(reference: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Shape distance of 2-D trajectories to a reference, up to rotation and scale.

    Parameters
    ----------
    reference : ndarray, shape (L, 2)
    y : ndarray, shape (n, L, 2)

    Returns
    -------
    ndarray, shape (n,)
        ``min_s |b - s a|^2 / |b|^2`` in ``[0, 1]`` for the centred complex sequences.
    """
    a = reference[:, 0] + 1j * reference[:, 1]
    b = y[..., 0] + 1j * y[..., 1]
    a, b = a - a.mean(), b - b.mean(-1, keepdims=True)
    s = (np.conj(a) * b).sum(-1) / np.vdot(a, a).real
    return (np.abs(b - s[:, None] * a) ** 2).sum(-1) / (np.abs(b) ** 2).sum(-1)


def compare_scalings(
    dataset: Dataset,
    scalings: Sequence[str] = ("similarity", "paper"),
    n_goals: int = 50,
    seed: int = 0,
) -> dict[str, Any]:
    """The measurements of the module docstring, per scaling and task.

    Parameters
    ----------
    dataset : Dataset
        2-D demonstrations.
    scalings : sequence of str
    n_goals : int
    seed : int

    Returns
    -------
    dict
        ``{scaling: {"single_demo_dmp": {task: {"end_error", "shape_distance"}},
        "cvae_dmp": report of evaluate with "shape_distance" added per task}}``.
    """
    cases = protocol_cases(dataset.task_names, dataset, n_goals, seed)
    out: dict[str, Any] = {}
    for scaling in scalings:
        dmp = DMPConfig(n_dims=dataset.n_dims, n_steps=dataset.n_steps, scaling=scaling)
        single = SingleDemoDMP(dmp).fit(dataset)
        model = CVAEDMP(dmp=dmp)
        report = evaluate(model, dataset, n_goals=n_goals, seed=seed)
        dmp_table = {}
        for task, case in cases.items():
            demo = dataset.of_task(task)[0]
            y = single.generate(task, case.start, case.goals).positions
            dmp_table[task] = {
                "end_error": float(np.linalg.norm(y[:, -1] - case.goals, axis=1).mean()),
                "shape_distance": float(shape_distance(demo, y).mean()),
            }
            mean = model.generate(task, case.start, case.goals, sample=False).positions
            report[task]["shape_distance"] = float(shape_distance(demo, mean).mean())
        out[scaling] = {"single_demo_dmp": dmp_table, "cvae_dmp": report}
    return out


def _markdown(result: dict[str, Any]) -> str:
    rows = [
        "| scaling | task | DMP end error | DMP shape distance | CVAE-DMP shape distance "
        "| CVAE-DMP via error | CVAE-DMP shape error |",
        "|---|---|---|---|---|---|---|",
    ]
    for scaling, tables in result.items():
        for task, dmp in tables["single_demo_dmp"].items():
            cvae = tables["cvae_dmp"][task]
            rows.append(
                f"| {scaling} | {task} | {dmp['end_error']:.3g} | {dmp['shape_distance']:.3g} "
                f"| {cvae['shape_distance']:.3g} | {cvae['via_error']:.3g} "
                f"| {cvae['shape_error']:.3g} |"
            )
    return "\n".join(rows) + "\n"


def main(argv: Sequence[str] | None = None) -> None:
    """Measure on the built-in digits 1 2 3 7 and write ``<out>.json`` and ``<out>.md``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/scaling")
    parser.add_argument("--goals", type=int, default=50)
    args = parser.parse_args(argv)
    result = compare_scalings(Dataset.builtin(digits=("1", "2", "3", "7")), n_goals=args.goals)
    base = Path(args.out)
    base.parent.mkdir(parents=True, exist_ok=True)
    base.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
    base.with_suffix(".md").write_text(_markdown(result))
    print(_markdown(result))


if __name__ == "__main__":
    main()
