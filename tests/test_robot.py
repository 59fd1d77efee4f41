"""Robot skills: our PyBullet environments, strokes, skills, the generic executor, the runner."""

from __future__ import annotations

import copy
import dataclasses
import itertools
import json

import gymnasium
import numpy as np
import pytest
from cvae_dmp import CVAEDMP, Dataset, DMPConfig, rollout
from cvae_dmp.cli import main
from cvae_dmp.model import ModelConfig
from cvae_dmp.robot import ENV_IDS, runner
from cvae_dmp.robot.adapters import resolve
from cvae_dmp.robot.demos import MOVED, REST_SPEED, motion_onset, record_many, run_episode
from cvae_dmp.robot.executor import Executor
from cvae_dmp.robot.runner import ALL_METHODS, run_episodes, run_methods
from cvae_dmp.robot.skills import (
    METHODS,
    Skill,
    plan_strokes,
    scene_frame,
    split_strokes,
    world_strokes,
)
from cvae_dmp.robot.tasks import SPECS, TaskSpec, Waypoint, spec_for
from cvae_dmp.robot.workspace import Workspace

IDS = [gym_id for gym_id, _, _ in ENV_IDS.values()]


@pytest.fixture(scope="module")
def demos() -> Dataset:
    """Three teacher demonstrations of each of our tasks (seeds never evaluated here)."""
    return record_many(["reach", "push", "pick_place"], 3, seed=100_000)


@pytest.fixture(scope="module")
def strokes(demos: Dataset) -> Dataset:
    """The demonstrations cut by the hand-written specs (the outline's tests infer them)."""
    return split_strokes(demos, SPECS)


@pytest.fixture(scope="module")
def model(strokes: Dataset) -> CVAEDMP:
    """A small CVAE-DMP on the strokes (a few seconds on 2 cores)."""
    dmp = DMPConfig(n_dims=4, n_steps=strokes.n_steps, scaling="upright")
    config = ModelConfig(epochs=4, augment_per_demo=3)
    return CVAEDMP(config, dmp).fit(strokes, progress=False)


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


# ------------------------------------------------------------------ the recorder


def _demo(linger: int) -> tuple[np.ndarray, dict, bool, float]:
    """A teacher push on one seed, ``linger`` ticks past success, and the cube's final distance
    to the goal."""
    adapter, task = resolve("push")
    env = adapter.make(task)
    try:
        path, context, success = run_episode(
            adapter, task, env, adapter.expert(task), 100_003, linger=linger
        )
        cube, goal = env.unwrapped.cube_position(), env.unwrapped.goal
    finally:
        env.close()
    return path, context, success, float(np.linalg.norm(cube - goal))


def test_a_demonstration_goes_on_past_the_first_success():
    edge, edge_context, edge_success, edge_distance = _demo(0)
    path, context, success, distance = _demo(3)
    assert edge_success and success
    assert edge_distance < 0.05  # the push env's success radius: it stopped on reaching it
    assert len(path) == len(edge) + 3 and context["steps"][0] == edge_context["steps"][0] + 3
    np.testing.assert_array_equal(path[: len(edge) - 1], edge[:-1])  # the same episode
    assert distance != edge_distance  # the scene went on after the success
    with pytest.raises(ValueError, match="linger"):
        _demo(-1)


# ------------------------------------------------------------------ specs and strokes


def test_motion_onset_counts_from_where_the_object_rests():
    still = np.zeros((40, 3))
    assert motion_onset(still) is None
    pushed = still.copy()
    pushed[20:, 0] = 0.002 * np.arange(1, 21)  # 2 mm per tick from tick 20 on
    assert motion_onset(pushed) == 22  # 6 mm > MOVED: the first tick seen moved
    settling = pushed.copy()
    settling[1:4, 2] = [-0.003, -0.006, -0.007]  # falls 7 mm into place after the reset
    settling[4:, 2] = -0.007
    assert motion_onset(settling) == 22
    creeping = pushed.copy()
    creeping[:20, 1] = 0.5 * REST_SPEED * np.arange(20)  # 4.75 mm in all, slowly
    creeping[20:, 1] = creeping[19, 1]
    assert creeping[19, 1] > 0.9 * MOVED and motion_onset(creeping) == 22
    nudged = still.copy()
    nudged[10, 0] = 2 * REST_SPEED  # one jolt, then back: no motion
    assert motion_onset(nudged) is None
    assert motion_onset(settling[:4]) is None  # never at rest


def test_specs_name_entries_and_strokes():
    push = spec_for("push")
    assert push.stroke_names() == ("push:0", "push:1")
    assert push.entries == ("object", "goal")
    assert push.timings == ("object_moves",)
    assert spec_for("reach").stroke_names() == ("reach",)
    assert SPECS["pick_place"].timings == ("grip_changes", "object_moves")
    with pytest.raises(ValueError, match="known tasks"):
        spec_for("stack")
    with pytest.raises(ValueError, match="event"):
        Waypoint("object", "touches")
    with pytest.raises(ValueError, match="last one"):
        TaskSpec("x", (Waypoint("object", "moves"),))
    with pytest.raises(ValueError, match=r"\['handle'\]"):
        TaskSpec("x", (Waypoint("handle"),)).check_entries(["ee", "goal"], "this env")
    # only the pushed (not held) object's line is followed, and only along an axis
    assert [t for t, spec in SPECS.items() if spec.follow] == ["push"]
    with pytest.raises(ValueError, match="follow"):
        TaskSpec("x", follow=True)


def test_split_strokes_cuts_each_demo_at_its_events(demos, strokes):
    assert strokes.task_names == (
        "reach",
        "push:0",
        "push:1",
        "pick_place:0",
        "pick_place:1",
        "pick_place:2",
    )
    assert strokes.trajectories.shape == (3 * 6, demos.n_steps, 4)
    world = world_strokes(strokes)
    for task in ("push", "pick_place"):
        names = spec_for(task).stroke_names()
        rows = [np.flatnonzero(strokes.labels == strokes.task_index(n)) for n in names]
        originals = demos.trajectories[demos.labels == demos.task_index(task)]
        for i, demo in enumerate(originals):
            chain = [world[r[i]] for r in rows]
            np.testing.assert_allclose(chain[0][0], demo[0], atol=1e-12)
            np.testing.assert_allclose(chain[-1][-1], demo[-1], atol=1e-12)
            for before, after in itertools.pairwise(chain):
                np.testing.assert_allclose(before[-1], after[0], atol=1e-12)
            ticks = sum(strokes.context["ticks"][r[i], 0] for r in rows)
            steps = demos.context["steps"][demos.labels == demos.task_index(task)][i, 0]
            assert ticks == pytest.approx(steps)
    # The grasp stroke ends open (up to the resampling of the tick where the command
    # changes), the next one closes: the grip changes inside a stroke of its own.
    rows = strokes.labels == strokes.task_index("pick_place:0")
    grasp, ticks = strokes.trajectories[rows], strokes.context["ticks"][rows, 0]
    closing = strokes.trajectories[strokes.labels == strokes.task_index("pick_place:1")]
    for stroke, tick_count in zip(grasp, ticks, strict=True):
        last_tick = int(np.ceil((len(stroke) - 1) / tick_count)) + 1  # samples of its last tick
        np.testing.assert_array_equal(stroke[:-last_tick, 3], 0.0)
    assert grasp[:, :, 3].max() < 0.5
    np.testing.assert_array_equal(closing[:, -1, 3], 1.0)


def test_strokes_are_kept_in_their_spec_frame(demos, strokes):
    # push's offsets and strokes lie in the frame of its cube-to-goal line: each stroke is
    # its world stroke turned about the vertical by minus that line's heading; reach has no
    # axis, so its strokes are the world's
    world = world_strokes(strokes)
    heading = strokes.context["heading"][:, 0]
    line = strokes.context["goal"] - strokes.context["object"]
    push = np.isin(strokes.labels, [strokes.task_index(n) for n in ("push:0", "push:1")])
    np.testing.assert_allclose(heading[push], np.arctan2(line[push, 1], line[push, 0]))
    reach = strokes.labels == strokes.task_index("reach")
    np.testing.assert_array_equal(heading[reach], 0.0)
    np.testing.assert_array_equal(strokes.trajectories[reach], world[reach])
    c, s = np.cos(heading[push]), np.sin(heading[push])
    along = c[:, None] * world[push, :, 0] + s[:, None] * world[push, :, 1]
    across = -s[:, None] * world[push, :, 0] + c[:, None] * world[push, :, 1]
    np.testing.assert_allclose(strokes.trajectories[push, :, 0], along, atol=1e-12)
    np.testing.assert_allclose(strokes.trajectories[push, :, 1], across, atol=1e-12)
    np.testing.assert_array_equal(strokes.trajectories[push, :, 2:], world[push, :, 2:])


def test_strokes_of_an_older_version_are_planned_in_world_axes(strokes):
    # strokes without their `heading` (recorded before strokes were kept in their spec's
    # frame) lie in world axes: the skill says so and learns the same geometry, and a model
    # of them plans in world axes
    context = {key: value for key, value in strokes.context.items() if key != "heading"}
    world = Dataset(world_strokes(strokes), strokes.labels, strokes.task_names, context)
    framed, older = (Skill.learn(data, spec_for("push")) for data in (strokes, world))
    assert framed.framed and not older.framed
    np.testing.assert_allclose(older.offsets, framed.offsets, atol=1e-12)
    dmp = DMPConfig(n_dims=4, n_steps=world.n_steps, scaling="none")
    model = CVAEDMP(ModelConfig(epochs=2, augment_per_demo=1), dmp).fit(world, progress=False)
    scene = _scene(3)
    start = np.append(scene["ee"], older.grips[0])
    goal = older.goal(0, scene, scene_frame(scene, older.spec))
    direct = model.generate("push:0", start, goal, sample=False).positions[0]
    plan = plan_strokes("model", older, [scene], model)
    np.testing.assert_allclose(plan.strokes[0][0], direct, atol=1e-12)
    # read as strokes in the spec's frame, the same model's shapes turn with the push
    turned = plan_strokes("model", dataclasses.replace(older, framed=True), [scene], model)
    assert np.abs(turned.strokes[0][0] - direct).max() > 1e-4


def test_split_strokes_rejects_demos_without_context(demos):
    bare = Dataset(demos.trajectories, demos.labels, demos.task_names)
    with pytest.raises(ValueError, match="context entries"):
        split_strokes(bare, SPECS)
    with pytest.raises(ValueError, match="x, y, z, grip"):
        split_strokes(Dataset.builtin(digits=("1",), n_per_task=2), SPECS)


def _skill_data(offset: np.ndarray) -> Dataset:
    """Two-stroke demos that end ``offset`` (in the object-to-goal frame) from the goal."""
    rng = np.random.default_rng(0)
    rows, context = [], {"object": [], "goal": [], "ticks": [], "demo": []}
    spec = spec_for("push")
    for stroke in range(2):
        for demo in range(4):
            obj = np.append(rng.uniform(-0.1, 0.1, 2), 0.02)
            goal = np.append(rng.uniform(-0.1, 0.1, 2), 0.02)
            frame = scene_frame({"object": obj, "goal": goal}, spec)
            end = (goal if stroke else obj) + frame @ (offset if stroke else -offset)
            y = np.linspace(np.array([0.0, 0.0, 0.2, 0.0]), np.append(end, 0.0), 50)
            rows.append(y)
            for key, value in (("object", obj), ("goal", goal), ("ticks", [10.0 + stroke])):
                context[key].append(value)
            context["demo"].append([float(demo)])
    labels = np.repeat([0, 1], 4)
    return Dataset(np.array(rows), labels, ("push:0", "push:1"), context)


def test_a_skill_learns_where_its_strokes_end_in_the_scene_frame():
    offset = np.array([-0.04, 0.01, 0.015])
    skill = Skill.learn(_skill_data(offset), spec_for("push"))
    np.testing.assert_allclose(skill.offsets, [-offset, offset], atol=1e-12)
    np.testing.assert_array_equal(skill.ticks, [10.0, 11.0])
    # The strokes are straight lines of 50 samples at constant speed: their top speed per
    # tick is their length over their ticks; the skill keeps the median over the demos.
    data = _skill_data(offset)
    lengths = np.linalg.norm(data.trajectories[:, -1, :3] - data.trajectories[:, 0, :3], axis=1)
    speeds = lengths / data.context["ticks"][:, 0]
    np.testing.assert_allclose(skill.speeds, [np.median(speeds[:4]), np.median(speeds[4:])])
    # In a new scene the end lies at the same place relative to the cube-to-goal line.
    scene = {"ee": np.zeros(3), "object": np.array([0.1, 0.0, 0.02]), "goal": np.zeros(3)}
    np.testing.assert_allclose(
        skill.goal(1, scene, scene_frame(scene, skill.spec))[:3],
        [0.04, -0.01, 0.015],
        atol=1e-12,
    )
    with pytest.raises(ValueError, match="no strokes"):
        Skill.learn(_skill_data(offset), spec_for("pick_place"))


# ------------------------------------------------------------------ planning and executor


def _scene(seed: int, env: str = "push") -> dict[str, np.ndarray]:
    adapter, task = resolve(env)
    environment = adapter.make(task)
    try:
        return adapter.read(environment.reset(seed=seed)[0])
    finally:
        environment.close()


@pytest.mark.parametrize("method", [m for m in METHODS if m != "model-fixed-heading"])
def test_every_method_plans_a_chain_from_the_hand_to_its_waypoints(model, method):
    """(The heading held fixed: tests/test_robot_rotate.py, where the hand turns.)"""
    skill = Skill.learn(model.demonstrations, spec_for("pick_place"))
    scenes = [_scene(s, "pick_place") for s in (1, 2)]
    plan = plan_strokes(method, skill, scenes, model)
    goal_only = method in ("zero-force", "straight-line")
    assert plan.ends == ((2,) if goal_only else (0, 1, 2))
    assert all(c.shape == (2, model.dmp.n_steps, 4) for c in plan.strokes)
    for i, scene in enumerate(scenes):
        np.testing.assert_allclose(plan.strokes[0][i, 0, :3], scene["ee"], atol=1e-12)
        frame = scene_frame(scene, skill.spec)
        for j, (end, stroke) in enumerate(zip(plan.ends, plan.strokes, strict=True)):
            goal = skill.goal(end, scene, frame)
            if method in ("model",) or "straight-line" in method:
                np.testing.assert_allclose(stroke[i, -1], goal, atol=1e-9)
            else:  # a plain DMP gets close to its goal in the run, not onto it
                miss = np.linalg.norm(stroke[i, -1] - goal)
                assert miss < 0.1 * max(np.linalg.norm(goal - stroke[i, 0]), 0.01)
            if j:
                np.testing.assert_allclose(stroke[i, 0], plan.strokes[j - 1][i, -1], atol=1e-12)
    first = plan.strokes[0]
    if "straight-line" in method:
        steps = np.diff(first[0], axis=0)
        np.testing.assert_allclose(steps, np.broadcast_to(steps[0], steps.shape), atol=1e-12)
    if "zero-force" in method:
        goals = [skill.goal(plan.ends[0], e, scene_frame(e, skill.spec)) for e in scenes]
        expected = rollout(np.zeros_like(first), first[:, 0], np.array(goals), model.dmp)
        np.testing.assert_allclose(first, expected, atol=1e-12)


def test_the_model_method_needs_a_model_of_the_strokes(model):
    skill = Skill.learn(model.demonstrations, spec_for("push"))
    digits = CVAEDMP(ModelConfig(epochs=1, augment_per_demo=1)).fit(
        Dataset.builtin(digits=("1",), n_per_task=2), progress=False
    )
    for other in (None, digits):
        with pytest.raises(ValueError, match="push:0"):
            plan_strokes("model", skill, [_scene(1)], other)
    with pytest.raises(ValueError, match="method"):
        plan_strokes("teleport", skill, [_scene(1)], model)


def test_a_model_conditioned_on_the_scene_plans_with_its_entries(strokes, tmp_path, capsys):
    dmp = DMPConfig(n_dims=4, n_steps=strokes.n_steps, scaling="upright")
    config = ModelConfig(epochs=4, augment_per_demo=3, context=("object", "goal"))
    model = CVAEDMP(config, dmp).fit(strokes, progress=False)
    skill = Skill.learn(model.demonstrations, spec_for("push"))
    scenes = [_scene(1), _scene(2)]
    planned = plan_strokes("model", skill, scenes, model).strokes[0]
    scene = scenes[0]
    start = np.append(scene["ee"], skill.grips[0])
    goal = skill.goal(0, scene, scene_frame(scene, skill.spec))
    for own in (0, 1):  # the first scene's stroke, generated with each scene's context
        context = {name: scenes[own][name] for name in ("object", "goal")}
        alone = model.generate("push:0", start, goal, sample=False, context=context).positions
        gap = np.abs(alone[0] - planned[0]).max()
        assert gap < 1e-6 if own == 0 else gap > 1e-4
    lacking = [{k: v for k, v in scene.items() if k != "goal"} for scene in scenes]
    with pytest.raises(ValueError, match=r"context entries \['goal'\], which the scenes lack"):
        plan_strokes("model", skill, lacking, model)
    model.save(tmp_path / "m.pt")
    argv = ["robot", "--env", "push", "--episodes", "1", "--model", str(tmp_path / "m.pt")]
    assert main([*argv, "--context", "object"]) == 2
    assert "--context: only for the model trained here" in capsys.readouterr().err


def _executor(model: CVAEDMP, method: str, env: str = "push", **settings):
    """The skill of ``env``'s task, its scene of seed 3, the chain ``method`` plans there and
    an executor of it (with ``settings``)."""
    skill = Skill.learn(model.demonstrations, spec_for(resolve(env)[1]))
    scene = _scene(3, env)
    plan = plan_strokes(method, skill, [scene], model)
    chain = plan.episode(0)
    return skill, scene, chain, Executor(chain, skill, scene, plan.ends, **settings)


def test_the_executor_plays_the_chain_at_the_demo_pace_and_follows_a_moving_goal(model):
    skill, scene, chain, executor = _executor(model, "straight-line-waypoints")
    entries = dict(scene)
    targets = []
    for _ in range(int(sum(executor.ticks)) + 3):
        target, grip = executor(entries)
        assert 0.0 <= grip <= 1.0
        targets.append(target)
        entries = {**entries, "ee": target}  # a hand that follows exactly
    assert executor.done
    # A straight stroke played through a DMP whose force reproduces it: the targets lie on
    # the planned chain, and the last one is the final goal.
    np.testing.assert_allclose(targets[-1], chain[-1][-1, :3], atol=1e-9)
    first = np.array(targets[: int(executor.ticks[0])])
    line = chain[0][:, :3]
    distance = np.linalg.norm(line[None] - first[:, None], axis=2).min(1)
    assert distance.max() < 1e-9
    # The goal entry moves (along the cube-to-goal line, which keeps its direction): the
    # final target moves with it.
    shift = 0.05 * scene_frame(entries, skill.spec)[:, 0]
    target, _ = executor({**entries, "goal": entries["goal"] + shift})
    np.testing.assert_allclose(target - targets[-1], shift, atol=1e-9)


def _turned(entries: dict[str, np.ndarray], angle: float, keys=("ee", "object")) -> dict:
    """``entries`` with ``keys`` turned about the goal by ``angle`` (rad) in the plane."""
    c, s = np.cos(angle), np.sin(angle)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    goal = entries["goal"]
    return {k: goal + turn @ (v - goal) if k in keys else v for k, v in entries.items()}


def test_the_executor_turns_the_push_with_the_cube_to_goal_line(model):
    _, scene, _, executor = _executor(model, "model", drift=0.0)  # the turn alone
    entries = dict(scene)
    for _ in range(int(executor.ticks[0]) + 2):  # into the push stroke, the hand following
        target, _ = executor(entries)
        entries = {**entries, "ee": target}
    assert executor.stroke == 1
    straight, turned = executor, copy.deepcopy(executor)
    # The cube drifts off its line: in a scene turned about the goal (the push stroke's
    # waypoint) by the line's turn, the rest of the push is the same, turned.
    angle = 0.3
    for _ in range(3):
        target, grip = straight(entries)
        other, other_grip = turned(_turned(entries, angle))
        np.testing.assert_allclose(
            other, _turned({**entries, "ee": target}, angle)["ee"], atol=1e-9
        )
        assert other_grip == grip
        assert np.linalg.norm(other - target) > 0.01
        entries = {**entries, "ee": target}
    # Pick and place carries the cube (its spec does not follow): in the carry to the goal,
    # a cube off the line turns nothing.
    _, entries, _, executor = _executor(model, "model", "pick_place")
    for _ in range(int(sum(executor.ticks[:2])) + 3):
        target, _ = executor(entries)
        entries = {**entries, "ee": target}
    assert executor.stroke == 2
    still, moved = executor, copy.deepcopy(executor)
    for _ in range(3):
        target, _ = still(entries)
        np.testing.assert_array_equal(moved(_turned(entries, angle, ["object"]))[0], target)
        entries = {**entries, "ee": target}


def test_the_executor_moves_the_push_with_the_cube_across_its_line(model):
    _, scene, _, executor = _executor(model, "model", patience=100)
    entries = dict(scene)
    for _ in range(int(executor.ticks[0]) + 2):  # into the push stroke, the hand following
        target, _ = executor(entries)
        entries = {**entries, "ee": target}
    assert executor.stroke == 1 and executor.drift == 0.5
    frame = scene_frame(entries, executor.skill.spec)
    far = {**entries, "ee": entries["ee"] + 1.0}  # the hand lags: the phase waits, targets = y
    # The cube moves 1 cm across its line, or along it: the target moves with half of its
    # move across the (new) line, beyond what the turn alone does (drift 0).
    for move, across_line in ((0.01 * frame[:, 1], True), (0.01 * frame[:, 0], False)):
        drifting, turning = copy.deepcopy(executor), copy.deepcopy(executor)
        turning.drift = 0.0
        moved = {**far, "object": entries["object"] + move}
        shift = drifting(moved)[0] - turning(moved)[0]
        across = drifting.frame[:, 1]
        np.testing.assert_allclose(shift, 0.5 * (move @ across) * across, atol=1e-12)
        assert (np.linalg.norm(shift) > 4e-3) == across_line


def test_the_executor_slows_a_stroke_faster_than_the_demos(model):
    skill, scene, chain, executor = _executor(model, "straight-line-waypoints")
    top = np.array([np.linalg.norm(s[-1, :3] - s[0, :3]) for s in chain])  # straight lines
    np.testing.assert_allclose(executor.ticks, np.maximum(skill.ticks, top / skill.speeds))
    # Twice as fast demos leave the median pace; a tenth as fast slows every stroke.
    for factor, expected in ((2.0, skill.ticks), (0.1, 10.0 * skill.ticks)):
        other = dataclasses.replace(skill, speeds=factor * top / skill.ticks)
        paced = Executor(chain, other, scene, executor.ends)
        np.testing.assert_allclose(paced.ticks, expected)
    # The grasp of pick-and-place closes the fingers: slow demos leave its pace alone.
    skill, scene, chain, executor = _executor(model, "straight-line-waypoints", "pick_place")
    slow = dataclasses.replace(skill, speeds=0.01 * skill.speeds)
    paced = Executor(chain, slow, scene, executor.ends).ticks
    closes = [abs(s[-1, 3] - s[0, 3]) >= 0.5 for s in chain]
    assert any(closes) and not all(closes)
    for ticks, median, grasp in zip(paced, skill.ticks, closes, strict=True):
        assert ticks == median if grasp else ticks > median


def test_the_executor_plays_no_stroke_faster_than_its_workspace_allows(model):
    skill, scene, chain, executor = _executor(model, "straight-line-waypoints", "pick_place")
    top = np.array([np.linalg.norm(s[-1, :3] - s[0, :3]) for s in chain])  # straight lines
    closes = np.array([abs(s[-1, 3] - s[0, 3]) >= 0.5 for s in chain])
    speed = 0.5 * float(np.min(top[~closes] / np.asarray(executor.ticks)[~closes]))
    arm = Workspace(base=(-0.6, 0.0), reach=10.0, speed=speed)
    limited = Executor(chain, skill, scene, executor.ends, workspace=arm).ticks
    # Every stroke that keeps its grip is played at most at the arm's speed, so at least
    # twice as long as the demos' pace; the grasp keeps its median ticks.
    np.testing.assert_allclose(limited, np.where(closes, skill.ticks, top / speed))
    assert np.all(np.asarray(limited)[~closes] >= 2.0 * np.asarray(executor.ticks)[~closes])


@pytest.mark.parametrize(
    ("reach", "speed", "named"), [(0.0, None, "reach"), (0.5, 0.0, "speed"), (0.5, -0.01, "speed")]
)
def test_a_workspace_refuses_a_radius_or_speed_that_is_not_positive(reach, speed, named):
    with pytest.raises(ValueError, match=named):
        Workspace(base=(-0.6, 0.0), reach=reach, speed=speed)


def test_the_executor_keeps_its_targets_within_the_workspace(model):
    reach = Workspace(base=(-0.6, 0.0), reach=0.55)
    farthest = {}
    for workspace in (None, reach):
        _, scene, _, executor = _executor(model, "model", workspace=workspace)
        entries, distances = dict(scene), []
        for _ in range(int(sum(executor.ticks)) + 3):
            target, _ = executor(entries)
            distances.append(float(np.linalg.norm(target[:2] - reach.base)))
            entries = {**entries, "ee": target}  # a hand that follows exactly
        farthest[workspace] = max(distances)
    assert farthest[None] > reach.reach + 0.01  # the targets leave the workspace
    assert farthest[reach] <= reach.reach + 1e-12  # unless it is given
    np.testing.assert_allclose(reach.clamp(np.array([0.5, 0.0, 0.3])), [-0.05, 0.0, 0.3])


def test_the_executor_plays_every_stroke_as_planned_from_rest(model):
    # Each planned stroke is a rollout from rest whose force reproduces it from rest only: a
    # hand that follows exactly is sent along every stroke of the chain, sample for sample
    # (handing a stroke's final velocity on to the next would bend the next off its plan).
    _, scene, chain, executor = _executor(model, "model", "pick_place")
    entries = dict(scene)
    played = [[] for _ in chain]
    while not executor.done:
        target, _ = executor(entries)
        played[executor.stroke].append(target)
        entries = {**entries, "ee": target}
    assert len(chain) > 1
    for stroke, targets in zip(chain, played, strict=True):
        distance = np.linalg.norm(stroke[None, :, :3] - np.array(targets)[:, None], axis=2)
        assert distance.min(1).max() < 1e-9


def test_a_played_stroke_holds_until_the_hand_arrives_but_not_forever(model):
    def second_stroke_begins(hand_at: int) -> int:
        """The tick at which the second stroke begins, the hand held at sample ``hand_at``
        of the first (the phase never waits: a lag of 10 m)."""
        settings = {"lag": 10.0, "arrive": 0.02, "arrive_patience": 5}
        _, scene, chain, executor = _executor(model, "model", "pick_place", **settings)
        hand = {**scene, "ee": chain[0][hand_at, :3]}
        ticks = int(executor.ticks[0]) + 20
        return next(t for t in range(ticks) if executor(hand) and executor.stroke == 1)

    _, _, chain, _ = _executor(model, "model", "pick_place")
    assert np.linalg.norm(chain[0][-1, :3] - chain[0][0, :3]) > 0.02
    # a hand at the first stroke's end lets the second begin once the first is played; a
    # hand that never leaves its start holds the first at its end, `arrive_patience` ticks
    assert second_stroke_begins(0) == second_stroke_begins(-1) + 5


def test_the_executor_waits_for_a_lagging_arm_but_not_forever(model):
    _, scene, _, executor = _executor(model, "straight-line", "reach", lag=0.02, patience=3)
    stuck = dict(scene)  # the hand never moves
    ks = []
    for _ in range(8):
        executor(stuck)
        ks.append(executor.k)
    # it advances once, waits `patience` ticks while the hand lags, then goes on
    assert ks[0] > 0
    assert ks[1] == ks[2] == ks[3] == ks[0]
    assert ks[4] > ks[3]


# ------------------------------------------------------------------ runner and CLI


@pytest.mark.parametrize("env", ["reach", "pick_place"])
def test_runner_methods_side_by_side_on_the_same_seeds(model, env):
    methods = ["model", "zero-force", "straight-line-waypoints", "scripted"]
    results = run_methods(env, methods, 2, seed=7, model=model, specs=SPECS, workers=1)
    for method, result in results.items():
        assert result["method"] == method and result["env"] == env
        assert [e["seed"] for e in result["episodes"]] == [7, 8]
        assert all(1 <= e["steps"] <= 50 for e in result["episodes"])
        assert 0.0 <= result["success_rate"] <= 1.0
        assert result["mean_steps"] == np.mean([e["steps"] for e in result["episodes"]])
    assert results["scripted"]["success_rate"] == 1.0


def test_an_episode_of_a_run_replays_as_a_run_of_its_seed(model):
    """Each scene is planned alone, so no episode depends on the others of its run."""
    run = run_episodes("push", 4, seed=7, model=model, specs=SPECS)["episodes"]  # 2 workers
    for index in (1, 3):
        alone = run_episodes("push", 1, seed=7 + index, model=model, specs=SPECS, workers=1)
        assert [{**e, "index": index} for e in alone["episodes"]] == [run[index]]


def test_runner_rejects_bad_input(model):
    with pytest.raises(ValueError, match="env"):
        run_episodes("stack", 1, model=model)
    with pytest.raises(ValueError, match="method"):
        run_episodes("push", 1, model=model, method="teleport")
    with pytest.raises(ValueError, match="seed"):
        run_episodes("push", 2, seed=100_000 - 1, model=model)
    bare = CVAEDMP(ModelConfig(epochs=1, augment_per_demo=1)).fit(
        Dataset.builtin(digits=("1",), n_per_task=2), progress=False
    )
    with pytest.raises(ValueError, match="no strokes of task 'push'"):
        run_episodes("push", 1, model=bare)


def test_timed_training_reports_its_counts_and_the_two_parts(monkeypatch):
    monkeypatch.setitem(runner.SKILL_TRAINING, "steps_per_6_tasks", 5)
    model, timing = runner.timed_training("table", per_task=1)
    assert set(timing) == {"demos", "strokes", "record_s", "train_s"}
    assert (timing["demos"], timing["strokes"]) == (3, 6)
    assert timing["record_s"] > 0 and timing["train_s"] > 0
    assert model.task_names == tuple(
        name for env in runner.FAMILY_ENVS["table"] for name in spec_for(env).stroke_names()
    )
    assert model.demonstrations is not None and len(model.demonstrations) == 6
    with pytest.raises(ValueError, match="family"):
        runner.timed_training("kitchen")


def test_cli_robot_writes_every_method_and_its_figure(model, tmp_path):
    path = tmp_path / "m.pt"
    model.save(path)
    out, figures = tmp_path / "out" / "r.json", tmp_path / "fig"
    argv = ["robot", "--env", "reach", "--method", "model", "straight-line", "--episodes", "2",
            "--seed", "3", "--model", str(path), "--json", str(out),
            "--render", str(figures)]  # fmt: skip
    assert main(argv) == 0
    result = json.loads(out.read_text())
    assert set(result["methods"]) == {"model", "straight-line"}
    for metrics in result["methods"].values():
        assert {"success_rate", "mean_steps", "final_error", "episodes", "method"} <= set(metrics)
        assert {"seed", "success", "steps", "final_error"} <= set(metrics["episodes"][0])
    assert (figures / "paths.png").stat().st_size > 0


def test_cli_robot_one_line_errors_write_nothing(tmp_path, capsys):
    digits = tmp_path / "digits.pt"
    CVAEDMP(ModelConfig(epochs=1, augment_per_demo=1)).fit(
        Dataset.builtin(digits=("1",), n_per_task=2), progress=False
    ).save(digits)
    out = tmp_path / "r.json"
    argv = ["robot", "--env", "push", "--episodes", "1", "--model", str(digits), "--json", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no strokes of task 'push'" in err
    assert not out.exists()
    assert set(ALL_METHODS) >= {"model", "scripted"}


def test_cli_robot_mt10_without_metaworld_names_the_extra(tmp_path, capsys, monkeypatch):
    import importlib

    real = importlib.import_module

    def missing(name, *args, **kwargs):
        if name.split(".")[0] == "metaworld":
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(importlib, "import_module", missing)
    out = tmp_path / "mt10.json"
    argv = ["robot", "--env", "mt10", "--tasks", "reach-v3", "--method", "scripted",
            "--episodes", "1", "--json", str(out)]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'cvae_dmp[metaworld]'" in err, err
    assert not out.exists()
