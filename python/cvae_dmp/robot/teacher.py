"""The scripted, model-free demonstrator: one expert per task, in world coordinates.

:func:`teacher_policy` returns a fresh callable per episode. It maps the adapter's entries
(``ee``, ``gripper``, ``object``, ``goal``; see :meth:`~cvae_dmp.robot.adapters.Adapter.read`)
to an end-effector target (3,) and a gripper command in [0, 1] (1 closes); the adapter turns
them into the environment's action. It is the source of the demonstrations
(:mod:`cvae_dmp.robot.demos`) and the ``scripted`` baseline.

reach
    Straight to the goal, from above where the goal lies on an object (the height above the
    goal shrinks with the distance left in the plane).
push
    Above a start point behind the cube on the cube-to-goal line, clear of it, down to push
    height there, then in to the cube and on along the line at a steady pace, at push
    height all the way; a cube heading off the line is turned back by pushing it off
    centre. A pusher that lost the cube waits while it slides; only then does it lift and
    start again (a rare fallback).
pick_place
    Above the cube with open fingers, down, close, lift, carry the cube to the goal (on the
    table or in the air) and hold it there; a cube that slipped out is picked again.
pick_place_wall
    The same, lifted higher (``wall_lift``): over the wall that stands between the cube and
    the goal.
pick_place_rotate
    Pick and place with the hand turned to the block's heading to grasp it and to the
    goal's to set it down (the nearer of two headings half a turn apart), going no lower
    until turned.
reach_obstacle, pick_place_obstacle
    Reach and pick and place told of the box in the way (the ``obstacle`` entry): where
    the straight move to the target would cross the box's footprint (grown by
    ``clearance``) below its top plus ``clearance``, up first where the hand is, then over
    at that height.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from cvae_dmp.robot.workspace import PANDA, Workspace

__all__ = ["TASKS", "Geometry", "Policy", "teacher_policy"]

#: A policy: the adapter's entries -> (end-effector target (3,), grip in [0, 1]), and where
#: the hand turns, the hand's heading (rad about the vertical) as a third value.
Policy = Callable[
    [dict[str, np.ndarray]], tuple[np.ndarray, float] | tuple[np.ndarray, float, float]
]


@dataclass(frozen=True)
class Geometry:
    """The teacher's distances (m): a 4 cm cube on a table at ``z = 0``, a Panda hand.

    Attributes
    ----------
    hover : float
        Height of the end effector over the cube centre while moving above it.
    funnel, rise : float
        Moving to a point on or near an object the end effector stays ``funnel`` times the
        plane distance left, at most ``rise``, above it (so it does not hit the object).
    descent : float
        Push: largest drop of the target per tick when going down to push height (at the
        start point, clear of the cube).
    contact : float
        Push: cube centre to end effector in contact (half the cube plus half the fingers).
    standoff : float
        Push: extra distance behind the cube of the start point, where the hand goes down
        (far enough that the fingers clear the cube).
    push_height : float
        Push: end-effector height over the cube centre while pushing.
    push_speed : float
        Push: how far along the cube-to-goal line the pusher is sent each tick, from where
        it is (it moves in to the cube and pushes it at this pace).
    push_lead : float
        Push: the farthest the pusher's target runs ahead of the hand in the plane.
    steer : float
        Push: the pusher's target offset from the cube-to-goal line per unit sine of the
        angle by which the cube heads off it, on the other side (the cube, pushed off
        centre, turns back towards the line).
    off_line : float
        Push: lateral distance from the line (or lead over the cube) at which the pusher has
        lost the cube: it waits at push height while the cube slides, then starts again.
    still : float
        Push: the cube counts as sliding while it moves more than this per tick (its
        heading is the direction of that move).
    workspace : Workspace
        Where the hand, pointing down, reaches push height; the push start is moved within
        it.
    aligned : float
        Distance in the plane within which the end effector counts as above its point.
    lift : float
        Pick and place: height of the cube centre over its start while it is carried
        (half of it is reached before the cube moves in the plane).
    grasp_ticks : int
        Pick and place: ticks the fingers are given to close.
    lost : float
        Pick and place: distance from the end effector beyond which the cube was dropped.
    wall_lift : float
        Pick and place over the wall: the ``lift`` that carries the cube clear of the wall
        (6 cm high, ``cvae_dmp.robot.envs.WALL_HALF``; the cube's bottom 4 cm above it).
    clearance : float
        Obstacle scenes: how far the hand keeps from the box, above it and around its
        footprint (a carried cube hangs 2 cm below the hand).
    turned : float
        Pick and place with a heading: the hand goes no lower while it is farther than this
        (rad) from the heading it turns to.
    """

    hover: float = 0.06
    funnel: float = 0.5
    rise: float = 0.1
    descent: float = 0.03
    contact: float = 0.035
    standoff: float = 0.035
    push_height: float = 0.01
    push_speed: float = 0.02
    push_lead: float = 0.03
    steer: float = 0.015
    off_line: float = 0.03
    workspace: Workspace = PANDA
    aligned: float = 0.01
    still: float = 0.002
    lift: float = 0.04
    grasp_ticks: int = 2
    lost: float = 0.03
    wall_lift: float = 0.12
    clearance: float = 0.04
    turned: float = 0.05

    def height_over(self, left: float | np.ndarray) -> float | np.ndarray:
        """Height to keep over a target point at the plane distance ``left`` (m; an array
        gives an array): ``funnel`` times it, at most ``rise``."""
        return np.minimum(self.funnel * left, self.rise)


def _funnel(ee: np.ndarray, point: np.ndarray, geometry: Geometry) -> float:
    """Height to keep over a target ``point`` (3,), from the plane distance left to it."""
    return float(geometry.height_over(float(np.linalg.norm(point[:2] - ee[:2]))))


def _reach(geometry: Geometry) -> Policy:
    def policy(entries: dict[str, np.ndarray]) -> tuple[np.ndarray, float]:
        goal = entries["goal"]
        on_object = not np.allclose(entries["object"], goal)
        height = _funnel(entries["ee"], goal, geometry) if on_object else 0.0
        return goal + np.array([0.0, 0.0, height]), 0.0

    return policy


def _push(geometry: Geometry) -> Policy:
    phase, last, carrot = "above", None, np.zeros(2)

    def policy(entries: dict[str, np.ndarray]) -> tuple[np.ndarray, float]:
        nonlocal phase, last, carrot
        ee, cube, goal = entries["ee"], entries["object"], entries["goal"]
        velocity = np.zeros(2) if last is None else cube[:2] - last[:2]  # per tick
        last = cube
        sliding = float(np.linalg.norm(velocity)) > geometry.still
        direction, normal = _line(cube, goal)
        start = geometry.workspace.clamp(
            cube[:2] - (geometry.contact + geometry.standoff) * direction
        )
        offset = ee[:2] - cube[:2]
        along, lateral = float(offset @ direction), float(offset @ normal)
        low = cube[2] + geometry.push_height
        high = cube[2] + geometry.hover
        lost = abs(lateral) > geometry.off_line or along > -geometry.contact + geometry.off_line
        if phase == "push" and lost:
            if sliding:
                return np.append(ee[:2], low), 0.0  # wait at push height while it slides
            phase = "lift"
        if phase == "lift":
            if ee[2] > high - geometry.aligned:
                phase = "above"
            return np.append(ee[:2], high), 0.0
        if phase == "above":
            if np.linalg.norm(ee[:2] - start) < geometry.aligned:
                phase = "down"
            return np.append(start, high + _funnel(ee, start, geometry)), 0.0
        if phase == "down":
            if ee[2] < low + geometry.aligned:
                phase, carrot = "push", start.copy()
            return np.append(start, max(low, ee[2] - geometry.descent)), 0.0
        # The target moves in at push height and on along the line at a steady pace (kept
        # near the hand). Beside the line it goes to the side opposite the one the cube
        # heads off to: pushed off centre, the cube turns back towards the line.
        heading = velocity / np.linalg.norm(velocity) if sliding else direction
        drift = float(heading[0] * direction[1] - heading[1] * direction[0])
        side = -geometry.steer * drift - float((carrot - cube[:2]) @ normal)
        side = float(np.clip(side, -geometry.push_speed / 2, geometry.push_speed / 2))
        carrot = carrot + geometry.push_speed * direction + side * normal
        lead = carrot - ee[:2]
        carrot = ee[:2] + lead / max(float(np.linalg.norm(lead)) / geometry.push_lead, 1.0)
        return np.append(carrot, low), 0.0

    return policy


def _line(cube: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The unit vector (2,) from ``cube`` to ``goal`` in the plane, and its left normal."""
    line = goal[:2] - cube[:2]
    direction = line / max(float(np.linalg.norm(line)), 1e-9)
    return direction, np.array([-direction[1], direction[0]])


def _pick_place(geometry: Geometry) -> Policy:
    phase, ticks, floor = "above", 0, 0.0

    def policy(entries: dict[str, np.ndarray]) -> tuple[np.ndarray, float]:
        nonlocal phase, ticks, floor
        ee, cube, goal = entries["ee"], entries["object"], entries["goal"]
        if phase in ("lift", "carry") and np.linalg.norm(ee - cube) > geometry.lost:
            phase = "above"
        if phase == "above":
            if np.linalg.norm(ee[:2] - cube[:2]) < geometry.aligned:
                phase = "down"
            return cube + np.array([0.0, 0.0, geometry.hover]), 0.0
        if phase == "down":
            if ee[2] < cube[2] + geometry.aligned / 2:
                phase, ticks, floor = "close", 0, float(cube[2])
            return cube.copy(), 0.0
        if phase == "close":
            ticks += 1
            if ticks >= geometry.grasp_ticks:
                phase = "lift"
            return cube.copy(), 1.0
        held = ee - cube
        safe = floor + geometry.lift
        if phase == "lift":  # up first: a cube dragged over the table slips out
            if cube[2] > floor + geometry.lift / 2:
                phase = "carry"
            return np.append(ee[:2], safe + held[2]), 1.0
        far = np.linalg.norm(goal[:2] - cube[:2]) > 2 * geometry.aligned
        height = max(goal[2], safe) if far else goal[2]
        return np.append(goal[:2], height) + held, 1.0

    return policy


def _crosses(start: np.ndarray, end: np.ndarray, centre: np.ndarray, half: np.ndarray) -> bool:
    """Whether the segment from ``start`` to ``end`` (2,) meets the rectangle ``centre +-
    half`` (2,) (the slab test)."""
    low, high = 0.0, 1.0
    for axis in range(2):
        move = end[axis] - start[axis]
        near, far = centre[axis] - half[axis] - start[axis], centre[axis] + half[axis] - start[axis]
        if move == 0.0:
            if near > 0.0 or far < 0.0:
                return False
            continue
        a, b = sorted((near / move, far / move))
        low, high = max(low, a), min(high, b)
    return low <= high


def _avoiding(policy: Policy, geometry: Geometry) -> Policy:
    """``policy`` that goes over the ``obstacle`` entry's box (see the module)."""

    def avoid(entries: dict[str, np.ndarray]) -> tuple[np.ndarray, float]:
        target, grip = policy(entries)
        ee, box = entries["ee"], entries["obstacle"]
        top = box[2] + box[5] + geometry.clearance
        footprint = box[3:5] + geometry.clearance
        if target[2] >= top or not _crosses(ee[:2], target[:2], box[:2], footprint):
            return target, grip
        if ee[2] < top - geometry.aligned:
            return np.append(ee[:2], top), grip
        return np.append(target[:2], top), grip

    return avoid


#: How far the hand turns from its neutral heading (rad; the environment's range is 2.5).
HAND_REACH = 2.0


def _turning(policy: Policy, geometry: Geometry) -> Policy:
    """``policy`` (a pick and place) with the hand turned about the vertical: to the object's
    heading until the object is lifted (the fingers close across its width), then to the
    goal's; of the headings half a turn apart (the block's symmetry) the nearest the hand's,
    within the hand's range. The hand goes no lower while it is farther than
    ``geometry.turned`` from that heading."""
    floor: float | None = None

    def turn(entries: dict[str, np.ndarray]) -> tuple[np.ndarray, float, float]:
        nonlocal floor
        target, grip = policy(entries)
        if floor is None:
            floor = float(entries["object"][2])
        lifted = grip > 0.5 and entries["object"][2] > floor + geometry.aligned
        hand = float(entries["ee_heading"][0])
        wanted = float(entries["goal_heading" if lifted else "object_heading"][0])
        heading = hand + (wanted - hand + np.pi / 2) % np.pi - np.pi / 2
        if abs(heading) > HAND_REACH:
            heading -= np.sign(heading) * np.pi
        if abs(heading - hand) > geometry.turned:
            target = np.append(target[:2], max(float(target[2]), float(entries["ee"][2])))
        return target, grip, heading

    return turn


#: task -> the policy factory.
TASKS: dict[str, Callable[[Geometry], Policy]] = {
    "reach": _reach,
    "push": _push,
    "pick_place": _pick_place,
    "pick_place_wall": lambda geometry: _pick_place(replace(geometry, lift=geometry.wall_lift)),
    "reach_obstacle": lambda geometry: _avoiding(_reach(geometry), geometry),
    "pick_place_obstacle": lambda geometry: _avoiding(_pick_place(geometry), geometry),
    "pick_place_rotate": lambda geometry: _turning(_pick_place(geometry), geometry),
}


def teacher_policy(task: str, geometry: Geometry | None = None) -> Policy:
    """A fresh scripted expert for one episode of ``task``.

    Parameters
    ----------
    task : {"reach", "push", "pick_place", "pick_place_wall", "reach_obstacle", \
"pick_place_obstacle", "pick_place_rotate"}
    geometry : Geometry, optional
        The distances it works with (the default fits both our and panda-gym's scenes).

    Returns
    -------
    Policy
        ``policy(entries) -> (target, grip)``: ``target`` (3,) the wanted end-effector
        position (m), ``grip`` in [0, 1] (1 closes the fingers); for
        ``"pick_place_rotate"`` also the hand's heading (rad). It keeps its phase, so use
        one per episode.

    Raises
    ------
    ValueError
        For an unknown task.
    """
    if task not in TASKS:
        raise ValueError(f"task: expected one of {list(TASKS)}, got {task!r}")
    return TASKS[task](Geometry() if geometry is None else geometry)
