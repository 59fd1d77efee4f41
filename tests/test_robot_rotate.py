"""PickPlaceRotate-v0: a block to set down at a goal heading, the teacher that turns the
hand for it, and the pose strokes ``(x, y, z, grip, heading)`` that learn it."""

from __future__ import annotations

import dataclasses

import gymnasium
import numpy as np
import pytest
from cvae_dmp import DMPConfig, orientation, rollout
from cvae_dmp.robot.adapters import goal_env
from cvae_dmp.robot.adapters.metaworld import MetaWorldAdapter
from cvae_dmp.robot.adapters.table import TableAdapter
from cvae_dmp.robot.demos import record, record_many
from cvae_dmp.robot.envs import BLOCK_HALF, YAW_SCALE
from cvae_dmp.robot.episodes import Episode, play, read_scenes
from cvae_dmp.robot.executor import Executor
from cvae_dmp.robot.outline import infer_specs, spec_of
from cvae_dmp.robot.runner import (
    DEMO_SEED,
    TURNING_METHODS,
    fit_skills,
    methods_of,
    paths_figure,
    run_methods,
)
from cvae_dmp.robot.skills import HEADING_SPREAD, Skill, fit_heading, plan_strokes, split_strokes
from cvae_dmp.robot.tasks import SPECS, TaskSpec, Waypoint
from cvae_dmp.robot.teacher import teacher_policy
from PIL import Image

ADAPTER = TableAdapter()
TASK = "pick_place_rotate"


@pytest.fixture(scope="module")
def demos():
    """Ten expert demonstrations of the task, from the demo seeds."""
    return record(TASK, 10, DEMO_SEED)


@pytest.fixture(scope="module")
def strokes(demos):
    return split_strokes(demos, infer_specs(demos))


@pytest.fixture(scope="module")
def model(strokes):
    """The pose model as ``cvae-dmp robot`` trains it (the skill models' settings)."""
    return fit_skills(strokes, scaling=ADAPTER.scaling)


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


def test_the_recorder_keeps_the_hands_heading_and_the_scene_headings(demos) -> None:
    assert demos.trajectories.shape == (10, 100, 5)
    assert demos.context["object_heading"].shape == (10, 1)
    assert demos.context["goal_heading"].shape == (10, 1)
    scenes = read_scenes(ADAPTER, TASK, DEMO_SEED, range(3))
    for i, scene in enumerate(scenes):  # the first demos are the first episodes (all succeed)
        assert demos.trajectories[i, 0, 4] == pytest.approx(scene["ee_heading"][0], abs=1e-6)
        assert demos.context["goal_heading"][i, 0] == pytest.approx(scene["goal_heading"][0])
    # set down at the goal's heading, or half a turn from it (the block's symmetry)
    left = demos.trajectories[:, -1, 4] - demos.context["goal_heading"][:, 0]
    assert np.all(np.abs((left + np.pi / 2) % np.pi - np.pi / 2) < np.radians(10))
    with pytest.raises(ValueError, match="recorded apart"):
        record_many(["pick_place", TASK], 1, DEMO_SEED)


def test_the_heading_dimension_is_the_log_space_orientation_dmp() -> None:
    """A heading run on the position system (its fifth dimension) is the log-space
    orientation DMP of the hand's rotation about the vertical."""
    rng = np.random.default_rng(0)
    config = DMPConfig(n_dims=5, n_steps=60, scaling="upright")
    force = rng.normal(0.0, 30.0, (60, 5))
    start, goal = rng.uniform(-1, 1, 5), rng.uniform(-1, 1, 5)
    heading = rollout(force, start, goal, config)[:, 4]

    def yaw(angle):
        return np.stack([np.cos(angle / 2), 0 * angle, 0 * angle, np.sin(angle / 2)], -1)

    tangent = np.zeros((60, 3))
    tangent[:, 2] = force[:, 4]
    q = orientation.rollout(
        tangent, yaw(start[4]), yaw(goal[4]), DMPConfig(n_dims=3, n_steps=60, scaling="none")
    )
    turned = 2 * np.arctan2(q[:, 3], q[:, 0])
    assert np.abs(turned - heading).max() < 1e-12


def test_fit_heading_finds_the_symmetry_the_offsets_show() -> None:
    rng = np.random.default_rng(1)
    noise = rng.normal(0.0, 0.01, 12)
    offset, period, spread = fit_heading(0.3 + noise)
    assert period == pytest.approx(2 * np.pi) and offset == pytest.approx(0.3, abs=0.01)
    assert spread < HEADING_SPREAD
    halves = 0.3 + noise + np.pi * rng.integers(-1, 2, 12)
    offset, period, _ = fit_heading(halves)
    assert period == pytest.approx(np.pi) and offset == pytest.approx(0.3, abs=0.01)
    quarters = -0.2 + noise + np.pi / 2 * np.arange(12)
    assert fit_heading(quarters)[1] == pytest.approx(np.pi / 2)
    scattered = rng.uniform(-np.pi, np.pi, 12)
    assert fit_heading(scattered)[1] == pytest.approx(2 * np.pi)
    assert fit_heading(scattered)[2] > HEADING_SPREAD


def test_the_outline_found_has_the_written_waypoints_and_headings(demos, strokes) -> None:
    spec = infer_specs(demos)[TASK]
    assert spec.waypoints == SPECS[TASK].waypoints and spec.turns
    assert "turned to object_heading" in spec.describe()
    skill = Skill.learn(strokes, spec)
    assert skill.turns and skill.headings.shape == skill.periods.shape == (3,)
    assert np.abs(skill.headings).max() < np.radians(5)  # the hand at its anchor's heading
    low, high = skill.heading_range
    assert low < 0 < high and strokes.trajectories.shape[2] == 5


def test_a_goal_heading_is_the_nearest_of_its_period_within_the_range(strokes) -> None:
    spec = spec_of(strokes, TASK)
    skill = dataclasses.replace(
        Skill.learn(strokes, spec),
        headings=np.zeros(3),
        periods=np.full(3, np.pi),
        heading_range=np.array([-2.0, 2.0]),
    )
    scene = {"ee": np.zeros(3), "object": np.zeros(3), "goal": np.ones(3)}
    scene |= {"object_heading": np.array([0.0]), "goal_heading": np.array([1.2])}
    frame = np.eye(3)
    assert skill.goal(2, scene, frame)[4] == pytest.approx(1.2)
    assert skill.goal(2, scene, frame, near=1.5)[4] == pytest.approx(1.2)
    assert skill.goal(2, scene, frame, near=-1.5)[4] == pytest.approx(1.2 - np.pi)
    narrow = dataclasses.replace(skill, heading_range=np.array([-1.5, 1.5]))
    assert narrow.goal(2, scene, frame, near=-1.5)[4] == pytest.approx(1.2)  # within reach
    whole = dataclasses.replace(narrow, periods=np.full(3, 2 * np.pi))
    turned = scene | {"goal_heading": np.array([1.6])}
    assert whole.goal(2, turned, frame, near=0.0)[4] == pytest.approx(1.6)  # the nearest to it
    assert narrow.goal(2, turned, frame, near=1.6)[4] == pytest.approx(1.6 - np.pi)


def test_the_pose_model_plans_turns_and_the_executor_sends_headings(model, strokes) -> None:
    skill = Skill.learn(model.demonstrations, spec_of(strokes, TASK))
    scene = read_scenes(ADAPTER, TASK, 1000, [0])[0]
    plan = plan_strokes("model", skill, [scene], model)
    assert [s.shape for s in plan.strokes] == [(1, 100, 5)] * 3
    assert plan.strokes[0][0, 0, 4] == pytest.approx(scene["ee_heading"][0])
    grasp = plan.strokes[0][0, -1, 4] - scene["object_heading"][0]
    assert abs((grasp + np.pi / 2) % np.pi - np.pi / 2) < np.radians(5)
    held = plan_strokes("model-fixed-heading", skill, [scene], model)
    assert np.all(np.concatenate(held.episode(0))[:, 4] == scene["ee_heading"][0])
    np.testing.assert_array_equal(held.strokes[1][..., :4], plan.strokes[1][..., :4])
    executor = Executor(plan.episode(0), skill, scene, plan.ends)
    target, grip, heading = executor(scene)
    assert target.shape == (3,) and 0.0 <= grip <= 1.0 and np.isfinite(heading)


def test_a_pose_skill_needs_a_hand_that_turns(model, strokes) -> None:
    skill = Skill.learn(model.demonstrations, spec_of(strokes, TASK))
    scene = read_scenes(ADAPTER, "pick_place", 1000, [0])[0]
    with pytest.raises(ValueError, match="turns the hand"):
        plan_strokes("model", skill, [scene], model)
    position = dataclasses.replace(
        SPECS[TASK],
        waypoints=tuple(dataclasses.replace(w, heading=None) for w in skill.spec.waypoints),
    )
    with pytest.raises(ValueError, match="names no headings"):
        Skill.learn(model.demonstrations, position)
    with pytest.raises(ValueError, match="every waypoint names a heading or none"):
        TaskSpec(TASK, (Waypoint("object", "grip", heading="object_heading"), Waypoint("goal")))
    assert methods_of(TASK)[-len(TURNING_METHODS) :] == TURNING_METHODS
    assert not set(TURNING_METHODS) & set(methods_of("pick_place"))


def test_the_pose_model_turns_the_block_and_the_turn_matters(model) -> None:
    """Measured on 200 held-out seeds in docs/robot.md; here ten tuning seeds."""
    results = run_methods(TASK, ["model", "model-fixed-heading"], 10, 1000, model, workers=1)
    assert results["model"]["success_rate"] >= 0.9
    assert results["model-fixed-heading"]["success_rate"] <= 0.5


def test_episodes_keep_the_hands_heading_and_the_figure_shows_it(model, strokes, tmp_path) -> None:
    skill = Skill.learn(model.demonstrations, spec_of(strokes, TASK))
    scene = read_scenes(ADAPTER, TASK, 1000, [0])[0]
    plan = plan_strokes("model", skill, [scene], model)
    env = ADAPTER.make(TASK)
    try:
        outcome = play(Episode(ADAPTER, TASK, 1000, 0, plan, skill, scene), env)
    finally:
        env.close()
    assert outcome.path.shape[1] == 4 and outcome.path[0, 3] == pytest.approx(
        scene["ee_heading"][0]
    )
    paths_figure({"model": [outcome.path]}, tmp_path / "pose.png")
    paths_figure({"model": [outcome.path[:, :3]]}, tmp_path / "position.png")
    with Image.open(tmp_path / "pose.png") as pose, Image.open(tmp_path / "position.png") as flat:
        assert pose.height > 1.4 * flat.height  # a third row: the heading over time
