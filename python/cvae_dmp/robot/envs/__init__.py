"""Our goal-conditioned PyBullet environments and their gymnasium registration.

=============================  ==========================================  ===========
id                             task                                        steps limit
=============================  ==========================================  ===========
``cvae_dmp/Reach-v0``          touch the top of the cube (within 0.02 m)   50
``cvae_dmp/Push-v0``           push the cube to a goal (within 0.05 m)     50
``cvae_dmp/PickPlace-v0``      bring the cube to a goal, maybe in the air  50
``cvae_dmp/PickPlaceWall-v0``  carry the cube over a wall to a goal        50
``cvae_dmp/ReachObstacle-v0``  reach, a box between the hand and the cube  50
``cvae_dmp/PickPlaceObstacle-v0``  pick and place, a box on the way        50
``cvae_dmp/PickPlaceRotate-v0``    place a block at a goal heading too      50
=============================  ==========================================  ===========

``gymnasium.make("cvae_dmp/Push-v0")`` builds one once this package is imported.
"""

from __future__ import annotations

import gymnasium

from cvae_dmp.robot.envs.table import (
    ACTION_SCALE,
    BLOCK_HALF,
    CUBE_HALF,
    CUBE_MASS,
    FINGER_DEPTH,
    MAX_STEPS,
    N_SUBSTEPS,
    TIMESTEP,
    WALL_HALF,
    YAW_SCALE,
    ObstacleScene,
    PickPlaceEnv,
    PickPlaceObstacleEnv,
    PickPlaceRotateEnv,
    PickPlaceWallEnv,
    PushEnv,
    ReachEnv,
    ReachObstacleEnv,
    TableEnv,
)

__all__ = [
    "ACTION_SCALE",
    "BLOCK_HALF",
    "CUBE_HALF",
    "CUBE_MASS",
    "ENV_IDS",
    "FINGER_DEPTH",
    "MAX_STEPS",
    "N_SUBSTEPS",
    "TIMESTEP",
    "WALL_HALF",
    "YAW_SCALE",
    "ObstacleScene",
    "PickPlaceEnv",
    "PickPlaceObstacleEnv",
    "PickPlaceRotateEnv",
    "PickPlaceWallEnv",
    "PushEnv",
    "ReachEnv",
    "ReachObstacleEnv",
    "TableEnv",
]

#: Task name -> (gymnasium id, class, steps limit).
ENV_IDS: dict[str, tuple[str, type[TableEnv], int]] = {
    "reach": ("cvae_dmp/Reach-v0", ReachEnv, MAX_STEPS),
    "push": ("cvae_dmp/Push-v0", PushEnv, MAX_STEPS),
    "pick_place": ("cvae_dmp/PickPlace-v0", PickPlaceEnv, MAX_STEPS),
    "pick_place_wall": ("cvae_dmp/PickPlaceWall-v0", PickPlaceWallEnv, MAX_STEPS),
    "reach_obstacle": ("cvae_dmp/ReachObstacle-v0", ReachObstacleEnv, MAX_STEPS),
    "pick_place_obstacle": ("cvae_dmp/PickPlaceObstacle-v0", PickPlaceObstacleEnv, MAX_STEPS),
    "pick_place_rotate": ("cvae_dmp/PickPlaceRotate-v0", PickPlaceRotateEnv, MAX_STEPS),
}

for _id, _cls, _limit in ENV_IDS.values():
    if _id not in gymnasium.registry:
        gymnasium.register(_id, entry_point=_cls, max_episode_steps=_limit)
