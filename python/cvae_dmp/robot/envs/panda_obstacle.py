"""panda-gym's pick and place with a box in the way: ``cvae_dmp/PandaPickAndPlaceObstacle-v0``.

PandaPickAndPlace-v3's robot and scene composed with a task of our own
(:class:`PickAndPlaceObstacleTask`, panda-gym's ``PickAndPlace`` whose reset also stands a
box between the cube and the goal, as :class:`~cvae_dmp.robot.envs.PickPlaceObstacleEnv`
does on our table), wrapped (:class:`ObstacleObservation`) so that the observation gains
``"obstacle"`` (6,), the box's centre and half extents, and ``info["collision"]`` says
whether the arm or the cube has touched it since the reset. Importing this module imports
panda-gym and registers the id.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from panda_gym.envs.core import RobotTaskEnv
from panda_gym.envs.robots.panda import Panda
from panda_gym.envs.tasks.pick_and_place import PickAndPlace
from panda_gym.pybullet import PyBullet

from cvae_dmp.robot.envs.table import (
    MAX_STEPS,
    OBSTACLE_COLOUR,
    PickPlaceObstacleEnv,
    box_across,
    box_body,
)

__all__ = ["GYM_ID", "ObstacleObservation", "PickAndPlaceObstacleTask", "make"]

GYM_ID = "cvae_dmp/PandaPickAndPlaceObstacle-v0"


class PickAndPlaceObstacleTask(PickAndPlace):
    """panda-gym's pick and place, the goal on the table, with a static box standing across
    the straight path from the cube to the goal.

    Each reset draws the cube and the goal as panda-gym does (the goal's height set to the
    table's) until the path is at least ``SCENE.MIN_PATH`` long in the plane and a box fits
    across it, the box with the sizes and clearances of our pick-and-place scene (``SCENE``,
    :class:`~cvae_dmp.robot.envs.PickPlaceObstacleEnv`; drawn by
    :func:`~cvae_dmp.robot.envs.table.box_across`). The box is static, as the table is:
    PyBullet reports no contact between them, so every contact of the box is the arm's or
    the cube's.
    """

    SCENE = PickPlaceObstacleEnv

    def __init__(self, sim: PyBullet, **kwargs: Any) -> None:
        self.obstacle: int | None = None
        self.box = np.zeros(6)
        super().__init__(sim, **kwargs)

    def reset(self) -> None:
        """The cube, the goal and a new box (see the class)."""
        client = self.sim.physics_client
        if self.obstacle is not None:
            client.removeBody(self.obstacle)
        for _ in range(1000):
            goal, cube = self._sample_goal(), self._sample_object()
            goal[2] = self.object_size / 2.0
            if np.linalg.norm(goal[:2] - cube[:2]) >= self.SCENE.MIN_PATH:
                box = box_across(self.np_random, cube, goal, self.SCENE)
                if box is not None:
                    break
        else:
            raise RuntimeError(
                f"no scene with a path of {self.SCENE.MIN_PATH} m and a box across it in 1000 draws"
            )
        self.goal, self.box = goal, box
        self.sim.set_base_pose("target", goal, np.array([0.0, 0.0, 0.0, 1.0]))
        self.sim.set_base_pose("object", cube, np.array([0.0, 0.0, 0.0, 1.0]))
        self.obstacle = box_body(client, self.box[3:], self.box[:3], OBSTACLE_COLOUR)

    def touched(self) -> bool:
        """Whether anything touches the box at the last simulation step (the arm or the
        cube: the table and the plane are static, as the box)."""
        return self.obstacle is not None and bool(
            self.sim.physics_client.getContactPoints(bodyA=self.obstacle)
        )


class ObstacleObservation(gymnasium.Wrapper):
    """The observation with ``"obstacle"`` (6,) of the task's box, and ``info["collision"]``
    since the reset."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        box = spaces.Box(-10.0, 10.0, shape=(6,), dtype=np.float32)
        self.observation_space = spaces.Dict({**env.observation_space.spaces, "obstacle": box})
        self.collided = False

    def _task(self) -> PickAndPlaceObstacleTask:
        return self.env.unwrapped.task

    def _with_box(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {**obs, "obstacle": self._task().box.astype(np.float32)}

    def reset(self, **kwargs: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.collided = False
        return self._with_box(obs), {**info, "collision": False}

    def step(self, action: np.ndarray):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.collided |= self._task().touched()
        info = {**info, "collision": self.collided}
        return self._with_box(obs), reward, terminated, truncated, info


class _PandaPickAndPlaceObstacleEnv(RobotTaskEnv):
    """PandaPickAndPlace-v3's robot (the Panda, base at (-0.6, 0, 0), end-effector control,
    free fingers) with :class:`PickAndPlaceObstacleTask`."""

    def __init__(self, render_mode: str = "rgb_array", renderer: str = "Tiny") -> None:
        sim = PyBullet(render_mode=render_mode, renderer=renderer)
        robot = Panda(sim, block_gripper=False, base_position=np.array([-0.6, 0.0, 0.0]))
        super().__init__(robot, PickAndPlaceObstacleTask(sim))


def make(render_mode: str = "rgb_array", renderer: str = "Tiny") -> gymnasium.Env:
    """A new environment of :data:`GYM_ID` (the entry point of its registration)."""
    return ObstacleObservation(_PandaPickAndPlaceObstacleEnv(render_mode, renderer))


if GYM_ID not in gymnasium.registry:
    gymnasium.register(GYM_ID, entry_point=make, max_episode_steps=MAX_STEPS)
