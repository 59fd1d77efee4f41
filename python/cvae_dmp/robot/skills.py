"""Skills: a task spec, the strokes its demonstrations show, and the strokes it plans.

:func:`split_strokes` cuts each recorded demonstration (``(x, y, z, grip)`` with the context
of :mod:`cvae_dmp.robot.demos`) into its strokes, at the events of its spec's waypoints (an
entry starts to move, the gripper command changes), and resamples each to the
demonstration's length: one data set of strokes named ``task:0``, ``task:1`` (``task`` alone
for a single stroke), which the CVAE-DMP learns as its tasks. In the frame of its own start
and goal every stroke of a task has the same shape across scenes (lift, travel, descend;
push along a line; carry), which is what a DMP transfers to a new start and goal.

:class:`Skill` learns from such strokes where each one ends relative to its anchor entry
(in the spec's frame: the world axes, or the horizontal direction between two entries, so the
offsets carry over to any scene), with which grip, how many control ticks it takes, and how
fast the hand moves in it at most. The strokes themselves are kept in the same frame (turned
about the vertical by their scene's :func:`scene_frame`, their ``heading`` in the context;
:func:`world_strokes` turns them back), so a model learns a push's shape along the push,
whatever its direction in the world, and plans are turned into each new scene's frame.

Where the hand turns about the vertical, the strokes are **pose strokes** ``(x, y, z, grip,
heading)``: the heading (rad) runs on the position system as a dimension of its own, which
for a hand that turns about the vertical alone is the log-space orientation DMP exactly
(:mod:`cvae_dmp.orientation`: the rotation vector from the goal is the heading's difference
from the goal's, about the vertical). The frame turns the heading with the positions, and
each waypoint's heading is its heading entry's (:attr:`~cvae_dmp.robot.tasks.Waypoint.heading`)
plus an offset learned modulo the symmetry the demonstrations show (:func:`fit_heading`: a
block set down at its goal's heading or half a turn from it), the nearest the hand's
heading within the headings the demonstrations reached.

:func:`plan_strokes` turns a batch of scenes into the chain of world strokes, by one method
of the ablation:

``model``
    The CVAE-DMP generates each stroke (its mean latent) for the stroke's start and goal;
    where the scene has an ``obstacle`` entry (a box no demonstration saw), each stroke is
    then fine-tuned out of the box grown by :data:`AVOID_CLEARANCE`
    (:meth:`~cvae_dmp.model.CVAEDMP.finetune` with ``avoid``): the paper's fine-tune, on a
    constraint beyond via-points.
``model-unaware``
    The model's strokes without that fine-tune (the obstacle ignored).
``model-fixed-heading``
    Where the hand turns: the model's strokes with the heading held at the hand's at the
    start (the orientation ablation).
``straight-line-via``
    Straight lines through the points the fine-tune moved each stroke to (the tuned stroke
    where the untuned one ran deepest into the box): the fine-tune's via-points without its
    shape.
``single-demo``
    The strokes of the demonstration whose scene is nearest, as DMPs mapped onto the new
    starts and goals.
``zero-force``, ``straight-line``
    The plain attractor (the DMP with its force set to 0), or the straight line at constant
    speed, from the start to the goal: one stroke, none of the learned waypoints.
``zero-force-waypoints``, ``straight-line-waypoints``
    The same through every learned waypoint: the model's strokes with their shapes taken out.

All share the learned waypoints' places, grips and pace: the ``-waypoints`` variants and
``single-demo`` differ from ``model`` in the shape of the strokes alone.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from cvae_dmp.data import Dataset
from cvae_dmp.dynamics import DMPConfig, box_penetration, fit_weights, forcing, rollout
from cvae_dmp.errors import DataError
from cvae_dmp.model import CVAEDMP, Box, Trajectories
from cvae_dmp.robot.tasks import WORLD, TaskSpec
from cvae_dmp.robot.workspace import Part, meeting_box

__all__ = [
    "AVOID_CLEARANCE",
    "HEADING_SPREAD",
    "METHODS",
    "SYMMETRIES",
    "Plan",
    "Skill",
    "anchor_heading",
    "fit_heading",
    "obstacle_boxes",
    "plan_strokes",
    "scene_frame",
    "split_strokes",
    "top_speed",
    "world_strokes",
]

#: The methods that plan strokes (the ``scripted`` teacher is run without strokes).
METHODS = (
    "model",
    "model-unaware",
    "model-fixed-heading",
    "straight-line-via",
    "single-demo",
    "zero-force",
    "straight-line",
    "zero-force-waypoints",
    "straight-line-waypoints",
)

#: The methods whose strokes come from the model.
_MODEL_METHODS = ("model", "model-unaware", "model-fixed-heading", "straight-line-via")

Entries = Mapping[str, np.ndarray]

#: How far (m) the fine-tuned strokes keep the hand (each of its parts,
#: :attr:`~cvae_dmp.robot.workspace.Workspace.hand`) from an obstacle, on every side.
AVOID_CLEARANCE = 0.015
#: A box whose bottom lies this close to the table top (z = 0 in every family's world frame)
#: stands on it: no stroke can pass under it, so its box reaches :data:`_UNDERGROUND` below.
_ON_TABLE = 0.01
_UNDERGROUND = 1.0
#: The orders of symmetry about the vertical that a waypoint's heading offsets may show: they
#: agree modulo a whole turn divided by the order (a block that looks the same half a turn
#: on: order 2).
SYMMETRIES = (1, 2, 4)
#: (rad) Heading offsets agree modulo a period where their circular spread about their mean
#: is at most this (about 6 degrees).
HEADING_SPREAD = 0.1


def fit_heading(offsets: np.ndarray) -> tuple[float, float, float]:
    """A waypoint's heading offset, learned modulo the symmetry its demonstrations show.

    Parameters
    ----------
    offsets : array, shape (n,)
        The hand's heading at the waypoint less its anchor's, per demonstration (rad).

    Returns
    -------
    offset : float
        The offsets' circular mean modulo ``period``, in ``[-period / 2, period / 2]``.
    period : float
        ``2 pi / order`` for the lowest order of :data:`SYMMETRIES` modulo whose period the
        offsets spread by at most :data:`HEADING_SPREAD`; ``2 pi`` where none does.
    spread : float
        The offsets' circular standard deviation modulo ``period`` (rad).
    """
    offsets = np.asarray(offsets, dtype=np.float64)
    fits = []
    for order in SYMMETRIES:
        mean = np.mean(np.exp(1j * order * offsets))
        spread = float(np.sqrt(-2.0 * np.log(max(abs(mean), 1e-300)))) / order
        fits.append((float(np.angle(mean)) / order, 2.0 * np.pi / order, spread))
    return next((fit for fit in fits if fit[2] <= HEADING_SPREAD), fits[0])


def anchor_heading(name: str, entries: Entries) -> np.ndarray:
    """The heading (rad) of a waypoint's heading anchor: the entry's (its first value, so a
    context of shape (n, 1) gives (n,)), or 0 for :data:`~cvae_dmp.robot.tasks.WORLD`."""
    return np.zeros(()) if name == WORLD else np.asarray(entries[name], dtype=np.float64)[..., 0]


def obstacle_boxes(entries: Entries, hand: Sequence[Part] = ()) -> list[Box]:
    """The ``obstacle`` entry of a scene (centre and half extents, (6,)) as the boxes the end
    effector keeps out of, grown by :data:`AVOID_CLEARANCE`; none without the entry.

    Where the ``hand`` fills boxes about the end effector
    (:attr:`~cvae_dmp.robot.workspace.Workspace.hand`), one box per part: the places of
    the end effector at which that part meets the obstacle (the obstacle grown by the part,
    its centre moved against the part's offset). A box standing on the table extends far
    below it: the fine-tune moves a sample in a box out through its nearest face, which for
    a low stroke would be the bottom one.
    """
    if "obstacle" not in entries:
        return []
    box = np.asarray(entries["obstacle"], dtype=np.float64)
    standing = box[2] - box[5] <= _ON_TABLE
    boxes = []
    for part in hand or (((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),):
        centre, half = meeting_box(part, box[:3], box[3:])
        if standing:  # down to far below the table
            depth = centre[2] + _UNDERGROUND
            centre[2] += (half[2] - depth) / 2.0
            half[2] = (half[2] + depth) / 2.0
        boxes.append(Box(tuple(centre), tuple(half), AVOID_CLEARANCE))
    return boxes


def scene_frame(entries: Entries, spec: TaskSpec) -> np.ndarray:
    """The rotation about the vertical of the spec's frame in a scene.

    Parameters
    ----------
    entries : mapping of str to ndarray
        Observation entries (at least those of ``spec.axis``), each (3,).
    spec : TaskSpec

    Returns
    -------
    ndarray, shape (3, 3)
        Columns: the horizontal unit vector from ``axis[0]`` to ``axis[1]``, its normal, and
        the vertical; the identity without an axis (or where the two coincide in the plane).
    """
    if spec.axis is None:
        return np.eye(3)
    line = np.asarray(entries[spec.axis[1]][:2] - entries[spec.axis[0]][:2], dtype=np.float64)
    length = float(np.hypot(*line))
    if length == 0.0:
        return np.eye(3)
    c, s = line / length
    return _about_vertical(np.array([c]), np.array([s]))[0]


def _about_vertical(c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Rotations (n, 3, 3) about the vertical by the angles of cosines and sines (n,)."""
    frames = np.zeros((len(c), 3, 3))
    frames[:, 0, 0], frames[:, 0, 1], frames[:, 1, 0], frames[:, 1, 1] = c, -s, s, c
    frames[:, 2, 2] = 1.0
    return frames


def _heading(frame: np.ndarray) -> float:
    """The angle (rad) of a :func:`scene_frame`'s x-axis from the world's."""
    return float(np.arctan2(frame[1, 0], frame[0, 0]))


def _turned(y: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Positions ``y`` (n, ..., d >= 3) turned by ``frames`` (n, 3, 3) about the vertical, and
    a heading (the fifth dimension, where there is one) turned with them (a copy; the grip
    is left alone)."""
    out = np.array(y, dtype=np.float64)
    out[..., :3] = np.einsum("nij,n...j->n...i", frames, out[..., :3])
    if out.shape[-1] == 5:
        angle = np.arctan2(frames[:, 1, 0], frames[:, 0, 0])
        out[..., 4] += angle.reshape(-1, *(1,) * (out.ndim - 2))
    return out


def world_strokes(strokes: Dataset) -> np.ndarray:
    """The strokes of :func:`split_strokes` in world axes, ``(S, L, d)``: turned back from
    their spec's frame by their ``heading`` context (as they are without one)."""
    if "heading" not in strokes.context:
        return strokes.trajectories
    heading = strokes.context["heading"][:, 0]
    return _turned(strokes.trajectories, _about_vertical(np.cos(heading), np.sin(heading)))


def top_speed(strokes: np.ndarray) -> np.ndarray:
    """The largest hand move of each stroke ``(n, L, d)`` over its whole run, (n,).

    The longest step between samples times ``L - 1``: the top speed in metres per control
    tick of a stroke played in one tick (divide by its ticks).
    """
    steps = np.linalg.norm(np.diff(strokes[..., :3], axis=-2), axis=-1)
    return steps.max(-1) * (strokes.shape[-2] - 1)


def _check_dims(n_dims: int) -> None:
    """Raise ValueError unless ``n_dims`` is that of position (4) or pose (5) paths."""
    if n_dims not in (4, 5):
        raise ValueError(
            "demonstrations: expected (x, y, z, grip) or (x, y, z, grip, heading) "
            f"trajectories, got d = {n_dims}"
        )


def _needed_context(spec: TaskSpec) -> tuple[str, ...]:
    return tuple(dict.fromkeys((*spec.entries, *spec.timings, "steps")))


def _check_context(demos: Dataset, names: Sequence[str], task: str) -> None:
    missing = [name for name in names if name not in demos.context]
    if missing:
        raise ValueError(
            f"demonstrations: task {task!r} needs the context entries {missing} (recorded by "
            f"`cvae-dmp demos`); the data has {sorted(demos.context)}"
        )


def _cut(y: np.ndarray, begin: float, end: float, n_steps: int) -> np.ndarray:
    """``y`` (L, d) between fractional sample indices, resampled to ``n_steps`` samples."""
    at = np.linspace(begin, end, n_steps)
    low = np.minimum(np.floor(at).astype(int), y.shape[0] - 2)
    frac = (at - low)[:, None]
    return (1.0 - frac) * y[low] + frac * y[low + 1]


def split_strokes(demos: Dataset, specs: Mapping[str, TaskSpec]) -> Dataset:
    """The demonstrations cut into their strokes, one task per stroke.

    Parameters
    ----------
    demos : Dataset
        Recorded demonstrations ``(B, L, 4)`` (or pose paths ``(B, L, 5)``, their heading
        last) with the context their specs need: the
        entries (B, 3), the event times (B, 1) of the waypoints (``<entry>_moves``,
        ``grip_changes``: fractions of the episode), ``steps`` (B, 1).
    specs : mapping of str to TaskSpec
        The spec of each task of ``demos``: found in them
        (:func:`~cvae_dmp.robot.outline.infer_specs`) or written
        (:data:`~cvae_dmp.robot.tasks.SPECS`); only their events matter here.

    Returns
    -------
    Dataset
        Strokes ``(S, L, d)`` in their spec's frame (turned about the vertical by the
        demonstration's :func:`scene_frame`, about the world's origin; world axes for a spec
        without an axis), tasks ``spec.stroke_names()`` in task order, and the context of
        their demonstration plus ``ticks`` (S, 1), the stroke's length in control ticks,
        ``demo`` (S, 1), the demonstration's index among its task's, ``cut`` (S, 2), where the
        stroke begins and ends as fractions of its demonstration, and ``heading`` (S, 1), the
        frame's angle from the world's x-axis (rad; :func:`world_strokes` turns them back).

    Raises
    ------
    ValueError
        For a task without a spec, a demonstration that is neither 4-D nor 5-D, a missing
        context entry,
        or a task none of whose demonstrations has its events in the order of the spec
        (demonstrations out of order are left out with a warning).
    """
    _check_dims(demos.n_dims)
    last = demos.n_steps - 1
    strokes, labels, names, context = [], [], [], {name: [] for name in demos.context}
    context.update(ticks=[], demo=[], cut=[], heading=[])
    for task_index, task in enumerate(demos.task_names):
        if task not in specs:
            raise ValueError(f"demonstrations: no task spec for {task!r}; known: {list(specs)}")
        spec = specs[task]
        _check_context(demos, _needed_context(spec), task)
        rows = np.flatnonzero(demos.labels == task_index)
        times = np.array([[demos.context[t][i, 0] for t in spec.timings] for i in rows])
        ones = np.ones((len(rows), 1))
        cuts = np.hstack([0.0 * ones, times.reshape(len(rows), -1), ones])
        ordered = (np.diff(cuts, axis=1) > 0).all(1)
        if not ordered.any():
            raise ValueError(
                f"task {task!r}: in no demonstration do the events {list(spec.timings)} "
                "happen in this order"
            )
        if not ordered.all():
            warnings.warn(
                f"task {task!r}: left out demonstrations {rows[~ordered].tolist()}, whose "
                f"events {list(spec.timings)} happen out of order",
                stacklevel=2,
            )
        rows, cuts = rows[ordered], cuts[ordered]
        frames = [
            scene_frame({key: demos.context[key][i] for key in spec.axis or ()}, spec) for i in rows
        ]
        for stroke, name in enumerate(spec.stroke_names()):
            label = len(names)
            names.append(name)
            for number, (i, cut) in enumerate(zip(rows, cuts, strict=True)):
                begin, end = cut[stroke] * last, cut[stroke + 1] * last
                world = _cut(demos.trajectories[i], begin, end, demos.n_steps)
                strokes.append(_turned(world[None], frames[number].T[None])[0])
                labels.append(label)
                for key, values in demos.context.items():
                    context[key].append(values[i])
                steps = demos.context["steps"][i, 0]
                context["ticks"].append([steps * (cut[stroke + 1] - cut[stroke])])
                context["demo"].append([float(number)])
                context["cut"].append([cut[stroke], cut[stroke + 1]])
                context["heading"].append([_heading(frames[number])])
    return Dataset(
        np.stack(strokes),
        np.array(labels, dtype=np.int64),
        tuple(names),
        {key: np.array(values, dtype=np.float64) for key, values in context.items()},
    )


@dataclass(frozen=True)
class Skill:
    """A task spec with the strokes and geometry learned from its demonstrations.

    Attributes
    ----------
    spec : TaskSpec
    names : tuple of str
        The model's task name of each stroke.
    offsets : ndarray, shape (S, 3)
        End of each stroke minus its anchor entry, in the spec's frame.
    grips : ndarray, shape (S + 1,)
        The grip at the start and at the end of each stroke.
    ticks : ndarray, shape (S,)
        Median length of each stroke in control ticks: the executor plays it at that pace.
    speeds : ndarray, shape (S,)
        The median over the demonstrations of each stroke's top speed (m per control
        tick): the executor slows a stroke that would move faster than that.
    demos : ndarray, shape (S, n_demos, L, d)
        The demonstrated strokes in their scene's spec frame (as :func:`split_strokes` keeps
        them), for the nearest-demo baseline; d = 5 for pose strokes.
    scenes : ndarray, shape (n_demos, 3 S)
        Each demonstration's anchor entries relative to its start.
    framed : bool
        Whether the strokes (``demos``, and those a model learned from them) lie in their
        spec's frame, as :func:`split_strokes` keeps them (their ``heading`` context); False
        for strokes of an older version, in world axes, which are then planned in world
        axes.
    headings : ndarray, shape (S,), or None
        Pose strokes: the hand's heading at the end of each stroke less its waypoint's
        heading anchor (rad, :func:`fit_heading`); None where the hand does not turn.
    periods : ndarray, shape (S,), or None
        The period modulo which each of ``headings`` holds (rad: ``2 pi``, or less where the
        demonstrations show a symmetry).
    heading_range : ndarray, shape (2,), or None
        The lowest and highest heading of the hand in the demonstrations (rad): planned
        headings stay within it where a period allows.
    """

    spec: TaskSpec
    names: tuple[str, ...]
    offsets: np.ndarray
    grips: np.ndarray
    ticks: np.ndarray
    speeds: np.ndarray
    demos: np.ndarray
    scenes: np.ndarray
    framed: bool = True
    headings: np.ndarray | None = None
    periods: np.ndarray | None = None
    heading_range: np.ndarray | None = None

    @classmethod
    def learn(cls, strokes: Dataset, spec: TaskSpec) -> Skill:
        """The geometry of ``spec.task`` in a data set of :func:`split_strokes`.

        Raises
        ------
        ValueError
            If the data set lacks a stroke of the task or a context entry (naming it), or
            where the strokes turn the hand and the spec names no headings (or the reverse).
        DataError
            If its strokes are neither ``(x, y, z, grip)`` nor ``(x, y, z, grip, heading)``
            trajectories (d = 4 or 5).
        """
        if strokes.n_dims not in (4, 5):
            raise DataError(
                f"model: the strokes of task {spec.task!r} must be (x, y, z, grip) or "
                f"(x, y, z, grip, heading) trajectories, got d = {strokes.n_dims} (train it "
                "on `cvae-dmp demos` output)"
            )
        turns = strokes.n_dims == 5
        if turns != spec.turns:
            kind = "pose strokes (x, y, z, grip, heading)" if turns else "position strokes"
            raise ValueError(
                f"model: its strokes of task {spec.task!r} are {kind}, and the spec "
                f"{'names no' if turns else 'names'} headings ({spec.describe()})"
            )
        names = spec.stroke_names()
        missing = [name for name in names if name not in strokes.task_names]
        if missing:
            raise ValueError(
                f"model: no strokes {missing} of task {spec.task!r}; it has "
                f"{list(strokes.task_names)} (train it on `cvae-dmp demos` output)"
            )
        _check_context(strokes, (*spec.entries, "ticks", "demo"), spec.task)
        offsets, grips, ticks, speeds, demos, anchors, starts = [], [], [], [], [], [], []
        headings, periods = [], []
        world = world_strokes(strokes)
        for name, waypoint in zip(names, spec.waypoints, strict=True):
            anchor = waypoint.entry
            rows = np.flatnonzero(strokes.labels == strokes.task_index(name))
            rows = rows[np.argsort(strokes.context["demo"][rows, 0], kind="stable")]
            y = world[rows]
            entries = {key: strokes.context[key][rows] for key in spec.entries}
            frames = np.stack(
                [scene_frame({k: v[i] for k, v in entries.items()}, spec) for i in range(len(y))]
            )
            offsets.append(np.einsum("nji,nj->ni", frames, y[:, -1, :3] - entries[anchor]).mean(0))
            grips.append(y[:, -1, 3].mean())
            durations = strokes.context["ticks"][rows, 0]
            ticks.append(float(np.median(durations)))
            speeds.append(float(np.median(top_speed(y) / np.maximum(durations, 1.0))))
            demos.append(strokes.trajectories[rows])
            anchors.append(entries[anchor])
            starts.append(y[:, 0])
            if turns:
                turned = y[:, -1, 4] - anchor_heading(waypoint.heading, entries)
                offset, period, _ = fit_heading(turned)
                headings.append(offset)
                periods.append(period)
        if len({len(y) for y in demos}) != 1:
            raise ValueError(f"strokes of task {spec.task!r} come from different demonstrations")
        start, heading_range = starts[0], None
        if turns:
            reached = world[np.isin(strokes.labels, [strokes.task_index(n) for n in names]), :, 4]
            heading_range = np.array([reached.min(), reached.max()])
        return cls(
            spec,
            names,
            np.array(offsets),
            np.array([start[:, 3].mean(), *grips]),
            np.array(ticks),
            np.array(speeds),
            np.stack(demos),
            np.hstack([a - start[:, :3] for a in anchors]),
            "heading" in strokes.context,
            np.array(headings) if turns else None,
            np.array(periods) if turns else None,
            heading_range,
        )

    @property
    def turns(self) -> bool:
        """Whether the hand turns: pose strokes ``(x, y, z, grip, heading)``."""
        return self.headings is not None

    def start(self, entries: Entries) -> np.ndarray:
        """Where the first stroke starts in a scene: ``(x, y, z, grip)`` of the hand and the
        first grip (and its heading, ``entries["ee_heading"]``, for pose strokes)."""
        start = np.append(entries["ee"], self.grips[0])
        return np.append(start, entries["ee_heading"][0]) if self.turns else start

    def goal(
        self, stroke: int, entries: Entries, frame: np.ndarray, near: float | None = None
    ) -> np.ndarray:
        """The goal ``(4,)`` of a stroke in a scene whose spec frame is ``frame`` (3, 3); for
        pose strokes ``(5,)``, its heading the anchor's plus the offset modulo the stroke's
        period, the one nearest the heading ``near`` (rad) among those within
        :attr:`heading_range` (the nearest to the range where none lies in it; the offset's
        own where ``near`` is None)."""
        waypoint = self.spec.waypoints[stroke]
        anchor = entries[waypoint.entry]
        goal = np.append(anchor + frame @ self.offsets[stroke], self.grips[stroke + 1])
        if not self.turns:
            return goal
        heading = float(anchor_heading(waypoint.heading, entries)) + self.headings[stroke]
        if near is not None:
            heading = self._nearest(heading, self.periods[stroke], near)
        return np.append(goal, heading)

    def _nearest(self, heading: float, period: float, near: float) -> float:
        """Of the headings ``heading + k period``, the one :meth:`goal` picks for ``near``."""
        low, high = self.heading_range
        base = heading + period * np.round((near - heading) / period)
        candidates = base + period * np.arange(-4, 5)
        outside = np.maximum(low - candidates, 0.0) + np.maximum(candidates - high, 0.0)
        best = np.lexsort((np.abs(candidates - near), outside))[0]
        return float(candidates[best])

    def nearest_demo(self, entries: Entries) -> int:
        """Index of the demonstration whose anchors (relative to its start) are nearest."""
        scene = np.hstack([entries[w.entry] - entries["ee"] for w in self.spec.waypoints])
        return int(np.argmin(np.linalg.norm(self.scenes - scene, axis=1)))


@dataclass(frozen=True)
class Plan:
    """The planned strokes of a batch of episodes.

    Attributes
    ----------
    strokes : tuple of ndarray, shape (n, L, d)
        In order; stroke ``j`` of a scene starts where stroke ``j - 1`` ends (the first at
        the end effector); d = 5 for pose strokes.
    ends : tuple of int
        The waypoint (index into the skill's strokes) each stroke ends at.
    clear : ndarray of bool, shape (n,), or None
        Where the strokes were fine-tuned out of a scene's obstacles: whether every stroke
        of each scene converged (:attr:`~cvae_dmp.model.FinetuneResult.converged`: out of
        the grown box, to the tolerance); None where nothing was fine-tuned.
    """

    strokes: tuple[np.ndarray, ...]
    ends: tuple[int, ...]
    clear: np.ndarray | None = None

    def episode(self, index: int) -> list[np.ndarray]:
        """The strokes ``(L, d)`` of one episode."""
        return [stroke[index] for stroke in self.strokes]


def plan_strokes(
    method: str,
    skill: Skill,
    scenes: Sequence[Entries],
    model: CVAEDMP | None = None,
    hand: Sequence[Part] = (),
) -> Plan:
    """The world strokes of a batch of scenes, by one method (see the module).

    Parameters
    ----------
    method : str
        One of :data:`METHODS`.
    skill : Skill
    scenes : sequence of mapping, length n
        The observation entries of each episode at reset.
    model : CVAEDMP, optional
        Needed for ``"model"``: trained on the skill's strokes (its DMP is used by the other
        methods too, ``"upright"`` by default).
    hand : sequence of ((float, float, float), (float, float, float))
        The boxes the hand fills about the end effector, kept out of an obstacle with it
        (:func:`obstacle_boxes`); none: the end effector alone.

    Returns
    -------
    Plan
        Strokes end at :meth:`Skill.goal` of their waypoint (the model's and the lines
        exactly, the plain DMPs as close as their attractor gets in the run). ``"zero-force"``
        and ``"straight-line"`` go to the last waypoint (the goal) only.

    Raises
    ------
    ValueError
        For an unknown method, ``"model"`` without a model of the skill's strokes, pose
        strokes in scenes whose hand does not turn (no ``ee_heading``), or
        ``"model-fixed-heading"`` for a skill whose hand does not turn.
    """
    if method not in METHODS:
        raise ValueError(f"method: expected one of {list(METHODS)}, got {method!r}")
    if skill.turns and "ee_heading" not in scenes[0]:
        raise ValueError(
            f"model: the skill of task {skill.spec.task!r} turns the hand (pose strokes), and "
            "the scenes have no hand heading (`ee_heading`): their hand does not turn"
        )
    if method == "model-fixed-heading" and not skill.turns:
        raise ValueError(
            f"method: {method!r} holds a heading, and the hand of task {skill.spec.task!r} "
            "does not turn"
        )
    if method in _MODEL_METHODS and (
        model is None or not set(skill.names) <= set(model.task_names)
    ):
        raise ValueError(
            f"model: expected a CVAEDMP trained on the strokes {list(skill.names)}"
            + ("" if model is None else f"; it has {list(model.task_names)}")
        )
    context = None
    if method in _MODEL_METHODS:
        lacking = [name for name in model.config.context if name not in scenes[0]]
        if lacking:
            raise ValueError(
                f"model: conditioned on the context entries {lacking}, which the scenes lack "
                f"(they have {sorted(scenes[0])})"
            )
        context = {name: np.stack([e[name] for e in scenes]) for name in model.config.context}
    n_steps, n_dims = skill.demos.shape[2:]
    dmp = DMPConfig(n_dims, n_steps=n_steps, scaling="upright") if model is None else model.dmp
    frames = [scene_frame(entries, skill.spec) for entries in scenes]
    # (n, 3, 3): the frame the strokes are made in (the spec's) into the world
    turn = np.stack(frames) if skill.framed else np.tile(np.eye(3), (len(scenes), 1, 1))
    back = turn.transpose(0, 2, 1)
    start = np.stack([skill.start(e) for e in scenes])
    nearest = [skill.nearest_demo(e) for e in scenes]
    last = len(skill.names) - 1
    ends = (last,) if method in ("zero-force", "straight-line") else tuple(range(last + 1))
    shape = method.removesuffix("-waypoints")
    strokes, generated = [], []
    for stroke in ends:
        near = list(start[:, 4]) if skill.turns else [None] * len(scenes)
        goal = np.stack(
            [skill.goal(stroke, e, f, h) for e, f, h in zip(scenes, frames, near, strict=True)]
        )
        if shape == "straight-line":
            t = np.linspace(0.0, 1.0, n_steps)[None, :, None]
            y = start[:, None] + t * (goal - start)[:, None]
        elif shape == "zero-force":
            y = rollout(np.zeros((len(scenes), n_steps, n_dims)), start, goal, dmp)
        else:  # the demo's or the model's shape, made in the spec's frame
            y0, g = _turned(start, back), _turned(goal, back)
            if shape == "single-demo":
                demos = skill.demos[stroke, nearest]
                y = rollout(forcing(fit_weights(demos, dmp), dmp, y0, g), y0, g, dmp)
            else:
                name = skill.names[stroke]
                generated.append(model.generate(name, y0, g, sample=False, context=context or None))
                y = generated[-1].positions
            y = _turned(y, turn)
        strokes.append(y)
        start = y[:, -1]
    clear = None
    if method in ("model", "model-fixed-heading", "straight-line-via"):
        tuned, clear = _avoiding(model, generated, scenes, back, method, hand)
        strokes = [_turned(y, turn) for y in tuned]
    if method == "model-fixed-heading":
        for y in strokes:
            y[..., 4] = strokes[0][:, :1, 4]
    return Plan(tuple(strokes), ends, clear)


def _avoiding(
    model: CVAEDMP,
    generated: Sequence[Trajectories],
    scenes: Sequence[Entries],
    back: np.ndarray,
    method: str,
    hand: Sequence[Part],
) -> tuple[list[np.ndarray], np.ndarray | None]:
    """The strokes ``generated`` (one Trajectories of all scenes per stroke, in each scene's
    spec frame; ``back`` (n, 3, 3) turns the world into it) of each scene with an obstacle
    fine-tuned out of its boxes (:func:`obstacle_boxes` with the ``hand``), all of a
    scene's strokes in one batch (each keeps its start and end, so the chain holds), or for
    ``"straight-line-via"`` the straight lines through their via-points: a list of
    (n, L, 4) in the spec frames, one per stroke; and :attr:`Plan.clear` (None where no
    scene has an obstacle)."""
    strokes = [g.positions.copy() for g in generated]
    clear, any_boxes = np.ones(len(scenes), dtype=bool), False
    for i, entries in enumerate(scenes):
        boxes = [_box_turned(box, back[i]) for box in obstacle_boxes(entries, hand)]
        any_boxes = any_boxes or bool(boxes)
        ends = np.concatenate([np.stack([g.start[i], g.goal[i]])[:, :3] for g in generated])
        # a box that holds a stroke's start or end cannot be cleared: the plan is not clear
        clearable = [box for box in boxes if not _holds(box, ends)]
        clear[i] = len(clearable) == len(boxes)
        boxes = clearable
        if not boxes:
            if method == "straight-line-via":  # no via-points: the straight line to the end
                for stroke in strokes:
                    stroke[i] = _through(stroke[i], stroke[i], [])
            continue
        rows = Trajectories(
            np.stack([g.positions[i] for g in generated]),
            np.stack([g.latents[i] for g in generated]),
            tuple(g.tasks[i] for g in generated),
            np.stack([g.start[i] for g in generated]),
            np.stack([g.goal[i] for g in generated]),
            None if generated[0].context is None else np.stack([g.context[i] for g in generated]),
        )
        result = model.finetune(rows, avoid=boxes)
        clear[i] = clear[i] and bool(result.converged.all())
        grown = _grown(boxes)
        for j, tuned in enumerate(result.trajectories.positions):
            if method == "straight-line-via":
                tuned = _through(result.initial[j], tuned, boxes)
            if not np.array_equal(tuned, result.initial[j]):
                tuned = _timed_as(tuned, result.initial[j])
                # the re-timed samples lie on the tuned path, between its samples
                depth = box_penetration(tuned[:, :3], *grown).max()
                clear[i] = clear[i] and depth <= model.config.finetune_tolerance
            strokes[j][i] = tuned
    return strokes, clear if any_boxes else None


def _timed_as(path: np.ndarray, timing: np.ndarray) -> np.ndarray:
    """``path`` (L, d) re-timed along itself so that at every sample the hand has covered the
    fraction of its length that ``timing`` (L, d) has covered of its own: the fine-tune bends
    where the hand goes, and the stroke keeps its demonstrations' pace along the way (a
    tuned stroke that dawdles, then rushes over the box, would be played at the pace of
    its rush)."""

    def covered(y: np.ndarray) -> np.ndarray:
        run = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(y[:, :3], axis=0), axis=1))])
        return run / run[-1] if run[-1] > 0 else np.linspace(0.0, 1.0, len(y))

    own, wanted = covered(path), covered(timing)
    return np.column_stack([np.interp(wanted, own, path[:, j]) for j in range(path.shape[1])])


def _holds(box: Box, points: np.ndarray) -> bool:
    """Whether ``box`` grown by its margin holds one of ``points`` (n, 3)."""
    inside = np.abs(points - np.asarray(box.centre)) < np.asarray(box.grown)
    return bool(inside.all(axis=1).any())


def _box_turned(box: Box, turn: np.ndarray) -> Box:
    """The axis-aligned box in a frame turned by ``turn`` (3, 3) about the vertical that
    holds ``box`` grown by its margin (the same margin; the box itself in world axes)."""
    half = np.abs(turn) @ np.asarray(box.grown) - box.margin
    return Box(tuple(turn @ np.asarray(box.centre)), tuple(half), box.margin)


def _through(initial: np.ndarray, tuned: np.ndarray, boxes: Sequence[Box]) -> np.ndarray:
    """Straight lines ``(L, d)`` from the start of ``tuned`` through its samples where
    ``initial`` ran deepest into each box it entered (none without boxes), to its end, at
    those samples' times."""
    knots = {0, len(tuned) - 1}
    if boxes:
        depth = box_penetration(initial, *_grown(boxes))  # (M, L)
        knots |= {int(np.argmax(d)) for d in depth if d.max() > 0}
    knots = sorted(knots)
    samples = np.arange(len(tuned))
    return np.stack(
        [np.interp(samples, knots, tuned[knots, j]) for j in range(tuned.shape[1])], axis=1
    )


def _grown(boxes: Sequence[Box]) -> tuple[np.ndarray, np.ndarray]:
    """Centres and half extents grown by their margins, (M, 3) each."""
    centres = np.array([box.centre for box in boxes])
    return centres, np.array([box.grown for box in boxes])
