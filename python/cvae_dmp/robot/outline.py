"""Task outlines found in the demonstrations: the :class:`~cvae_dmp.robot.tasks.TaskSpec` of
each task, from its recorded demonstrations alone.

A waypoint is where the demonstrations agree:

- **Events** (:func:`find_events`): the first change of the gripper command and the onset of
  each object's motion (the demonstrations' ``grip_changes`` and ``<object>_moves``). An
  event is kept where it happens in more than half of a task's demonstrations, ordered by
  its median time; one that comes less than :data:`MIN_TICKS` (median) before the end is
  dropped, and of two that come less than :data:`MIN_TICKS` apart (or after the start) the
  one whose tick the demonstrations agree on more (its median absolute deviation) is kept:
  a lid the hand bumps on its way down starts to move at any tick, the grip closes on it
  at nearly the same one. Each kept event ends a stroke; the last stroke ends at the end of
  the demonstration.
- **Anchors**: for each waypoint, the position entry (the adapter's
  :attr:`~cvae_dmp.robot.adapters.Adapter.anchors` at reset) whose offset to the hand at
  the waypoint, in the spec's frame, varies least over the demonstrations (the sum of the
  offsets' variances per coordinate). Entries within :data:`TIE_SPREAD` of the least tie
  (rigidly linked at reset, as a drawer's handle and its goal): at an event the object
  whose motion it is wins, then the objects, then the rest in :data:`ANCHORS`' order; at the
  end the goal first (:data:`ANCHORS`' order). So a waypoint where the hand meets an object
  tracks the object, and the end the goal.
- **Axis**: the frame is the world's, unless turning it with the horizontal direction from
  one entry to another (objects first) makes the waypoints' summed spread smaller by at
  least :data:`AXIS_SAVING` (the axis that saves most; ties to the first). A pair whose
  entries come within :data:`MIN_SPAN` of each other in the plane in some demonstration
  orients nothing.
- **Follow**: a stroke follows its axis where the axis's first entry is an object that
  starts to move with the hand open (the grip at its onset and at the end of the next
  stroke below one half): a push, not a carry.
- **Headings** (pose demonstrations, where the hand turns): for each waypoint, the heading
  entry (:data:`~cvae_dmp.robot.adapters.HEADINGS`, or :data:`~cvae_dmp.robot.tasks.WORLD`
  for a fixed heading) to which the hand's heading there keeps an offset
  (:func:`~cvae_dmp.robot.skills.fit_heading`): of those whose offsets agree within
  :data:`~cvae_dmp.robot.skills.HEADING_SPREAD`, the one that needs the least symmetry,
  then the least spread (ties to the first); where none agrees, the least spread.

:func:`infer_specs` finds the outline of every task of a data set of demonstrations;
:func:`spec_of` finds the same spec again in the strokes cut by it (their ``cut`` context
tells which event ends each stroke), so a model trained on the strokes carries its
outline and ``cvae-dmp robot`` needs no code per task. How the constants were chosen is in
``docs/robot.md``.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from cvae_dmp.data import Dataset
from cvae_dmp.robot.adapters.base import HEADINGS
from cvae_dmp.robot.skills import (
    HEADING_SPREAD,
    _check_context,
    _check_dims,
    anchor_heading,
    fit_heading,
    scene_frame,
    split_strokes,
    world_strokes,
)
from cvae_dmp.robot.tasks import WORLD, TaskSpec, Waypoint

__all__ = [
    "ANCHORS",
    "AXIS_SAVING",
    "MIN_SPAN",
    "MIN_TICKS",
    "TIE_SPREAD",
    "find_events",
    "infer_specs",
    "spec_of",
]

#: Every position entry an anchor may be, in the order that breaks ties (those a data set
#: lacks are left out).
ANCHORS = ("goal", "object", "object2")
#: Events closer than this many control ticks (median over the demonstrations) to the start,
#: to the event before or to the end are not kept.
MIN_TICKS = 1.0
#: (m^2) An axis is kept where it shrinks the waypoints' summed spread by this much (1 cm
#: in all) or more.
AXIS_SAVING = 1e-4
#: (m) Entries closer than this in the plane in some demonstration orient no axis.
MIN_SPAN = 0.02
#: (m^2) Spreads closer than this to the least tie (1 mm in all).
TIE_SPREAD = 1e-6

Event = tuple[str, str | None]  # ("grip", None) or ("moves", object)


def _timing(event: Event) -> str:
    kind, of = event
    return "grip_changes" if kind == "grip" else f"{of}_moves"


def find_events(demos: Dataset, task: str) -> tuple[Event, ...]:
    """The events that end a task's strokes, in order (see the module).

    Parameters
    ----------
    demos : Dataset
        Recorded demonstrations with their context (``steps``, ``grip_changes``,
        ``<object>_moves``: fractions of the episode, 1 where it never happens).
    task : str

    Returns
    -------
    tuple of (str, str or None)
        ``("grip", None)`` or ``("moves", object)`` per stroke but the last.
    """
    _check_context(demos, ("steps",), task)
    rows = demos.labels == demos.task_index(task)
    candidates: list[Event] = [("grip", None)] * ("grip_changes" in demos.context)
    candidates += [
        ("moves", name.removesuffix("_moves")) for name in demos.context if name.endswith("_moves")
    ]
    steps = demos.context["steps"][rows, 0]
    ticks = {event: steps * demos.context[_timing(event)][rows, 0] for event in candidates}
    timed = sorted(
        (event for event in candidates if (ticks[event] < steps).mean() > 0.5),
        key=lambda event: np.median(ticks[event] / steps),  # stable: the grip first on a tie
    )
    kept: list[Event] = []
    for event in timed:
        if np.median(steps - ticks[event]) < MIN_TICKS:
            continue
        apart = _apart(ticks, kept, event)
        if kept and not apart and _drift(ticks[event]) < _drift(ticks[kept[-1]]):
            kept.pop()  # the two conflict: the event whose time the demos agree on more wins
            apart = _apart(ticks, kept, event)
        if apart:
            kept.append(event)
    return tuple(kept)


def _apart(ticks: dict[Event, np.ndarray], kept: list[Event], event: Event) -> bool:
    """Whether ``event`` comes :data:`MIN_TICKS` (median) after the start or the last kept."""
    before = ticks[kept[-1]] if kept else np.zeros_like(ticks[event])
    return bool(np.median(ticks[event] - before) >= MIN_TICKS)


def _drift(ticks: np.ndarray) -> float:
    """How much the demos disagree on an event's tick: its median absolute deviation."""
    return float(np.median(np.abs(ticks - np.median(ticks))))


def _outline(task: str, events: Sequence[Event]) -> TaskSpec:
    """A spec with ``events`` and no geometry yet (every anchor the goal)."""
    waypoints = [Waypoint("goal", kind, of) for kind, of in events]
    return TaskSpec(task, (*waypoints, Waypoint("goal")))


def infer_specs(demos: Dataset) -> dict[str, TaskSpec]:
    """The outline of every task of ``demos``, found in them (see the module).

    Parameters
    ----------
    demos : Dataset
        Recorded demonstrations ``(B, L, 4)`` (pose paths ``(B, L, 5)``) with the context of
        :func:`cvae_dmp.robot.demos.record`.

    Returns
    -------
    dict of str to TaskSpec
        By task, in the data set's order.

    Raises
    ------
    ValueError
        For demonstrations that are neither 4-D nor 5-D or lack the recorder's context
        (naming the task and what is missing), or a task in none of whose demonstrations the
        events happen in their order.
    """
    _check_dims(demos.n_dims)
    outlines = {task: _outline(task, find_events(demos, task)) for task in demos.task_names}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # split_strokes warns again where it cuts for real
        strokes = split_strokes(demos, outlines)
    return {task: _geometry(strokes, outline) for task, outline in outlines.items()}


def spec_of(strokes: Dataset, task: str) -> TaskSpec:
    """The spec of ``task`` found in strokes of :func:`~cvae_dmp.robot.skills.split_strokes`
    cut by its inferred outline: the same as :func:`infer_specs` gave.

    Raises
    ------
    ValueError
        For strokes without the task or without their ``cut`` context (strokes of an older
        version: record them again).
    """
    names = [name for name in strokes.task_names if name.split(":")[0] == task]
    if not names:
        raise ValueError(
            f"model: no strokes of task {task!r}; it has {list(strokes.task_names)} "
            "(train it on `cvae-dmp demos` output of the task)"
        )
    if "cut" not in strokes.context:
        raise ValueError(
            "model: its strokes lack the `cut` context that names their events (made by an "
            "older cvae-dmp demos): record the demonstrations again"
        )
    single = names == [task]
    names = [task] if single else [f"{task}:{j}" for j in range(len(names))]
    events: list[Event] = []
    for name in names[:-1]:
        rows = strokes.labels == strokes.task_index(name)
        end = strokes.context["cut"][rows, 1]
        timings = [n for n in strokes.context if n == "grip_changes" or n.endswith("_moves")]
        match = [n for n in timings if np.array_equal(strokes.context[n][rows, 0], end)]
        if not match:
            raise ValueError(f"model: the strokes of {name!r} end at no recorded event")
        timing = "grip_changes" if "grip_changes" in match else match[0]
        events.append(
            ("grip", None) if timing == "grip_changes" else ("moves", timing[: -len("_moves")])
        )
    return _geometry(strokes, _outline(task, events))


def _spread(offsets: np.ndarray) -> float:
    """Summed variance per coordinate of offsets ``(n, 3)``."""
    return float(offsets.var(axis=0).sum())


def _first_least(values: Sequence[float], order: Sequence[int] | None = None) -> int:
    """Index of the first value, in ``order`` (by default the values'), that ties the least
    (within :data:`TIE_SPREAD`)."""
    bound = min(values) + TIE_SPREAD
    return next(i for i in (order or range(len(values))) if values[i] <= bound)


def _preference(anchors: Sequence[str], objects: Sequence[str], waypoint: Waypoint) -> list[int]:
    """The order in which ``anchors`` win a tie at ``waypoint`` (see the module)."""
    if waypoint.event == "end":
        return list(range(len(anchors)))
    first = [waypoint.of] if waypoint.of in anchors else []
    names = dict.fromkeys([*first, *objects, *anchors])
    return [anchors.index(name) for name in names]


def _geometry(strokes: Dataset, outline: TaskSpec) -> TaskSpec:
    """``outline`` with the anchors, the axis and the follow found in its strokes."""
    names = outline.stroke_names()
    rows = [strokes.labels == strokes.task_index(name) for name in names]
    order = [np.argsort(strokes.context["demo"][r, 0], kind="stable") for r in rows]
    world = world_strokes(strokes)
    ends = [world[r][o, -1] for r, o in zip(rows, order, strict=True)]
    anchors = [name for name in ANCHORS if name in strokes.context]
    scenes = {name: strokes.context[name][rows[0]][order[0]] for name in anchors}
    if not anchors:
        raise ValueError(
            f"task {outline.task!r}: its demonstrations keep none of the entries {ANCHORS}"
        )
    objects = [name for name in anchors if f"{name}_moves" in strokes.context]
    ordered = [*objects, *(name for name in anchors if name not in objects)]
    axes: list[tuple[str, str] | None] = [None]
    for first in ordered:
        for second in ordered:
            span = np.linalg.norm(scenes[second][:, :2] - scenes[first][:, :2], axis=1)
            if first != second and span.min() >= MIN_SPAN:
                axes.append((first, second))

    def spreads(axis: tuple[str, str] | None) -> list[list[float]]:
        spec = TaskSpec(outline.task, outline.waypoints, axis)
        frames = np.stack(
            [scene_frame({k: v[i] for k, v in scenes.items()}, spec) for i in range(len(ends[0]))]
        )
        return [
            [_spread(np.einsum("nji,nj->ni", frames, end[:, :3] - scenes[a])) for a in anchors]
            for end in ends
        ]

    table = [spreads(axis) for axis in axes]
    scores = [sum(min(row) for row in spread) for spread in table]
    choice = 0
    if len(axes) > 1:
        best = 1 + _first_least(scores[1:])
        if scores[0] - scores[best] >= AXIS_SAVING:
            choice = best
    axis = axes[choice]
    waypoints = tuple(
        Waypoint(anchors[_first_least(row, _preference(anchors, objects, w))], w.event, w.of)
        for row, w in zip(table[choice], outline.waypoints, strict=True)
    )
    follow = False
    if axis is not None:
        for j, waypoint in enumerate(waypoints[:-1]):
            if waypoint.event == "moves" and waypoint.of == axis[0]:
                open_at = np.median(ends[j][:, 3]) < 0.5 and np.median(ends[j + 1][:, 3]) < 0.5
                follow = follow or bool(open_at)
    if strokes.n_dims == 5:
        present = [name for name in HEADINGS if name in strokes.context]
        context = {name: strokes.context[name][rows[0]][order[0]] for name in present}
        waypoints = tuple(
            replace(w, heading=_heading_anchor(end[:, 4], context))
            for w, end in zip(waypoints, ends, strict=True)
        )
    return TaskSpec(outline.task, waypoints, axis, follow)


def _heading_anchor(headings: np.ndarray, context: dict[str, np.ndarray]) -> str:
    """The heading anchor (see the module) of a waypoint where the hand's heading is
    ``headings`` (n,) in demonstrations of ``context`` ((n, k) each)."""
    names = [*(name for name in HEADINGS if name in context), WORLD]
    fits = [fit_heading(headings - anchor_heading(name, context)) for name in names]
    rank = [(spread > HEADING_SPREAD, -period, spread) for _, period, spread in fits]
    return names[min(range(len(names)), key=rank.__getitem__)]
