"""The one executor: track a chain of planned ``(x, y, z, grip)`` strokes in closed loop.

Pose strokes ``(x, y, z, grip, heading)`` are tracked alike, the DMP's heading sent as the
hand's heading target (:mod:`cvae_dmp.robot.skills`).

Each stroke becomes a DMP whose force reproduces it exactly (its inverse dynamics, in world
axes). Every control tick the executor reads the observation, moves the DMP's goal to where
the skill says the stroke ends in the scene as it is now (its anchor entry plus the learned
offset), and advances the DMP state with :func:`cvae_dmp.step` at the demonstrations' pace
(their median ticks per stroke, slowed where the planned stroke would move the hand faster
than the demonstrations' typical top speed or than the arm's workspace allows, unless it
opens or closes the gripper), so an anchor that moves bends the rest of the motion instead
of being missed. Where the spec asks for it (:attr:`~cvae_dmp.robot.tasks.TaskSpec.follow`),
the DMP (its state, forces and goal offsets) also turns with the axis's horizontal direction
as the entries are now, about the current waypoint's entry: a pushed cube that drifts off
its line to the goal turns the rest of the push onto the new line, so the hand stays behind
it; the DMP state also moves with half of the object's (the axis's first entry's) move
across the line each tick (:attr:`Executor.drift`), so a cube that slides off sideways does
not leave the hand beside it. The hand is sent to the DMP position, and the gripper command
is the DMP's grip dimension, clipped to [0, 1], as the demonstrators commanded it (the
adapter turns it into the environment's action: open or closed for ours and panda-gym,
Meta-World's effort). The phase waits while the arm lags behind the DMP by more than
:attr:`Executor.lag` (the hand, or its setpoint where the adapter reads one: a mocap hand
trails its setpoint as the demonstrations' did), at most :attr:`Executor.patience` ticks in
a row. A stroke played to its end holds there until the hand itself has arrived (within
:attr:`Executor.arrive`, at most :attr:`Executor.arrive_patience` ticks): the demonstrators
closed a grip or turned to the next motion where their hand was, not where a clock said it
should be. The next stroke then starts from its end position at rest, as it was planned (a
planned stroke is a DMP rollout from rest, and its force reproduces it from rest only); after
the last the hand holds the (moving) goal.
Where the adapter declares its arm's :class:`~cvae_dmp.robot.workspace.Workspace`, the
hand's targets (and the DMP goal) are kept within it and its strokes no faster than its
speed. Nothing here depends on the task or the environment family.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cvae_dmp.dynamics import DMPConfig, inverse_dynamics, step
from cvae_dmp.robot.adapters.base import commanded
from cvae_dmp.robot.skills import Entries, Skill, scene_frame, top_speed
from cvae_dmp.robot.workspace import Workspace

__all__ = ["Executor"]


class Executor:
    """Closed-loop tracking of one episode's strokes.

    Parameters
    ----------
    strokes : sequence of ndarray, shape (L, 4) or (L, 5)
        The planned world strokes of the episode, in order (x, y, z in metres, grip; and
        the heading in radians for pose strokes).
    skill : Skill
        Where each stroke's goal lies in a scene, and the pace (ticks per stroke).
    scene : mapping of str to ndarray
        The observation entries at planning time (they fix the spec's frame).
    ends : sequence of int, optional
        The skill's waypoint each stroke ends at (:attr:`~cvae_dmp.robot.skills.Plan.ends`);
        every waypoint in order by default. A stroke that spans several waypoints takes
        their ticks together.
    lag : float
        The phase waits while the hand (its setpoint where the entries have one) is farther
        than this from the DMP position (m). Chosen on tuning seeds: docs/robot.md.
    patience : int
        Ticks in a row the phase waits at most.
    drift : float
        Where the spec follows its axis: the fraction of the object's move across the line
        in a tick that the DMP state moves with it (within a stroke), so that the hand stays
        behind a cube that slides along it off its line. Chosen on tuning seeds:
        docs/robot.md.
    workspace : Workspace, optional
        Where the arm reaches and how fast it moves (the adapter's): targets beyond it are
        moved within it, and strokes are played no faster than its speed.
    arrive : float
        A stroke hands over to the next once the hand (``ee``, not its setpoint) is this
        close to the stroke's end (m), or after :attr:`arrive_patience` ticks. Chosen on
        tuning seeds: docs/metaworld.md ("Arriving at each waypoint").
    arrive_patience : int
        Ticks a played stroke holds at its end at most.
    """

    def __init__(
        self,
        strokes: Sequence[np.ndarray],
        skill: Skill,
        scene: Entries,
        ends: Sequence[int] | None = None,
        lag: float = 0.015,
        patience: int = 3,
        drift: float = 0.5,
        workspace: Workspace | None = None,
        arrive: float = 0.03,
        arrive_patience: int = 20,
    ) -> None:
        strokes = [np.asarray(s, dtype=np.float64) for s in strokes]
        ends = tuple(range(len(skill.names))) if ends is None else tuple(ends)
        if len(strokes) != len(ends) or list(ends) != sorted(set(ends)):
            raise ValueError(f"strokes: {len(strokes)} strokes for the waypoints {list(ends)}")
        self.skill, self.ends = skill, ends
        self.frame = scene_frame(scene, skill.spec)
        n_steps, n_dims = strokes[0].shape
        self.config = DMPConfig(n_dims, n_steps=n_steps, scaling="none")
        self.forces = [np.array(inverse_dynamics(s, self.config)) for s in strokes]
        # the heading each stroke ends at, by which its goal picks among a period's headings
        self.near = [float(s[-1, 4]) if skill.turns else None for s in strokes]
        self.offsets = [
            s[-1] - skill.goal(j, scene, self.frame, h)
            for j, s, h in zip(ends, strokes, self.near, strict=True)
        ]
        self.lag, self.patience, self.workspace = float(lag), int(patience), workspace
        self.arrive, self.arrive_patience = float(arrive), int(arrive_patience)
        begins = (-1, *ends[:-1])
        self.ticks = [
            self._pace(stroke, slice(b + 1, e + 1))
            for stroke, b, e in zip(strokes, begins, ends, strict=True)
        ]
        self.drift = float(drift)
        self._pushed: np.ndarray | None = None  # the followed object at the last tick
        self.stroke = 0
        self.y, self.z = strokes[0][0].copy(), np.zeros(n_dims)
        self.k, self.clock, self.waited, self.held = 0, 0.0, 0, 0
        self.path: list[np.ndarray] = []

    def _pace(self, stroke: np.ndarray, waypoints: slice) -> float:
        """Ticks to play ``stroke`` (L, 4) that ends the skill's ``waypoints``: their median
        ticks together, or more where its top speed would pass the slowest of theirs or the
        workspace's :attr:`~cvae_dmp.robot.workspace.Workspace.speed`.

        A stroke whose grip command changes by half its range or more keeps the median: the
        fingers close in their own time, and a slower hand would meet closed fingers (on
        Meta-World's peg-insert-side the slowed grasp landed on the peg, 0 of 20).
        """
        ticks = float(self.skill.ticks[waypoints].sum())
        slowest = float(self.skill.speeds[waypoints].min())
        if self.workspace is not None and self.workspace.speed is not None:
            slowest = min(slowest, self.workspace.speed)
        if abs(stroke[-1, 3] - stroke[0, 3]) >= 0.5 or slowest <= 0:
            return ticks
        return max(ticks, float(top_speed(stroke)) / slowest)

    def _reachable(self, point: np.ndarray) -> np.ndarray:
        """``point`` (3,) within the workspace (a copy)."""
        return point.copy() if self.workspace is None else self.workspace.clamp(point)

    def _follow(self, entries: Entries, waypoint: int) -> None:
        """Turn and shift the DMP with the spec's frame, as it is in ``entries`` now.

        The state ``y`` (d,) turns about the entry of ``waypoint`` (the DMP goal turns with
        it: the skill's offset lies in the frame), the velocity ``z`` (d,), the forces
        (L, d) and the plan's goal offsets (d,) turn with it; the grip (and a heading,
        anchored to its own entry) is left alone. Then
        ``y`` moves by :attr:`drift` times the object's (``axis[0]``) move across the line
        since the last tick of the stroke. Nothing changes unless the spec follows its axis.
        """
        spec = self.skill.spec
        if not spec.follow:
            return
        frame = scene_frame(entries, spec)
        turn = frame @ self.frame.T
        if not np.allclose(turn, np.eye(3)):
            centre = np.asarray(entries[spec.waypoints[waypoint].entry], dtype=np.float64)
            self.y[:3] = centre + turn @ (self.y[:3] - centre)
            self.z[:3] = turn @ self.z[:3]
            for force in self.forces:
                force[:, :3] = force[:, :3] @ turn.T
            self.offsets = [np.append(turn @ o[:3], o[3:]) for o in self.offsets]
            self.frame = frame
        pushed = np.asarray(entries[spec.axis[0]], dtype=np.float64)
        if self._pushed is not None:
            across = self.frame[:, 1]
            self.y[:3] += self.drift * float((pushed - self._pushed) @ across) * across
        self._pushed = pushed.copy()

    def _arriving(self, ee: np.ndarray) -> bool:
        """Whether a played stroke still holds at its end: the hand ``ee`` (3,) is farther
        than :attr:`arrive` from it, for at most :attr:`arrive_patience` ticks."""
        far = np.linalg.norm(ee - self._reachable(self.y[:3])) > self.arrive
        self.held = self.held + 1 if far and self.held < self.arrive_patience else 0
        return self.held > 0

    @property
    def last(self) -> int:
        """Index of the last sample of a stroke."""
        return self.config.n_steps - 1

    @property
    def done(self) -> bool:
        """Whether every stroke has been played."""
        return self.stroke == len(self.forces) - 1 and self.k >= self.last

    def __call__(
        self, entries: Entries
    ) -> tuple[np.ndarray, float] | tuple[np.ndarray, float, float]:
        """The end-effector target (3,) and grip command in [0, 1] (the DMP's) for this tick;
        for pose strokes also the hand's heading target (rad).

        Parameters
        ----------
        entries : mapping of str to ndarray
            The current observation entries (``ee`` and those of the skill's spec).
        """
        ee = np.asarray(entries["ee"], dtype=np.float64)
        self.path.append(ee.copy())
        if self.k >= self.last and not self.done:
            if self._arriving(ee):
                return self._command(self.y)
            self.stroke, self.k, self.clock, self._pushed = self.stroke + 1, 0, 0.0, None
            self.z = np.zeros_like(self.z)
        waypoint = self.ends[self.stroke]
        self._follow(entries, waypoint)
        near = self.near[self.stroke]
        goal = self.skill.goal(waypoint, entries, self.frame, near) + self.offsets[self.stroke]
        goal[:3] = self._reachable(goal[:3])
        gap = np.linalg.norm(commanded(entries) - self._reachable(self.y[:3]))
        lagging = gap > self.lag and self.waited < self.patience
        self.waited = self.waited + 1 if lagging else 0
        if not self.done and not lagging:
            rate = self.last / max(self.ticks[self.stroke], 1.0)
            self.clock = min(self.clock + rate, float(self.last))
            advance = int(self.clock) - self.k
            if advance > 0:
                self.y, self.z, k = step(
                    self.y, self.z, self.k, self.forces[self.stroke], goal, self.config, advance
                )
                self.k = int(k)
        return self._command(goal if self.done else self.y)

    def _command(
        self, target: np.ndarray
    ) -> tuple[np.ndarray, float] | tuple[np.ndarray, float, float]:
        """A DMP state ``target`` (d,) as a command: the reachable position, the grip clipped
        to [0, 1], and for pose strokes the heading."""
        command = self._reachable(target[:3]), float(np.clip(target[3], 0.0, 1.0))
        return (*command, float(target[4])) if self.skill.turns else command
