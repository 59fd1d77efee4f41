"""The interface between the planning code and an environment family.

An :class:`Adapter` knows one family's environments (how to build them, their time
limits), their observation layout (which it reads into named world-frame entries), their
action (which it builds from an end-effector target and a gripper command) and their
success flag. It holds no task control logic, so the teacher, the recorder and the
executor work with every family through it.
"""

from __future__ import annotations

import abc
import contextlib
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

import gymnasium
import numpy as np

from cvae_dmp.robot.workspace import Workspace

if TYPE_CHECKING:
    from cvae_dmp.robot.teacher import Policy

__all__ = [
    "ENTRIES",
    "HEADINGS",
    "Adapter",
    "commanded",
    "displacement",
    "environments",
    "refuse_heading",
]

#: The entries of :meth:`Adapter.read`, with their sizes.
ENTRIES: dict[str, int] = {"ee": 3, "gripper": 1, "object": 3, "goal": 3}
#: Where the hand turns (:meth:`Adapter.turns`), the heading entries of :meth:`Adapter.read`
#: (rad about the vertical, (1,) each) besides the hand's own ``ee_heading``: what a
#: waypoint's heading may be anchored to, in the order that breaks a tie.
HEADINGS: tuple[str, ...] = ("goal_heading", "object_heading")


def commanded(entries: dict[str, np.ndarray]) -> np.ndarray:
    """Where the hand is commanded to be (3,): ``entries["setpoint"]`` where the family reads
    one (:meth:`Adapter.read`), else the end effector ``entries["ee"]`` (a copy)."""
    return np.asarray(entries.get("setpoint", entries["ee"]), dtype=np.float64).copy()


class Adapter(abc.ABC):
    """One environment family behind one interface.

    Attributes
    ----------
    family : str
        The family's name (``"table"``: ours, ``"panda"``: panda-gym).
    workspace : Workspace or None
        Where the family's arm reaches (the executor keeps its targets within it); None
        where any target in the scene is reachable.
    anchors : tuple of str
        The position entries of :meth:`read` that a waypoint may be anchored to, in the
        order that breaks a tie (:mod:`cvae_dmp.robot.outline`).
    movers : tuple of str
        The entries of objects whose motion onset is an event of a demonstration.
    max_episodes : int or None
        The most episodes a run can have (Meta-World's 50 variations per task and seed);
        None: no limit.
    reuses_environments : bool
        Whether an episode depends on its seed alone in an environment that ran others
        before (then one environment serves a task's episodes); else each episode gets a
        fresh one.
    scaling : str
        The DMP frame (``DMPConfig.scaling``) the family's skill models are trained in:
        ``"upright"`` (heights kept, the plane turned and scaled with the start-to-goal
        line) unless the family says otherwise.
    """

    family: str
    workspace: Workspace | None = None
    anchors: tuple[str, ...] = ("goal", "object")
    movers: tuple[str, ...] = ("object",)
    max_episodes: int | None = None
    reuses_environments: bool = False
    scaling: str = "upright"

    @abc.abstractmethod
    def tasks(self) -> tuple[str, ...]:
        """The tasks of the family, e.g. ``("reach", "push", "pick_place")``."""

    @abc.abstractmethod
    def make(self, task: str, render: bool = False) -> gymnasium.Env:
        """A new headless environment of ``task``.

        Parameters
        ----------
        task : str
            One of :meth:`tasks`.
        render : bool
            Whether ``render()`` should return ``rgb_array`` images.

        Returns
        -------
        gymnasium.Env
            With its time limit (:meth:`max_steps`).
        """

    def reset(
        self, env: gymnasium.Env, task: str, seed: int, index: int
    ) -> tuple[dict[str, np.ndarray], dict]:
        """Reset ``env`` to episode ``index`` of a run with seed ``seed``.

        By default ``env.reset(seed=seed + index)``: episode ``i`` of a run with seed ``S``
        is the run of seed ``S + i`` alone.

        Returns
        -------
        obs, info
            The environment's first observation and info.
        """
        return env.reset(seed=seed + index)

    def gym_id(self, task: str) -> str:
        """The environment's registered id (the task name where there is none)."""
        return task

    @abc.abstractmethod
    def max_steps(self, task: str) -> int:
        """The steps limit of an episode of ``task``."""

    @abc.abstractmethod
    def read(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Named world-frame entries of an observation.

        Parameters
        ----------
        obs : dict
            An observation of an environment of this family.

        Returns
        -------
        dict of str to ndarray (float64)
            ``"ee"`` (3,) end-effector position (m); ``"gripper"`` (1,) measured opening in
            [0, 1] (1 fully open, 0 closed); ``"object"`` (3,) the cube centre (for a task
            without an object, the goal); ``"goal"`` (3,) the desired goal. Where the arm
            follows a commanded point with a lag of its own (Meta-World's mocap hand), also
            ``"setpoint"`` (3,), that point in the end effector's coordinates: the
            demonstrations record it, and :meth:`action` moves it. Where the scene has a
            static box in the way (an obstacle scene), also ``"obstacle"`` (6,): its centre
            and half extents. Where the hand turns (:meth:`turns`), also ``"ee_heading"``
            (1,), the hand's heading about the vertical (rad), and the :data:`HEADINGS`.
        """

    def turns(self, task: str) -> bool:
        """Whether the hand turns about the vertical in ``task``'s environment: its entries
        then have ``"ee_heading"`` and the :data:`HEADINGS`, and :meth:`action` takes a
        heading (False unless the family says so)."""
        return False

    def skill_task(self, task: str) -> str:
        """The demonstrated task whose skill plays ``task``: the task itself, or for a
        variant the demonstrations never show (an obstacle scene), the task it varies."""
        return task

    def collided(self, info: dict) -> bool:
        """Whether the arm or its object has touched an obstacle by the step that returned
        ``info`` (``info["collision"]``; False in a scene without one)."""
        return bool(info.get("collision", False))

    @abc.abstractmethod
    def action(
        self,
        entries: dict[str, np.ndarray],
        target: np.ndarray,
        grip: float,
        heading: float | None = None,
    ) -> np.ndarray:
        """The action that moves the end effector towards ``target`` and sets the gripper.

        Parameters
        ----------
        entries : dict of str to ndarray
            The current :meth:`read` entries.
        target : ndarray, shape (3,)
            Wanted end-effector position (m).
        grip : float
            Gripper command in [0, 1]: 1 closes, 0 opens (ignored where the gripper is
            blocked).
        heading : float, optional
            Wanted heading of the hand about the vertical (rad), where the environment
            turns the hand (its entries have ``"ee_heading"``); None keeps it.

        Returns
        -------
        ndarray of float32
            The environment's action.

        Raises
        ------
        ValueError
            For a ``heading`` where the environment cannot turn the hand.
        """

    def demonstrated(
        self, before: dict[str, np.ndarray], target: np.ndarray, after: dict[str, np.ndarray]
    ) -> np.ndarray:
        """Where a demonstration's hand is after one tick, as the recorder keeps it.

        Parameters
        ----------
        before, after : dict of str to ndarray
            The :meth:`read` entries before and after the tick.
        target : ndarray, shape (3,)
            The expert's end-effector target of the tick.

        Returns
        -------
        ndarray, shape (3,)
            The hand's setpoint after the tick where the family reads one (:meth:`read`),
            else the end effector observed after it.
        """
        return commanded(after)

    @abc.abstractmethod
    def success(self, info: dict) -> bool:
        """Whether the step (or reset) that returned ``info`` reached the goal."""

    def goal_distance(self, obs: dict[str, np.ndarray], info: dict) -> float:
        """How far the episode is from its goal (m): ``achieved_goal`` to ``desired_goal``
        of a goal-conditioned observation (their positions, the first three values)."""
        achieved, desired = np.asarray(obs["achieved_goal"]), np.asarray(obs["desired_goal"])
        return float(np.linalg.norm(achieved[:3] - desired[:3]))

    def expert(self, task: str) -> Policy:
        """A fresh expert for one episode of ``task``: by default the scripted teacher.

        Returns
        -------
        Policy
            ``policy(entries) -> (target (3,), grip in [0, 1])``, for :meth:`action`.
        """
        from cvae_dmp.robot.teacher import teacher_policy

        return teacher_policy(task)


def refuse_heading(family: str, heading: float | None) -> None:
    """Raise ValueError for a ``heading`` command to a family whose hand does not turn."""
    if heading is not None:
        raise ValueError(
            f"heading: the hand of {family} environments points down and does not turn; "
            "an orientation target needs an environment that turns it (pick_place_rotate)"
        )


def displacement(target: np.ndarray, ee: np.ndarray, scale: float) -> np.ndarray:
    """The end-effector part of an action that moves ``ee`` towards ``target``.

    Parameters
    ----------
    target, ee : ndarray, shape (3,)
        Wanted and current end-effector positions (m).
    scale : float
        Metres per unit of the action (the family clips each component to [-1, 1]).

    Returns
    -------
    ndarray of float64, shape (3,)
        ``(target - ee) / scale``, divided by its norm where that exceeds 1, so that a long
        move keeps its direction.
    """
    move = (np.asarray(target, dtype=np.float64) - np.asarray(ee, dtype=np.float64)) / scale
    norm = float(np.linalg.norm(move))
    return move / norm if norm > 1.0 else move


@contextlib.contextmanager
def environments(
    adapter: Adapter, task: str, render: bool = False
) -> Iterator[Callable[[], gymnasium.Env]]:
    """The environments of a sequence of episodes of ``task``: call the yielded function
    once per episode.

    It returns a fresh environment each call (closing the one before), or, where the adapter
    :attr:`~Adapter.reuses_environments`, the same one; every environment made is closed
    on exit.

    >>> with environments(adapter, task) as environment:
    ...     obs, info = adapter.reset(environment(), task, seed, 0)
    """
    made: list[gymnasium.Env] = []

    def environment() -> gymnasium.Env:
        if made and adapter.reuses_environments:
            return made[-1]
        if made:
            made.pop().close()
        made.append(adapter.make(task, render=render))
        return made[-1]

    try:
        yield environment
    finally:
        for env in made:
            env.close()
