"""The paper's robot experiment: a model of handwritten digits drives the arm, with no robot
demonstration at all.

A CVAE-DMP trained on 2-D handwriting (the built-in digits of ``cvae-dmp demo``) generates
the stroke of one of its tasks in the table plane, from the hand to the task's end, and the
generic :class:`~cvae_dmp.robot.executor.Executor` tracks it as the one stroke of a skill
whose only waypoint is the goal:

``reach``
    The stroke from the hand to the goal (the paper's digit 1), the hand coming down as it
    nears the goal in the plane (the teacher's funnel: :class:`~cvae_dmp.robot.teacher.
    Geometry`).
``push``
    The stroke from the hand to just short of the goal (the teacher's ``contact`` distance
    back along the cube-to-goal line, where the hand ends as it pushes the cube onto the
    goal), fine-tuned through two via-points on that line behind the cube (the paper's
    digit 2 "bent through a via-point behind the object"): the teacher's push start,
    ``contact + standoff`` behind the cube, at :data:`VIA_TIMES` ``[0]``, and the point of
    contact at :data:`VIA_TIMES` ``[1]``, so the hand meets the cube moving along the line.
    From the first via-point on the hand is at push height; the executor follows the
    cube-to-goal line as it does for the learned push.

The task is the paper's choice (:data:`PAPER_TASKS`) or, as the paper leaves for later work,
chosen per scene: for the push, :meth:`~cvae_dmp.model.CVAEDMP.finetune` with
``source=None`` tries every task and keeps the one whose fine-tune meets the via-points at
the lowest loss; for the reach, which no via-point constrains, the task whose stroke is the
shortest. A handwritten stroke's pace
is the writer's, not an arm's, so the stroke is re-timed along its path: the hand moves at
the arm's speed (:data:`~cvae_dmp.robot.workspace.PANDA`) up to the first via-point (reach:
the whole way) and at the teacher's ``push_speed`` after it.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from cvae_dmp.model import CVAEDMP
from cvae_dmp.robot.skills import Entries, Plan, Skill
from cvae_dmp.robot.tasks import TaskSpec, Waypoint
from cvae_dmp.robot.teacher import Geometry
from cvae_dmp.robot.workspace import PANDA

__all__ = ["PAPER_TASKS", "VIA_TIMES", "check_handwriting_model", "handwriting_plan"]

#: The paper's choice of handwriting task per robot task: digit 1 reaches, digit 2 pushes.
PAPER_TASKS: Mapping[str, str] = {"reach": "1", "push": "2"}
#: When (fractions of the stroke) the push passes its via-points behind the cube and at it.
#: Chosen on tuning seeds: docs/robot.md ("The paper's experiment").
VIA_TIMES = (0.75, 0.85)

_REACH = TaskSpec("reach")
_PUSH = TaskSpec("push", (Waypoint("goal"),), axis=("object", "goal"), follow=True)


def check_handwriting_model(model: CVAEDMP) -> None:
    """Raise ValueError unless ``model`` generates 2-D strokes (a model of handwriting)."""
    if model.dmp.n_dims != 2:
        raise ValueError(
            f"model: the handwriting method needs a model of 2-D strokes (handwriting, "
            f"`cvae-dmp train` on the built-in digits), got one of {model.dmp.n_dims}-D "
            f"strokes ({list(model.task_names)[:4]}...)"
        )


def handwriting_plan(
    model: CVAEDMP,
    task: str,
    scene: Entries,
    handwriting_task: str | None = None,
    geometry: Geometry | None = None,
) -> tuple[Plan, Skill, str]:
    """The world stroke of one scene made from a handwriting model (see the module).

    Parameters
    ----------
    model : CVAEDMP
        A model of 2-D strokes.
    task : {"reach", "push"}
        The robot task (ours or panda-gym's).
    scene : mapping of str to ndarray
        The observation entries at reset (``ee``, ``object``, ``goal``).
    handwriting_task : str, optional
        The model's task to use (:data:`PAPER_TASKS` ``[task]`` is the paper's); None
        chooses it (see the module).
    geometry : Geometry, optional
        The teacher's distances (push height, contact, standoff, funnel, push speed).

    Returns
    -------
    plan : Plan
        One stroke, shape (1, L, 4): ``(x, y, z, 0)`` (the gripper is not used).
    skill : Skill
        Its pace and its waypoint (the goal), for the executor.
    chosen : str
        The handwriting task used.

    Raises
    ------
    ValueError
        For a task other than reach and push, a model that is not 2-D, or a task the model
        lacks.
    """
    if task not in PAPER_TASKS:
        raise ValueError(f"task: the handwriting method plays {list(PAPER_TASKS)}, not {task!r}")
    check_handwriting_model(model)
    if handwriting_task is not None and handwriting_task not in model.task_names:
        raise ValueError(
            f"handwriting task: {handwriting_task!r} is not one of the model's "
            f"{list(model.task_names)}"
        )
    geometry = Geometry() if geometry is None else geometry
    ee, goal = (np.asarray(scene[name], dtype=np.float64) for name in ("ee", "goal"))
    if task == "reach":
        tasks = model.task_names if handwriting_task is None else (handwriting_task,)
        strokes = [model.generate(n, ee[:2], goal[:2], sample=False).positions[0] for n in tasks]
        shortest = int(np.argmin([_length(stroke) for stroke in strokes]))
        plane, chosen = strokes[shortest], tasks[shortest]
        spec, offset, height, last = _REACH, np.zeros(3), goal[2], None
    else:
        cube = np.asarray(scene["object"], dtype=np.float64)
        line = goal[:2] - cube[:2]
        along = line / max(float(np.linalg.norm(line)), 1e-9)
        behind = cube[:2] - (geometry.contact + geometry.standoff) * along
        touch = cube[:2] - geometry.contact * along
        end = goal[:2] - geometry.contact * along
        result = model.finetune(
            handwriting_task, ee[:2], end, via_points=[behind, touch], via_times=VIA_TIMES
        )
        plane, chosen = result.trajectories.positions[0], result.trajectories.tasks[0]
        height = cube[2] + geometry.push_height
        spec, offset = _PUSH, np.array([-geometry.contact, 0.0, height - goal[2]])
        last = VIA_TIMES[0]
    n_steps = len(plane)
    if last is None:
        path, at = np.column_stack([plane, _heights(plane, ee[2], height, geometry)]), n_steps - 1
    else:
        path, at = _lowered(plane, round(last * (n_steps - 1)), ee[2], height, geometry)
    stroke, ticks = _retimed(np.column_stack([path, np.zeros(len(path))]), at, n_steps, geometry)
    skill = Skill(
        spec,
        spec.stroke_names(),
        offset[None],
        np.zeros(2),
        np.array([ticks]),
        np.array([PANDA.speed]),
        np.zeros((1, 0, n_steps, 4)),
        np.zeros((0, 3)),
    )
    return Plan((stroke[None],), (0,)), skill, chosen


def _length(path: np.ndarray) -> float:
    """The length of a path (L, d)."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def _heights(plane: np.ndarray, start: float, low: float, geometry: Geometry) -> np.ndarray:
    """Heights (L,) along a plane path (L, 2) from the hand's ``start`` down to ``low`` at
    its end, no faster than evenly over the samples and no lower than the teacher's funnel
    over the plane distance left."""
    funnel = low + geometry.height_over(np.linalg.norm(plane - plane[-1], axis=1))
    even = start + (low - start) * np.arange(len(plane)) / max(len(plane) - 1, 1)
    return np.maximum(even, np.minimum(start, funnel))


def _lowered(
    plane: np.ndarray, at: int, start: float, low: float, geometry: Geometry
) -> tuple[np.ndarray, int]:
    """A push's plane path (L, 2) in 3-D: evenly from the hand's ``start`` height to the
    teacher's ``hover`` over push height ``low`` up to sample ``at`` (behind the cube),
    straight down there, and on at ``low``: shape (L + 1, 3), the push from sample
    ``at + 1`` of it on."""
    high = low + geometry.hover
    approach = start + (high - start) * np.arange(at + 1) / max(at, 1)
    heights = np.concatenate([approach, np.full(len(plane) - at, low)])
    path = np.column_stack([np.insert(plane, at + 1, plane[at], axis=0), heights])
    return path, at + 1


def _retimed(
    stroke: np.ndarray, at: int, n_steps: int, geometry: Geometry
) -> tuple[np.ndarray, float]:
    """``stroke`` (K, 4) resampled to ``n_steps`` samples even in time where the hand moves at
    the arm's speed up to sample ``at`` and at the push speed after it, and the ticks it then
    takes."""
    steps = np.linalg.norm(np.diff(stroke[:, :3], axis=0), axis=1)  # (K - 1,)
    speeds = np.where(np.arange(len(steps)) < at, PANDA.speed, geometry.push_speed)
    clock = np.concatenate([[0.0], np.cumsum(steps / speeds)])
    ticks = float(clock[-1])
    even = np.linspace(0.0, ticks, n_steps)
    columns = [np.interp(even, clock, stroke[:, j]) for j in range(stroke.shape[1])]
    return np.column_stack(columns), ticks
