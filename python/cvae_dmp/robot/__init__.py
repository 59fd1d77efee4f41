"""Robot validation: table-top PyBullet tasks driven by CVAE-DMP trajectories.

Registers three goal-conditioned gymnasium environments (headless PyBullet, a Franka Panda):

========================  =============================================  ===========
id                        task                                           steps limit
========================  =============================================  ===========
``cvae_dmp/Reach-v0``     touch the top of the cube (within 0.02 m)      50
``cvae_dmp/Push-v0``      push the cube to a goal (within 0.05 m)        100
``cvae_dmp/PickPlace-v0`` grasp, lift and place the cube on the goal     100
========================  =============================================  ===========

``gymnasium.make("cvae_dmp/Push-v0")`` builds one once this package is imported.
"""

from __future__ import annotations

import gymnasium

from cvae_dmp.robot.envs import PickPlaceEnv, PushEnv, ReachEnv, TableEnv

__all__ = ["ENV_IDS", "PickPlaceEnv", "PushEnv", "ReachEnv", "TableEnv"]

ENV_IDS = {
    "reach": ("cvae_dmp/Reach-v0", ReachEnv, 50),
    "push": ("cvae_dmp/Push-v0", PushEnv, 100),
    "pick_place": ("cvae_dmp/PickPlace-v0", PickPlaceEnv, 100),
}

for _id, _cls, _limit in ENV_IDS.values():
    if _id not in gymnasium.registry:
        gymnasium.register(_id, entry_point=_cls, max_episode_steps=_limit)
