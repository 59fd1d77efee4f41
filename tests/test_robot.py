"""Robot validation: the PyBullet environments, the planner and short seeded episodes."""

from __future__ import annotations

import argparse
import json

import gymnasium
import numpy as np
import pytest
from cvae_dmp.data import Dataset
from cvae_dmp.model import CVAEDMP, ModelConfig
from cvae_dmp.robot import ENV_IDS
from cvae_dmp.robot.cli import add_parser
from cvae_dmp.robot.panda import scene_of, to_action
from cvae_dmp.robot.planner import PlaneFrame, Planner, Settings, push_points
from cvae_dmp.robot.runner import TRAIN_DIGITS, run_episodes

IDS = [gym_id for gym_id, _, _ in ENV_IDS.values()]


@pytest.fixture(scope="module")
def model() -> CVAEDMP:
    """A small CVAE-DMP on the digits the planner uses (a few seconds on 2 cores)."""
    config = ModelConfig(epochs=15, augment_per_demo=8, finetune_steps=150)
    return CVAEDMP(config).fit(Dataset.builtin(digits=TRAIN_DIGITS), progress=False)


@pytest.fixture(params=IDS)
def env(request):
    environment = gymnasium.make(request.param)
    yield environment
    environment.close()


def test_registered_with_limits():
    for gym_id, cls, limit in ENV_IDS.values():
        spec = gymnasium.spec(gym_id)
        assert spec.max_episode_steps == limit
        assert isinstance(gymnasium.make(gym_id).unwrapped, cls)


def test_reset_is_deterministic(env):
    first, _ = env.reset(seed=7)
    env.step(env.action_space.sample())
    again, info = env.reset(seed=7)
    other, _ = env.reset(seed=8)
    for key in first:
        np.testing.assert_array_equal(first[key], again[key])
        assert env.observation_space[key].contains(first[key])
    assert not np.array_equal(first["desired_goal"], other["desired_goal"])
    assert info["is_success"] is False


def test_step_reward_matches_compute_reward(env):
    obs, _ = env.reset(seed=1)
    base = env.unwrapped
    achieved, desired = [], []
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        expected = base.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
        assert reward == float(expected)
        assert info["is_success"] == (reward == 0.0) == terminated
        assert not truncated
        achieved.append(obs["achieved_goal"])
        desired.append(obs["desired_goal"])
    batch = base.compute_reward(np.array(achieved), np.array(desired), {})
    assert batch.shape == (5,)
    on_goal = base.compute_reward(np.array(desired), np.array(desired), {})
    np.testing.assert_array_equal(on_goal, 0.0)


def test_pick_place_success_is_the_distance_alone():
    """As PandaPickAndPlace-v3: within 0.05 m of the goal, in the air or on the table."""
    env = gymnasium.make("cvae_dmp/PickPlace-v0").unwrapped
    goal = np.array([0.1, 0.0, 0.02])
    assert env.is_success(goal + np.array([0.03, 0.0, 0.0]), goal)
    assert env.is_success(goal + np.array([0.0, 0.0, 0.03]), goal)
    assert not env.is_success(goal + np.array([0.06, 0.0, 0.0]), goal)
    env.close()


def test_frame_round_trip():
    frame = PlaneFrame()
    points = np.random.default_rng(0).uniform(-0.4, 0.4, size=(20, 2))
    np.testing.assert_allclose(frame.to_world(frame.to_model(points)), points, atol=1e-15)
    np.testing.assert_allclose(frame.to_model([[-0.4, -0.4], [0.4, 0.4]]), [[0, 0], [1, 1]])
    np.testing.assert_allclose(frame.to_model([0.4, 0.4, 5.0]), [1.0, 1.0])


def test_push_points_line_up_behind_the_cube():
    settings = Settings()
    obj, goal = np.array([0.0, 0.1, 0.02]), np.array([0.2, 0.1, 0.02])
    direction, behind, ee_goal = push_points(obj, goal, settings)
    np.testing.assert_allclose(direction, [1.0, 0.0])
    np.testing.assert_allclose(behind, [-(settings.pusher_offset + settings.standoff), 0.1])
    np.testing.assert_allclose(ee_goal, [0.2 - settings.pusher_offset, 0.1])


def test_action_keeps_direction():
    ee = np.zeros(3)
    action = to_action(np.array([0.3, 0.1, 0.0]), ee, False, 4)
    assert action.shape == (4,) and action[3] == -1.0
    np.testing.assert_allclose(np.linalg.norm(action[:3]), 1.0, rtol=1e-6)
    np.testing.assert_allclose(action[1] / action[0], 1.0 / 3.0, rtol=1e-6)
    small = to_action(np.array([0.01, 0.0, -0.02]), ee, True, 3)
    np.testing.assert_allclose(small, [0.2, 0.0, -0.4], rtol=1e-6)


def test_plans_start_at_the_arm_and_pass_behind_the_cube(model):
    env = gymnasium.make("cvae_dmp/Push-v0")
    planner = Planner(model)
    scenes = [scene_of(env.reset(seed=s)[0], env) for s in (0, 1)]
    env.close()
    for scene, plan in zip(scenes, planner.plan("push", scenes), strict=True):
        (stroke,) = plan.strokes
        _, behind, ee_goal = push_points(scene.obj, scene.goal, planner.settings)
        world = planner.frame.to_world(stroke.positions)
        np.testing.assert_allclose(world[0], scene.ee[:2], atol=1e-9)
        np.testing.assert_allclose(world[-1], ee_goal, atol=1e-6)
        assert np.linalg.norm(world[stroke.via_index] - behind) < 0.03
        assert stroke.shape == "2"


@pytest.mark.parametrize("name", ["reach", "push"])
def test_short_episodes_succeed(model, name):
    result = run_episodes(name, 3, seed=0, model=model)
    assert [e["seed"] for e in result["episodes"]] == [0, 1, 2]
    assert result["success_rate"] == 1.0, result["episodes"]
    threshold = 0.02 if name == "reach" else 0.05
    assert all(e["final_error"] < threshold for e in result["episodes"])


def test_panda_gym_reach_episode(model):
    pytest.importorskip("panda_gym")
    result = run_episodes("panda-reach", 2, seed=0, model=model)
    assert result["gym_id"] == "PandaReach-v3"
    assert result["success_rate"] == 1.0, result["episodes"]


def test_cli_writes_json_and_frames(model, tmp_path):
    path = tmp_path / "model.pt"
    model.save(path)
    parser = argparse.ArgumentParser()
    add_parser(parser.add_subparsers(dest="command"))
    out, frames = tmp_path / "reach.json", tmp_path / "frames"
    args = parser.parse_args(
        [
            "robot",
            "--env",
            "reach",
            "--episodes",
            "1",
            "--seed",
            "3",
            "--model",
            str(path),
            "--json",
            str(out),
            "--render",
            str(frames),
        ]
    )
    args.run(args)
    written = json.loads(out.read_text())
    assert set(written) >= {"success_rate", "mean_steps", "final_error", "episodes"}
    assert written["episodes"][0]["seed"] == 3
    assert (frames / "summary.png").is_file() and any(frames.glob("frame_*.png"))


def push_controller(model):
    """A push controller planned for seed 0 of ``cvae_dmp/Push-v0``, and its settings."""
    env = gymnasium.make("cvae_dmp/Push-v0")
    scene = scene_of(env.reset(seed=0)[0], env)
    env.close()
    planner = Planner(model)
    (plan,) = planner.plan("push", [scene])
    return planner.controller(plan, scene), planner.settings


def test_push_reapproaches_around_the_cube_at_push_height(model):
    controller, s = push_controller(model)
    obj, goal = np.array([0.0, 0.0, 0.02]), np.array([0.15, 0.0, 0.02])
    controller.phase = "push"
    beside = np.array([0.0, 0.05, s.push_height])  # off the push line: re-approach
    target, _ = controller(beside, obj, goal)
    assert controller.phase == "around" and controller.realignments == 1
    np.testing.assert_allclose(target, [0.0, s.around_radius, s.push_height], atol=1e-12)
    target, _ = controller(np.array([0.0, s.around_radius, s.push_height]), obj, goal)
    assert np.linalg.norm(target[:2]) == pytest.approx(s.around_radius)
    assert target[0] < 0.0 and target[2] == s.push_height
    _, behind, _ = push_points(obj, goal, s)
    target, _ = controller(np.append(behind, s.push_height), obj, goal)
    np.testing.assert_allclose(target[:2], behind)
    assert controller.phase == "push"


def test_push_height_rises_near_the_end_of_the_reach(model):
    controller, s = push_controller(model)
    assert controller._push_height(np.zeros(2)) == s.push_height
    corner = controller._push_height(np.array([0.2, 0.2]))
    assert corner == pytest.approx(s.push_height + s.edge_raise)


def test_targets_stay_within_the_reach(model):
    controller, s = push_controller(model)
    base = np.asarray(s.base)
    far = controller._into_workspace(np.array([0.35, 0.3]))
    assert np.linalg.norm(far - base) == pytest.approx(s.reach)
    assert np.abs(far).max() <= s.workspace
    inside = np.array([0.1, -0.25])
    np.testing.assert_array_equal(controller._into_workspace(inside), inside)


@pytest.mark.parametrize("x", [0.14, 0.15])
def test_push_start_beyond_the_reach_moves_in_then_around(model, x):
    controller, s = push_controller(model)
    obj, goal = np.array([x, 0.0, 0.02]), np.array([-0.1, 0.0, 0.02])
    direction, behind, _ = push_points(obj, goal, s)
    assert np.linalg.norm(behind - np.asarray(s.base)) > s.reach  # the nominal start
    turned, start = controller._reachable_push(obj[:2], direction, behind)
    assert np.linalg.norm(start - np.asarray(s.base)) <= s.reach + 1e-12
    radius = np.linalg.norm(start - obj[:2])
    assert s.pusher_offset + s.min_standoff - 1e-12 <= radius < s.pusher_offset + s.standoff
    np.testing.assert_allclose(turned, (obj[:2] - start) / radius, atol=1e-12)
    if x == 0.14:  # moving closer is enough
        np.testing.assert_allclose(turned, direction, atol=1e-12)
    else:  # the start also turns around the cube, as little as needed
        assert 0.0 < np.arccos(turned @ direction) < np.pi / 2


def test_push_goes_down_only_behind_and_clear_of_the_cube(model):
    controller, s = push_controller(model)
    obj, direction = np.zeros(3), np.array([1.0, 0.0])
    behind = -(s.pusher_offset + s.standoff)
    assert controller._behind_clear(np.array([behind, 0.005, 0.08]), obj, direction)
    assert not controller._behind_clear(np.array([behind, 0.02, 0.08]), obj, direction)
    touching = -(s.pusher_offset + 0.5 * s.clearance)
    assert not controller._behind_clear(np.array([touching, 0.0, 0.08]), obj, direction)
    assert not controller._behind_clear(np.array([0.1, 0.0, 0.08]), obj, direction)


def test_push_dmp_does_not_fall_behind_the_pusher(model):
    controller, _ = push_controller(model)
    tracker, direction = controller.tracker, np.array([0.6, 0.8])
    tracker.y, tracker.z = np.array([0.5, 0.5]), -0.3 * direction
    pusher = np.array([0.5, 0.5]) + 0.1 * direction + 0.02 * np.array([-0.8, 0.6])
    tracker.not_behind(pusher, direction)
    np.testing.assert_allclose((tracker.y - pusher) @ direction, 0.0, atol=1e-15)
    np.testing.assert_array_equal(tracker.z, np.zeros(2))
    ahead = tracker.y + 0.05 * direction
    tracker.y, tracker.z = ahead.copy(), 0.2 * direction
    tracker.not_behind(pusher, direction)
    np.testing.assert_array_equal(tracker.y, ahead)
    np.testing.assert_allclose(tracker.z, 0.2 * direction)
