"""Robot validation: table-top PyBullet tasks driven by CVAE-DMP trajectories.

The parts: :mod:`~cvae_dmp.robot.envs` (our PyBullet scenes: reach, push, pick-and-place,
registered as ``cvae_dmp/Reach-v0``, ``cvae_dmp/Push-v0``, ``cvae_dmp/PickPlace-v0``, 50
steps each), :mod:`~cvae_dmp.robot.adapters` (one per environment family: observation
layout, action mapping), :mod:`~cvae_dmp.robot.teacher` (the scripted demonstrator) and
:mod:`~cvae_dmp.robot.demos` (the recorder of demonstrations).
"""

from __future__ import annotations

from cvae_dmp.robot.envs import ENV_IDS, PickPlaceEnv, PushEnv, ReachEnv, TableEnv

__all__ = ["ENV_IDS", "PickPlaceEnv", "PushEnv", "ReachEnv", "TableEnv"]
