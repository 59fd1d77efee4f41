"""The paper's figures as PNG files (matplotlib's Agg canvas, no display needed).

1. ``augmentation.png``: demonstrations and their augmented samples, per task.
2. ``one_task_goals.png``: one task, one start, several goals, per task.
3. ``tasks_one_goal.png``: every task from one start to one goal.
4. ``via_point.png``: untuned and via-point fine-tuned trajectories, per task.
5. ``tradeoff.png``: the shape / via-point weights ``p1 / p3`` of the fine-tune: the tuned
   trajectories, and the via-point and shape errors against ``p1``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from cvae_dmp._files import write_atomically
from cvae_dmp.data import Dataset
from cvae_dmp.dynamics import via_point_distance
from cvae_dmp.evaluation.protocol import protocol_cases, protocol_via_points, task_anchor
from cvae_dmp.model import CVAEDMP, augment

__all__ = [
    "FIGURES",
    "figure_augmentation",
    "figure_one_task_goals",
    "figure_tasks_one_goal",
    "figure_tradeoff",
    "figure_via_point",
    "write_figures",
]

#: File names written by :func:`write_figures`, in order.
FIGURES: tuple[str, ...] = (
    "augmentation.png",
    "one_task_goals.png",
    "tasks_one_goal.png",
    "via_point.png",
    "tradeoff.png",
)

#: Shape weights ``p1`` of the trade-off figure (``p2 = 0.2``, ``p3 = 0.8 - p1``).
TRADEOFF_P1: tuple[float, ...] = (0.75, 0.6, 0.45, 0.3, 0.15, 0.05)


def _panels(n: int, title: str, size: float = 3.0) -> tuple[Figure, list[Axes]]:
    """A figure with ``n`` square panels in at most four columns."""
    cols = min(n, 4)
    rows = -(-n // cols)
    fig = Figure(figsize=(size * cols, size * rows + 0.5), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.suptitle(title)
    return fig, list(axes[:n])


def _style(ax: Axes, title: str) -> None:
    ax.set_title(title)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)


def _save(fig: Figure, path: str | os.PathLike) -> Path:
    """Writes ``fig`` to ``path`` (its folder created) atomically, in the suffix's format."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, lambda stream: fig.savefig(stream, dpi=100, format=path.suffix[1:]))
    return path


def figure_augmentation(
    model: CVAEDMP,
    dataset: Dataset,
    path: str | os.PathLike,
    n_demos: int = 3,
    n_samples: int = 10,
    seed: int = 0,
) -> Path:
    """Demonstrations (black) and samples of the model's augmentation (colour), per task.

    The augmentation is the model's: with ``augment_spread``, scaled to the variety of all
    demonstrations of the task (of which the first ``n_demos`` are drawn).

    Parameters
    ----------
    model : CVAEDMP
        A trained model (its DMP, ``augment_k`` and ``augment_spread``).
    dataset : Dataset
        The demonstrations, ``(B, L, 2)``.
    path : str or os.PathLike
    n_demos, n_samples : int
        Demonstrations per task and augmented samples of each.
    seed : int

    Returns
    -------
    Path
    """
    rng = np.random.default_rng(seed)
    cfg = model.config
    scaled = "" if cfg.augment_spread is None else ", shrunk to the demos' spread"
    fig, axes = _panels(
        len(dataset.task_names), f"Augmentation: w (1 + k eps), k = {cfg.augment_k}{scaled}"
    )
    for ax, task in zip(axes, dataset.task_names, strict=True):
        demos = dataset.of_task(task)
        labels = np.zeros(len(demos), dtype=np.int64)
        samples, source = augment(
            demos, model.dmp, n_samples, cfg.augment_k, rng, labels, cfg.augment_spread
        )
        for y, i in zip(samples, source, strict=True):
            if i < n_demos:
                ax.plot(*y.T, color=f"C{i}", lw=0.7, alpha=0.6)
        for y in demos[:n_demos]:
            ax.plot(*y.T, color="black", lw=1.6)
        _style(ax, f"task {task}")
    return _save(fig, path)


def _start_goal(ax: Axes, start: np.ndarray, goals: np.ndarray) -> None:
    ax.plot(*start, "ko", ms=6, label="start")
    ax.plot(*goals.T, "rx", ms=7, mew=2, label="goal")


def figure_one_task_goals(
    model: CVAEDMP,
    dataset: Dataset | None,
    path: str | os.PathLike,
    n_goals: int = 8,
    seed: int = 0,
) -> Path:
    """Each task generated from the protocol's start to ``n_goals`` of its random goals.

    Parameters
    ----------
    model : CVAEDMP
    dataset : Dataset or None
        Needed for non-digit tasks (their start and goal).
    path : str or os.PathLike
    n_goals : int
    seed : int
        Seed of the goals.

    Returns
    -------
    Path
    """
    cases = protocol_cases(model.task_names, dataset, n_goals, seed)
    fig, axes = _panels(len(cases), "One task, several goals (start o, goals x)")
    for ax, (task, case) in zip(axes, cases.items(), strict=True):
        y = model.generate(task, case.start, case.goals, sample=False).positions
        for i, trajectory in enumerate(y):
            ax.plot(*trajectory.T, color=f"C{i}", lw=1.2)
        _start_goal(ax, case.start[0], case.goals)
        _style(ax, f"task {task}")
    return _save(fig, path)


def figure_tasks_one_goal(
    model: CVAEDMP, dataset: Dataset | None, path: str | os.PathLike, n_samples: int = 3
) -> Path:
    """Every task from the first task's start to its goal centre, ``n_samples`` latents each.

    Parameters
    ----------
    model : CVAEDMP
    dataset : Dataset or None
        Needed for non-digit tasks.
    path : str or os.PathLike
    n_samples : int
        Sampled latents per task (thin lines) besides the mean latent (thick).

    Returns
    -------
    Path
    """
    start, goal = task_anchor(model.task_names[0], dataset)
    fig = Figure(figsize=(5.5, 5), layout="constrained")
    ax = fig.subplots()
    for i, task in enumerate(model.task_names):
        mean = model.generate(task, start, goal, sample=False).positions[0]
        ax.plot(*mean.T, color=f"C{i}", lw=2.2, label=f"task {task}")
        for y in model.generate(task, start, goal, n=n_samples).positions:
            ax.plot(*y.T, color=f"C{i}", lw=0.7, alpha=0.5)
    _start_goal(ax, start, goal[None])
    _style(ax, "Several tasks, one start and one goal")
    ax.legend(fontsize=8, loc="best")
    return _save(fig, path)


def figure_via_point(
    model: CVAEDMP,
    dataset: Dataset | None,
    path: str | os.PathLike,
    n_goals: int = 3,
    seed: int = 0,
) -> Path:
    """Untuned (dashed) and fine-tuned (solid) trajectories through the protocol's via-points.

    Parameters
    ----------
    model : CVAEDMP
    dataset : Dataset or None
        Needed for non-digit tasks.
    path : str or os.PathLike
    n_goals : int
        Goals per task.
    seed : int

    Returns
    -------
    Path
    """
    cases = protocol_cases(model.task_names, dataset, n_goals, seed)
    fig, axes = _panels(
        len(cases), "Via-point fine-tune (untuned: black --, tuned: colour, via-point *)"
    )
    for ax, (task, case) in zip(axes, cases.items(), strict=True):
        untuned = model.generate(task, case.start, case.goals, sample=False)
        y = untuned.positions
        via = protocol_via_points(y)
        tuned = model.finetune(untuned, via_points=via).trajectories.positions
        for i in range(len(y)):
            ax.plot(*tuned[i].T, "-", color=f"C{i}", lw=2.0, alpha=0.8)
            ax.plot(*y[i].T, "--", color="black", lw=1.0, zorder=3)
            ax.plot(*via[i, 0], "*", color=f"C{i}", ms=12, mec="black", zorder=4)
        _start_goal(ax, case.start[0], case.goals)
        _style(ax, f"task {task}")
    return _save(fig, path)


def figure_tradeoff(
    model: CVAEDMP,
    dataset: Dataset | None,
    path: str | os.PathLike,
    task: str | None = None,
    p1_values: Sequence[float] = TRADEOFF_P1,
    n_goals: int = 10,
    seed: int = 0,
) -> Path:
    """The fine-tune's shape weight ``p1`` against its via-point weight ``p3 = 0.8 - p1``.

    Left: one trajectory tuned with each ``p1``; right: the mean via-point and shape
    errors over ``n_goals`` goals against ``p1`` (``p2 = 0.2`` throughout).

    Parameters
    ----------
    model : CVAEDMP
    dataset : Dataset or None
        Needed for non-digit tasks.
    path : str or os.PathLike
    task : str, optional
        The first task by default.
    p1_values : sequence of float
        In ``[0, 0.8]``.
    n_goals : int
    seed : int

    Returns
    -------
    Path
    """
    task = model.task_names[0] if task is None else task
    case = protocol_cases((task,), dataset, n_goals, seed)[task]
    untuned = model.generate(task, case.start, case.goals, sample=False)
    y = untuned.positions
    via = protocol_via_points(y)
    fig = Figure(figsize=(10, 4.5), layout="constrained")
    left, right = fig.subplots(1, 2)
    left.plot(*y[0].T, "k--", lw=1.2, label="untuned")
    via_error, shape_error = [], []
    for i, p1 in enumerate(p1_values):
        tuner = model.with_config(finetune_weights=(p1, 0.2, 0.8 - p1))
        tuned = tuner.finetune(untuned, via_points=via).trajectories.positions
        via_error.append(float(via_point_distance(tuned, via).mean()))
        shape_error.append(float(np.linalg.norm(tuned - y, axis=2).mean()))
        left.plot(*tuned[0].T, color=f"C{i}", lw=1.4, label=f"p1={p1:.2f}, p3={0.8 - p1:.2f}")
    left.plot(*via[0, 0], "k*", ms=12, label="via-point")
    _style(left, f"task {task}: tuned for each p1 / p3 (zoom)")
    left.set_aspect("equal", adjustable="box")
    left.set_xlim(via[0, 0, 0] - 0.35, via[0, 0, 0] + 0.35)
    left.set_ylim(via[0, 0, 1] - 0.35, via[0, 0, 1] + 0.35)
    left.legend(fontsize=7, loc="best")
    right.plot(p1_values, via_error, "o-", label="via-point error")
    right.plot(p1_values, shape_error, "s-", label="shape error")
    right.set_yscale("log")
    right.set_xlabel("p1 (shape weight); p3 = 0.8 - p1, p2 = 0.2")
    right.set_ylabel(f"mean over {n_goals} goals (normalised units)")
    right.set_title("Trade-off")
    right.grid(alpha=0.3, which="both")
    right.legend()
    fig.suptitle("Fine-tune weights: shape (p1) against via-point (p3)")
    return _save(fig, path)


def write_figures(
    model: CVAEDMP, dataset: Dataset, out: str | os.PathLike, seed: int = 0
) -> list[Path]:
    """All five figures of :data:`FIGURES` into the folder ``out``.

    Parameters
    ----------
    model : CVAEDMP
        A trained model of 2-D trajectories.
    dataset : Dataset
        Demonstrations of the model's tasks (for the augmentation figure and the starts and
        goals of non-digit tasks).
    out : str or os.PathLike
        Created if missing.
    seed : int

    Returns
    -------
    list of Path

    Raises
    ------
    ValueError
        If the trajectories are not 2-D or the data set lacks a task of the model.
    """
    if model.dmp is None or model.dmp.n_dims != 2 or dataset.n_dims != 2:
        raise ValueError("figures: need a trained model and data of 2-D trajectories")
    missing = [t for t in model.task_names if t not in dataset.task_names]
    if missing:
        raise ValueError(f"figures: the data set has no task {missing} of the model")
    data = dataset.subset(model.task_names)
    out = Path(out)
    return [
        figure_augmentation(model, data, out / FIGURES[0], seed=seed),
        figure_one_task_goals(model, data, out / FIGURES[1], seed=seed),
        figure_tasks_one_goal(model, data, out / FIGURES[2]),
        figure_via_point(model, data, out / FIGURES[3], seed=seed),
        figure_tradeoff(model, data, out / FIGURES[4], seed=seed),
    ]
