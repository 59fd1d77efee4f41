"""PickPlaceRotate-v0: a block to set down at a goal heading, and the teacher that turns the
hand for it."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from cvae_dmp.robot.adapters import goal_env
from cvae_dmp.robot.adapters.metaworld import MetaWorldAdapter
from cvae_dmp.robot.adapters.table import TableAdapter
from cvae_dmp.robot.envs import BLOCK_HALF, YAW_SCALE
from cvae_dmp.robot.teacher import teacher_policy

ADAPTER = TableAdapter()


@pytest.fixture
def env():
    environment = gymnasium.make("cvae_dmp/PickPlaceRotate-v0")
    yield environment
    environment.close()


def test_the_scene_and_the_turning_hand(env) -> None:
    obs, info = env.reset(seed=3)
    assert env.action_space.shape == (5,) and obs["achieved_goal"].shape == (4,)
    base = env.unwrapped
    assert base.sim.getCollisionShapeData(base.cube, -1)[0][3] == pytest.approx(
        [2 * h for h in BLOCK_HALF]
    )
    entries = ADAPTER.read(obs)
    assert entries["goal"].shape == (3,) and entries["goal_heading"].shape == (1,)
    assert abs(entries["object_heading"][0]) <= np.pi / 2 and not info["is_success"]
    for _ in range(5):  # turn the hand, the rest still
        obs, *_ = env.step(np.array([0.0, 0.0, 0.0, 1.0, 1.0], dtype=np.float32))
    assert obs["heading"][0] == pytest.approx(5 * YAW_SCALE, abs=0.05)
    assert goal_env.YAW_SCALE == YAW_SCALE  # the adapter's copy (it imports no pybullet)


def test_success_needs_the_heading_up_to_a_half_turn(env) -> None:
    base = env.unwrapped
    goal = np.array([0.1, 0.0, 0.02, 0.3])
    for turn, wanted in ((0.0, True), (np.radians(20), False), (np.pi + np.radians(5), True)):
        achieved = goal + np.array([0.02, 0.0, 0.0, turn])
        assert bool(base.is_success(achieved, goal)) is wanted
    assert not base.is_success(goal + np.array([0.06, 0.0, 0.0, 0.0]), goal)


def _success(task: str, seed: int) -> bool:
    env = gymnasium.make("cvae_dmp/PickPlaceRotate-v0")
    try:
        obs, info = env.reset(seed=seed)
        policy, done = teacher_policy(task), info["is_success"]
        while not done:
            entries = ADAPTER.read(obs)
            obs, _, terminated, truncated, info = env.step(
                ADAPTER.action(entries, *policy(entries))
            )
            done = terminated or truncated
        return bool(info["is_success"])
    finally:
        env.close()


def test_the_teacher_turns_the_hand_and_the_turn_matters() -> None:
    """Measured on 200 seeds from 1000: the turning teacher 100%, the plain pick and place
    7.5% (docs/robot.md); here ten of them."""
    seeds = range(1000, 1010)
    turning = sum(_success("pick_place_rotate", seed) for seed in seeds)
    plain = sum(_success("pick_place", seed) for seed in seeds)
    assert turning >= 9 and plain <= 4


def test_a_heading_is_refused_where_the_hand_does_not_turn() -> None:
    push = gymnasium.make("cvae_dmp/Push-v0")
    try:
        entries = ADAPTER.read(push.reset(seed=0)[0])
    finally:
        push.close()
    assert ADAPTER.action(entries, entries["ee"], 0.0).shape == (3,)
    with pytest.raises(ValueError, match="does not turn"):
        ADAPTER.action(entries, entries["ee"], 0.0, heading=0.5)
    with pytest.raises(ValueError, match="does not turn"):
        MetaWorldAdapter().action({"setpoint": np.zeros(3)}, np.zeros(3), 0.0, heading=0.5)
