"""An adapter for panda-gym's observation layout, shared by our environments and panda-gym's.

The layout: ``observation`` holds the end-effector position and velocity (6), the finger
width where the gripper is free (1), then, where there is an object, its position,
orientation, linear and angular velocity (12); ``desired_goal`` the goal. The size of
``observation`` tells the layout apart. The action is the end-effector displacement
(``SCALE`` metres per unit) plus, where the gripper is free, the change of the finger
width (0.2 m per unit and tick, so -1 closes and +1 opens the fingers within a tick).
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from typing import ClassVar

import gymnasium
import numpy as np

from cvae_dmp.robot.adapters.base import Adapter, displacement, refuse_heading
from cvae_dmp.robot.workspace import PANDA

__all__ = ["MAX_WIDTH", "GoalEnvAdapter"]

MAX_WIDTH = 0.08  # m between the Panda's fingers, fully open
YAW_SCALE = 0.2  # rad per action unit where the hand turns (cvae_dmp.robot.envs.YAW_SCALE)
#: observation size -> (robot entries, whether the gripper is free, whether there is an object)
_LAYOUTS = {6: (6, False, False), 7: (7, True, False), 18: (6, False, True), 19: (7, True, True)}


class GoalEnvAdapter(Adapter):
    """Reads and drives environments with panda-gym's observation layout.

    Subclasses set ``family``, ``TASKS`` (task name -> gymnasium id), ``SCALE`` (metres per
    action unit), where they have any ``VARIANTS`` (a task the demonstrations do not show
    -> the task whose skill plays it), where the hand turns in any ``TURNING`` (the tasks
    whose observation has the hand's ``heading``), and implement :meth:`make` and
    :meth:`_register`.
    The arm is panda-gym's Panda (:data:`~cvae_dmp.robot.workspace.PANDA`).
    """

    TASKS: ClassVar[Mapping[str, str]]
    VARIANTS: ClassVar[Mapping[str, str]] = {}
    TURNING: ClassVar[frozenset[str]] = frozenset()
    SCALE: float
    workspace = PANDA

    def tasks(self) -> tuple[str, ...]:
        """The task names, in declaration order."""
        return tuple(self.TASKS)

    def gym_id(self, task: str) -> str:
        """The gymnasium id of a task.

        Raises
        ------
        ValueError
            For a task the family lacks (the message lists the known ones).
        """
        if task not in self.TASKS:
            raise ValueError(f"task: {self.family} has {list(self.TASKS)}, not {task!r}")
        return self.TASKS[task]

    def turns(self, task: str) -> bool:
        """Whether ``task`` is one of :attr:`TURNING`."""
        return task in self.TURNING

    def skill_task(self, task: str) -> str:
        """The task whose skill plays ``task`` (:attr:`VARIANTS`, else the task itself)."""
        return self.VARIANTS.get(task, task)

    def max_steps(self, task: str) -> int:
        """The registered ``max_episode_steps`` of the task's gymnasium id."""
        self._register()
        return int(gymnasium.spec(self.gym_id(task)).max_episode_steps)

    def read(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Named entries of an observation (see :meth:`Adapter.read`).

        Besides the entries of :meth:`Adapter.read` it returns ``"free_gripper"`` (1,):
        1.0 where the action has a gripper component, else 0.0 (the layout, for
        :meth:`action`), and ``"obstacle"`` where the observation has that key. A blocked
        gripper reads as closed (0).

        Raises
        ------
        ValueError
            For an ``observation`` size of no known layout (6, 7, 18, 19).
        """
        observation = np.asarray(obs["observation"], dtype=np.float64)
        if observation.size not in _LAYOUTS:
            raise ValueError(
                f"observation: size {observation.size} is none of panda-gym's layouts "
                f"{sorted(_LAYOUTS)}"
            )
        n_robot, free, has_object = _LAYOUTS[observation.size]
        desired = np.asarray(obs["desired_goal"], dtype=np.float64)
        goal = desired[:3].copy()
        width = observation[6] / MAX_WIDTH if free else 0.0
        entries = {
            "ee": observation[:3].copy(),
            "gripper": np.array([np.clip(width, 0.0, 1.0)]),
            "object": observation[n_robot : n_robot + 3].copy() if has_object else goal.copy(),
            "goal": goal,
            "free_gripper": np.array([float(free)]),
        }
        if "obstacle" in obs:
            entries["obstacle"] = np.asarray(obs["obstacle"], dtype=np.float64).copy()
        if "heading" in obs:  # the hand turns: (x, y, z, heading) goals
            achieved = np.asarray(obs["achieved_goal"], dtype=np.float64)
            entries["ee_heading"] = np.asarray(obs["heading"], dtype=np.float64).copy()
            entries["object_heading"] = achieved[3:4].copy()
            entries["goal_heading"] = desired[3:4].copy()
        return entries

    def action(
        self,
        entries: dict[str, np.ndarray],
        target: np.ndarray,
        grip: float,
        heading: float | None = None,
    ) -> np.ndarray:
        """The displacement towards ``target``; for a free gripper, -1 (close the fingers)
        where ``grip > 1/2``, else +1 (open them): the teacher commands 0 or 1; where the
        hand turns, the turn towards ``heading`` (``YAW_SCALE`` rad per unit; none without
        one).

        Returns
        -------
        ndarray of float32, shape (3,), (4,) or (5,)
            Shape (4,) where the observation has the finger width (the gripper is free),
            (5,) where the hand turns too.

        Raises
        ------
        ValueError
            For a ``heading`` where the hand does not turn.
        """
        move = displacement(target, entries["ee"], self.SCALE)
        if entries["free_gripper"][0]:
            move = np.append(move, -1.0 if grip > 0.5 else 1.0)
        if "ee_heading" not in entries:
            refuse_heading(self.family, heading)
        else:
            turn = 0.0 if heading is None else (heading - entries["ee_heading"][0]) / YAW_SCALE
            move = np.append(move, np.clip(turn, -1.0, 1.0))
        return move.astype(np.float32)

    def success(self, info: dict) -> bool:
        """``info["is_success"]``."""
        return bool(info["is_success"])

    @abc.abstractmethod
    def _register(self) -> None:
        """Make the family's gymnasium ids known (import their package)."""
