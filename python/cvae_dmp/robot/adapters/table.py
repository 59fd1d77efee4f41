"""Our PyBullet table-top environments (:mod:`cvae_dmp.robot.envs`): reach, push, pick-and-place."""

from __future__ import annotations

from typing import ClassVar

import gymnasium

from cvae_dmp.robot.adapters.goal_env import GoalEnvAdapter

__all__ = ["TableAdapter"]


class TableAdapter(GoalEnvAdapter):
    """``cvae_dmp/Reach-v0``, ``cvae_dmp/Push-v0``, ``cvae_dmp/PickPlace-v0``,
    ``cvae_dmp/PickPlaceWall-v0``, ``cvae_dmp/PickPlaceRotate-v0`` (the hand turns), and
    the obstacle scenes ``cvae_dmp/ReachObstacle-v0`` and
    ``cvae_dmp/PickPlaceObstacle-v0`` (played by the skills of reach and pick-and-place).

    The reach task has a cube (its goal is the touch point on top of it), so its
    ``"object"`` entry is the cube.
    """

    family = "table"
    TASKS: ClassVar[dict[str, str]] = {
        "reach": "cvae_dmp/Reach-v0",
        "push": "cvae_dmp/Push-v0",
        "pick_place": "cvae_dmp/PickPlace-v0",
        "pick_place_wall": "cvae_dmp/PickPlaceWall-v0",
        "reach_obstacle": "cvae_dmp/ReachObstacle-v0",
        "pick_place_obstacle": "cvae_dmp/PickPlaceObstacle-v0",
        "pick_place_rotate": "cvae_dmp/PickPlaceRotate-v0",
    }
    VARIANTS: ClassVar[dict[str, str]] = {
        "reach_obstacle": "reach",
        "pick_place_obstacle": "pick_place",
    }
    TURNING: ClassVar[frozenset[str]] = frozenset({"pick_place_rotate"})

    SCALE = 0.05  # cvae_dmp.robot.envs.ACTION_SCALE (not imported here: it loads pybullet)

    def make(self, task: str, render: bool = False) -> gymnasium.Env:
        """A new environment of ``task``, headless (``rgb_array`` images with ``render``)."""
        self._register()
        return gymnasium.make(self.gym_id(task), render_mode="rgb_array" if render else None)

    def _register(self) -> None:
        import cvae_dmp.robot.envs  # noqa: F401  (registers the cvae_dmp/* ids)
