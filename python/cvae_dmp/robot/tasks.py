"""Declarative task specs: what the generic executor knows of a task, and nothing more.

A spec names observation entries (those of :meth:`~cvae_dmp.robot.adapters.Adapter.read`)
and events of the demonstrations. The motion is a chain of strokes, each ending at a
:class:`Waypoint`: near an entry, at an event of the demonstrations (the moment an object
starts to move, as at the contact of a push or the lift of a grasp; the moment the gripper
command first changes; the end of the episode). Two entries may orient the waypoints by their
horizontal direction. Where the hand turns about the vertical (pose strokes), each waypoint
also names the heading entry the hand's heading is anchored to there (the object's, the
goal's, or ``"world"``: a fixed heading). Where exactly each stroke ends relative to its
entries, with which grip, and how long it takes, is learned from the demonstrations
(:mod:`cvae_dmp.robot.skills`): no offsets, heights, headings, phases or thresholds are
written here.

Specs are found in the demonstrations (:mod:`cvae_dmp.robot.outline`); the hand-written
ones of :data:`SPECS` are references that the inferred outlines are tested and measured
against.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace

__all__ = ["EVENTS", "SPECS", "WORLD", "TaskSpec", "Waypoint", "spec_for"]

#: The events that end a stroke, and the context entry of the demonstrations that times them
#: (``{entry}`` is the waypoint's entry).
EVENTS: dict[str, str | None] = {"moves": "{entry}_moves", "grip": "grip_changes", "end": None}
#: The heading anchor of a waypoint whose heading is fixed in the world (no entry's).
WORLD = "world"


@dataclass(frozen=True)
class Waypoint:
    """Where a stroke ends: near ``entry``, at ``event``.

    Attributes
    ----------
    entry : str
        The observation entry the stroke ends near (plus an offset learned from the demos).
    event : {"moves", "grip", "end"}
        When: as the object ``of`` starts to move, as the gripper command first changes, or
        at the end of the demonstration.
    of : str or None
        For ``"moves"``, the object whose motion times it (``entry`` when not given); None
        for the other events.
    heading : str or None
        Where the hand turns about the vertical: the heading entry (``"object_heading"``,
        ``"goal_heading"``) its heading at the waypoint is anchored to (plus an offset
        learned from the demos), or :data:`WORLD` for a fixed heading; None where the task
        does not turn the hand.
    """

    entry: str
    event: str = "end"
    of: str | None = None
    heading: str | None = None

    def __post_init__(self) -> None:
        if self.heading is not None and not isinstance(self.heading, str):
            raise ValueError(f"heading: expected an entry name or None, got {self.heading!r}")
        if self.event not in EVENTS:
            raise ValueError(f"event: expected one of {list(EVENTS)}, got {self.event!r}")
        if self.event != "moves" and self.of is not None:
            raise ValueError(f"of: only a 'moves' event names an object, got {self.of!r}")
        if self.event == "moves" and self.of is None:
            object.__setattr__(self, "of", self.entry)

    @property
    def timing(self) -> str | None:
        """The context entry that times the event (None for the end)."""
        template = EVENTS[self.event]
        return None if template is None else template.format(entry=self.of)


@dataclass(frozen=True)
class TaskSpec:
    """The geometry of one task, by observation entry names.

    Attributes
    ----------
    task : str
        The task's name in the demonstrations.
    waypoints : tuple of Waypoint
        Where each stroke ends, in order; the last one's event is ``"end"``.
    axis : (str, str) or None
        Entries whose horizontal direction, from the first to the second, is the x-axis of
        the frame in which the waypoints' offsets are learned and placed (the push
        direction); world axes when None.
    follow : bool
        Whether the executor turns the motion with the axis as it is each tick (the line
        from a pushed object to the goal re-aims the rest of the push), rather than keeping
        the frame of the scene at planning. Only for an object that is not held: a held
        object moves with the hand, the line then turns with every lateral move of the
        hand, and the motion loses its pull back to the line (measured on Meta-World's
        push-v3, which carries the puck: 10/10 without, 0/10 with).
    """

    task: str
    waypoints: tuple[Waypoint, ...] = (Waypoint("goal"),)
    axis: tuple[str, str] | None = None
    follow: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "waypoints", tuple(self.waypoints))
        if not self.waypoints or self.waypoints[-1].event != "end":
            raise ValueError(f"waypoints: the last one must end the motion, got {self.waypoints}")
        if self.axis is not None and len(self.axis) != 2:
            raise ValueError(f"axis: expected two entry names, got {self.axis}")
        if self.follow and self.axis is None:
            raise ValueError("follow: the frame can only follow an axis; got none")
        if len({w.heading is None for w in self.waypoints}) > 1:
            raise ValueError(
                f"waypoints: either every waypoint names a heading or none does, got "
                f"{[w.heading for w in self.waypoints]}"
            )

    @property
    def turns(self) -> bool:
        """Whether the hand turns about the vertical: its waypoints name headings."""
        return self.waypoints[0].heading is not None

    @property
    def entries(self) -> tuple[str, ...]:
        """Every observation entry the spec names (besides the end effector)."""
        headings = (w.heading for w in self.waypoints if w.heading not in (None, WORLD))
        named = (*(w.entry for w in self.waypoints), *(self.axis or ()), *headings)
        return tuple(dict.fromkeys(named))

    @property
    def timings(self) -> tuple[str, ...]:
        """The context entries that time the waypoints before the last."""
        return tuple(w.timing for w in self.waypoints[:-1])

    def describe(self) -> str:
        """The spec in one line: ``entry@event`` per waypoint (``moves:of`` where the mover is
        another entry; `` turned to heading`` where the hand turns), the axis and whether it is
        followed."""
        points = ", ".join(
            f"{w.entry}@{w.event}"
            + (f":{w.of}" if w.of not in (None, w.entry) else "")
            + ("" if w.heading is None else f" turned to {w.heading}")
            for w in self.waypoints
        )
        axis = "world axes" if self.axis is None else f"axis {self.axis[0]} -> {self.axis[1]}"
        return f"{points}; {axis}" + (", followed" if self.follow else "")

    def stroke_names(self) -> tuple[str, ...]:
        """The model's task name of each stroke: ``task`` alone, else ``task:0``, ``task:1``."""
        if len(self.waypoints) == 1:
            return (self.task,)
        return tuple(f"{self.task}:{i}" for i in range(len(self.waypoints)))

    def check_entries(self, available: Iterable[str], where: str) -> None:
        """Raise if the spec names an entry that ``where`` does not provide.

        Raises
        ------
        ValueError
            Naming the missing entries and the available ones.
        """
        available = tuple(available)
        missing = [name for name in self.entries if name not in available]
        if missing:
            raise ValueError(
                f"task {self.task!r} names observation entries {missing} that {where} "
                f"lacks; it has {list(available)}"
            )


#: The hand-written references. Our table-top tasks and panda-gym's. Reach: to the goal.
#: Push: to the cube as it starts to move, then to the goal, placed along the cube-to-goal
#: line, which the push follows as the cube moves. Pick and place (also over a wall): to the
#: cube where the fingers close, on to where it is lifted, then to the goal.
SPECS: dict[str, TaskSpec] = {
    "reach": TaskSpec("reach"),
    "push": TaskSpec(
        "push",
        (Waypoint("object", "moves"), Waypoint("goal")),
        axis=("object", "goal"),
        follow=True,
    ),
    "pick_place": TaskSpec(
        "pick_place",
        (Waypoint("object", "grip"), Waypoint("object", "moves"), Waypoint("goal")),
        axis=("object", "goal"),
    ),
}
#: Over the wall the strokes are those of pick and place; the carry's shape differs.
SPECS["pick_place_wall"] = replace(SPECS["pick_place"], task="pick_place_wall")
#: Pick and place with a turn: the hand turned to the block's heading to grasp and lift it,
#: to the goal's to set it down.
SPECS["pick_place_rotate"] = TaskSpec(
    "pick_place_rotate",
    (
        Waypoint("object", "grip", heading="object_heading"),
        Waypoint("object", "moves", heading="object_heading"),
        Waypoint("goal", heading="goal_heading"),
    ),
    axis=("object", "goal"),
)

#: Meta-World's MT10 (:mod:`cvae_dmp.robot.adapters.metaworld`), from what its experts do
#: (``metaworld.policies``). ``object`` is the task's first object: the puck, the door,
#: drawer or window handle, the button, the peg. Reach: to the goal. Push, pick-place and
#: peg-insert-side: down to the object where the fingers close, on to where it starts to
#: move, then to the goal (push and pick-place placed along the object-to-goal line). The
#: others keep one grip throughout: to the handle or button where it starts to move, then to
#: the goal (the handle's or button's place when the task is done). "Starts to move" is
#: counted from where the object rests (:func:`cvae_dmp.robot.demos.motion_onset`): the peg
#: settles after the reset and the open drawer creeps shut by itself, slowly.
_GRASP = (Waypoint("object", "grip"), Waypoint("object", "moves"), Waypoint("goal"))
_CONTACT = (Waypoint("object", "moves"), Waypoint("goal"))
SPECS.update(
    {
        "reach-v3": TaskSpec("reach-v3"),
        "push-v3": TaskSpec("push-v3", _GRASP, axis=("object", "goal")),
        "pick-place-v3": TaskSpec("pick-place-v3", _GRASP, axis=("object", "goal")),
        "peg-insert-side-v3": TaskSpec("peg-insert-side-v3", _GRASP),
        **{
            task: TaskSpec(task, _CONTACT)
            for task in (
                "door-open-v3",
                "drawer-open-v3",
                "drawer-close-v3",
                "button-press-topdown-v3",
                "window-open-v3",
                "window-close-v3",
            )
        },
    }
)


def spec_for(task: str) -> TaskSpec:
    """The hand-written reference spec of a task name.

    Raises
    ------
    ValueError
        For a task without a spec, listing the known ones.
    """
    if task not in SPECS:
        raise ValueError(f"task: no spec for {task!r}; known tasks: {list(SPECS)}")
    return SPECS[task]
