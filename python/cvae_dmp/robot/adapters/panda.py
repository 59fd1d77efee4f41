"""panda-gym's environments: PandaReach-v3, PandaPush-v3, PandaPickAndPlace-v3, and
PandaPickAndPlace-v3's scene with a box in the way (``cvae_dmp/PandaPickAndPlaceObstacle-v0``,
:mod:`cvae_dmp.robot.envs.panda_obstacle`, played by pick and place's skill).

An episode of a panda-gym environment depends slightly on the episodes run before it in
the same environment (observations differ by about 1e-7 from the second step, measured
on PandaPush-v3, and contacts amplify that), so an episode that must be reproducible by
its seed alone runs in a fresh environment.
"""

from __future__ import annotations

from typing import ClassVar

import gymnasium

from cvae_dmp.robot.adapters.goal_env import GoalEnvAdapter

__all__ = ["PandaGymAdapter"]


class PandaGymAdapter(GoalEnvAdapter):
    """panda-gym (``panda_gym.envs``), end-effector control; 0.05 m per action unit.

    PandaReach-v3 has no object: its ``"object"`` entry is the goal.
    """

    family = "panda"
    TASKS: ClassVar[dict[str, str]] = {
        "reach": "PandaReach-v3",
        "push": "PandaPush-v3",
        "pick_place": "PandaPickAndPlace-v3",
        "pick_place_obstacle": "cvae_dmp/PandaPickAndPlaceObstacle-v0",
    }
    VARIANTS: ClassVar[dict[str, str]] = {"pick_place_obstacle": "pick_place"}
    SCALE = 0.05  # panda_gym.envs.robots.panda.Panda.ee_displacement_to_target_arm_angles

    def make(self, task: str, render: bool = False) -> gymnasium.Env:
        """A new environment of ``task``, headless (``pybullet.DIRECT``).

        panda-gym's ``rgb_array`` mode (its only headless one) renders with the
        TinyRenderer when ``render()`` is called, so ``render`` changes nothing.

        Raises
        ------
        ModuleNotFoundError
            If panda-gym is not installed.
        """
        self._register()
        return gymnasium.make(self.gym_id(task), render_mode="rgb_array", renderer="Tiny")

    def _register(self) -> None:
        import panda_gym  # noqa: F401  (registers the Panda* ids)

        import cvae_dmp.robot.envs.panda_obstacle  # noqa: F401  (registers the obstacle scene)
