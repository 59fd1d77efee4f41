"""Environment adapters, reset independence, the scripted teacher and the demo recorder."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from cvae_dmp.cli import load_dataset, main
from cvae_dmp.robot.adapters import ENTRIES, ENV_NAMES, MT50_TASKS, displacement, resolve
from cvae_dmp.robot.demos import record, record_many, run_episode
from cvae_dmp.robot.envs import ACTION_SCALE, CUBE_MASS, ENV_IDS, MAX_STEPS, WALL_HALF
from cvae_dmp.robot.outline import infer_specs
from cvae_dmp.robot.skills import split_strokes
from cvae_dmp.robot.teacher import teacher_policy

pytest.importorskip("panda_gym")

#: Seeds of the tests: neither the tuning seeds (>= 10000), nor the reported (0-99), nor
#: the demo seeds (100000+).
SEEDS = (20000, 20001)
#: The env names of our scenes and panda-gym's (Meta-World's: tests/test_robot_metaworld.py).
PYBULLET_ENVS = (
    "reach",
    "push",
    "pick_place",
    "pick_place_wall",
    "reach_obstacle",
    "pick_place_obstacle",
    "pick_place_rotate",
    "panda-reach",
    "panda-push",
    "panda-pick-place",
    "panda-pick-place-obstacle",
)


def _ee(env: gymnasium.Env) -> np.ndarray:
    """The end effector read from the simulation itself (ours or panda-gym's)."""
    base = env.unwrapped
    if hasattr(base, "ee_position"):
        return base.ee_position()
    return np.asarray(base.robot.get_ee_position())


def test_resolve_names_families_and_rejects_unknown():
    assert (*PYBULLET_ENVS, *MT50_TASKS) == ENV_NAMES
    for name in PYBULLET_ENVS:
        adapter, task = resolve(name)
        panda = name.startswith("panda")
        ours = tuple(n for n in PYBULLET_ENVS if not n.startswith("panda"))
        assert adapter.tasks() == ((*ours[:3], "pick_place_obstacle") if panda else ours)
        assert task in adapter.tasks()
        assert adapter.family == ("panda" if panda else "table")
        assert adapter.max_steps(task) == 50
    with pytest.raises(ValueError, match=r"panda-pick-place.*got 'pick-place'"):
        resolve("pick-place")


@pytest.mark.parametrize("name", ["pick_place", "panda-pick-place", "push", "panda-reach"])
def test_read_and_action_round_trip(name):
    adapter, task = resolve(name)
    env = adapter.make(task)
    try:
        obs, _ = env.reset(seed=SEEDS[0])
        entries = adapter.read(obs)
        for key, size in ENTRIES.items():
            assert entries[key].shape == (size,) and entries[key].dtype == np.float64
        np.testing.assert_allclose(entries["ee"], _ee(env), atol=1e-6)
        np.testing.assert_array_equal(entries["goal"], obs["desired_goal"])
        if name == "panda-reach":
            np.testing.assert_array_equal(entries["object"], entries["goal"])
        else:
            np.testing.assert_allclose(entries["object"], obs["achieved_goal"], atol=1e-6)
        move = np.array([0.02, -0.01, 0.015])
        action = adapter.action(entries, entries["ee"] + move, 1.0)
        assert action.shape == env.action_space.shape
        np.testing.assert_allclose(action[:3], move / 0.05, rtol=1e-6)
        if action.shape == (4,):
            assert action[3] == -1.0 and adapter.action(entries, entries["ee"], 0.0)[3] == 1.0
            assert adapter.action(entries, entries["ee"], 0.6)[3] == -1.0  # closed above 1/2
            assert adapter.action(entries, entries["ee"], 0.4)[3] == 1.0
        before = np.linalg.norm(move)
        for _ in range(3):
            obs, *_ = env.step(adapter.action(entries, entries["ee"] + move, 1.0))
            move = entries["ee"] + move - adapter.read(obs)["ee"]
            entries = adapter.read(obs)
        assert np.linalg.norm(move) < 0.2 * before
        if name.endswith("pick_place") or name.endswith("pick-place"):
            assert entries["gripper"][0] < 0.05  # closed on nothing
    finally:
        env.close()


def test_long_moves_keep_their_direction_and_table_scale_matches():
    assert ACTION_SCALE == resolve("push")[0].SCALE
    step = displacement(np.array([1.0, 0.0, 1.0]), np.zeros(3), ACTION_SCALE)
    np.testing.assert_allclose(step, np.array([1.0, 0.0, 1.0]) / np.sqrt(2))


def test_our_envs_match_panda_gym_physics():
    ours = resolve("push")[0].make("push").unwrapped
    theirs = resolve("panda-push")[0].make("push").unwrapped
    try:
        sim = theirs.sim.physics_client
        cube = sim.getDynamicsInfo(theirs.sim._bodies_idx["object"], -1)
        table = sim.getDynamicsInfo(theirs.sim._bodies_idx["table"], -1)
        assert CUBE_MASS == cube[0] == ours.sim.getDynamicsInfo(ours.cube, -1)[0]
        assert ours.sim.getDynamicsInfo(ours.cube, -1)[1] == cube[1]
        assert ours.sim.getDynamicsInfo(ours.table, -1)[1] == table[1]
        assert all(limit == MAX_STEPS == 50 for _, _, limit in ENV_IDS.values())
    finally:
        ours.close()
        theirs.close()


def test_pick_place_goals_lie_on_the_table_or_in_the_air():
    env = gymnasium.make("cvae_dmp/PickPlace-v0")
    heights = np.array([env.reset(seed=s)[0]["desired_goal"][2] for s in range(40)])
    env.close()
    on_table = np.isclose(heights, 0.02)
    assert 0 < on_table.sum() < 40
    assert np.all((heights[~on_table] > 0.02) & (heights[~on_table] <= 0.22))


def _dragging():
    """The teacher's grasp, then the cube dragged over the table straight to the goal."""
    teacher, closed = teacher_policy("pick_place"), 0

    def policy(entries):
        nonlocal closed
        target, grip = teacher(entries)
        closed = closed + 1 if grip > 0.5 or closed > 2 else 0
        return (entries["goal"].copy(), 1.0) if closed > 2 else (target, grip)

    return policy


def test_the_wall_stands_between_the_cube_and_the_goal_and_stops_a_dragged_cube():
    adapter, task = resolve("pick_place_wall")
    sides = []
    for seed in (*SEEDS, *range(20002, 20010)):
        env = adapter.make(task)
        try:
            entries = adapter.read(env.reset(seed=seed)[0])
            cube, goal = entries["object"], entries["goal"]
            sides.append(np.sign(cube[1]))
            assert np.sign(cube[1]) == -np.sign(goal[1]) and goal[2] == cube[2]
            assert min(abs(cube[1]), abs(goal[1])) >= env.unwrapped.CLEARANCE
            if seed not in SEEDS:
                continue
            dragged, _, low = run_episode(adapter, task, env, _dragging(), seed)
            stopped = adapter.read(env.unwrapped._obs())["object"]
            high = run_episode(adapter, task, env, teacher_policy(task), seed)[2]
        finally:
            env.close()
        assert (low, high) == (False, True), f"seed {seed}"
        assert len(dragged) == MAX_STEPS + 1
        assert np.sign(stopped[1]) == np.sign(cube[1])  # still on the cube's side of the wall
        assert stopped[2] < 2 * WALL_HALF[2]  # below its top
    assert set(sides) == {-1.0, 1.0}


@pytest.mark.parametrize("name", ["push", "pick_place", "pick_place_wall"])
def test_an_episode_does_not_depend_on_the_episodes_before(name):
    adapter, task = resolve(name)
    alone_env, env = adapter.make(task), adapter.make(task)
    try:
        alone = run_episode(adapter, task, alone_env, teacher_policy(task), SEEDS[0])[0]
        for seed in SEEDS[1:]:
            run_episode(adapter, task, env, teacher_policy(task), seed)
        after = run_episode(adapter, task, env, teacher_policy(task), SEEDS[0])[0]
    finally:
        alone_env.close()
        env.close()
    np.testing.assert_array_equal(after, alone)


@pytest.mark.parametrize("name", PYBULLET_ENVS)
def test_the_teacher_succeeds(name):
    adapter, task = resolve(name)
    for seed in SEEDS:
        env = adapter.make(task)
        try:
            path, context, success = run_episode(adapter, task, env, teacher_policy(task), seed)
        finally:
            env.close()
        assert success, f"{name} seed {seed}"
        dims = 5 if adapter.turns(task) else 4  # pose paths end with the hand's heading
        assert path.shape == (context["steps"][0] + 1, dims) and len(path) <= MAX_STEPS + 1


def test_teacher_rejects_unknown_task():
    with pytest.raises(ValueError, match="pick_place"):
        teacher_policy("stack")


def test_record_shapes_context_and_npz_round_trip(tmp_path, capsys):
    data = record_many(["reach", "pick_place"], 2, seed=5000, n_steps=30)
    assert data.trajectories.shape == (4, 30, 4)
    assert data.task_names == ("reach", "pick_place")
    np.testing.assert_array_equal(data.labels, [0, 0, 1, 1])
    assert {name: v.shape for name, v in data.context.items()} == {
        "object": (4, 3),
        "goal": (4, 3),
        "object_moves": (4, 1),
        "grip_changes": (4, 1),
        "steps": (4, 1),
    }
    moves, grips = data.context["object_moves"][:, 0], data.context["grip_changes"][:, 0]
    np.testing.assert_array_equal(grips[:2], 1.0)  # reach never closes the gripper
    assert ((grips[2:] > 0) & (grips[2:] < moves[2:]) & (moves[2:] < 1)).all()
    adapter, task = resolve("pick_place")
    env = adapter.make(task)
    reset = adapter.read(env.reset(seed=5001)[0])
    env.close()
    np.testing.assert_allclose(data.trajectories[3, 0, :3], reset["ee"])
    np.testing.assert_allclose(data.context["object"][3], reset["object"])
    np.testing.assert_allclose(data.context["goal"][3], reset["goal"])
    grip = data.trajectories[..., 3]
    assert np.all((grip >= 0.0) & (grip <= 1.0))
    assert np.all(grip[:2] == 0.0)  # reach never closes
    assert np.all(grip[2:, 0] == 0.0) and np.all(grip[2:, -1] == 1.0)  # open, then holding

    out = tmp_path / "demos.npz"
    assert main(["demos", "--env", "reach", "--env", "pick_place", "--per-task", "2",
                 "--seed", "5000", "--steps", "30", "--out", str(out)]) == 0  # fmt: skip
    specs = infer_specs(data)
    printed = capsys.readouterr().out
    assert "outlines found in them:" in printed
    assert f"  pick_place: {specs['pick_place'].describe()}" in printed.splitlines()
    loaded = load_dataset(str(out), "npz", None)
    strokes = split_strokes(data, specs)
    np.testing.assert_array_equal(loaded.trajectories, strokes.trajectories)
    assert loaded.task_names == strokes.task_names
    for name, values in strokes.context.items():
        np.testing.assert_array_equal(loaded.context[name], values)
        assert loaded.subset(["pick_place:0"]).context[name].shape[0] == 2


def _idle(task: str):
    """A policy that holds the end effector where it is."""
    return lambda entries: (entries["ee"], 0.0)


def test_record_skips_failures_and_raises_when_none_succeed():
    calls = iter(range(100))

    def every_other(task: str):
        return teacher_policy(task) if next(calls) % 2 else _idle(task)

    with pytest.warns(UserWarning, match="skipped 1 failed episodes"):
        data = record("reach", 1, seed=5000, n_steps=10, policy=every_other)
    assert len(data) == 1
    with pytest.raises(ValueError, match="no successful episode"):
        record("panda-reach", 1, seed=5000, n_steps=10, policy=_idle)


def test_demos_cli_one_line_errors_write_nothing(tmp_path, capsys):
    out = tmp_path / "demos.npz"
    assert main(["demos", "--env", "bogus", "--out", str(out)]) == 2
    assert main(["demos", "--env", "push", "--env", "panda-push", "--out", str(out)]) == 2
    assert main(["demos", "--env", "push", "--out", str(tmp_path / "demos.csv")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 3 and "bogus" in lines[0] and "repeat a task" in lines[1]
    # A malformed option exits through argparse, while parsing (also with 2).
    with pytest.raises(SystemExit) as exited:
        main(["demos", "--env", "push", "--linger", "-1", "--out", str(out)])
    assert exited.value.code == 2
    assert "--linger: expected an integer in [0, " in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_recording_in_worker_processes_gives_the_serial_data():
    serial = record_many(["reach", "pick_place"], 2, seed=5000, n_steps=30)
    spread = record_many(["reach", "pick_place"], 2, seed=5000, n_steps=30, workers=2)
    np.testing.assert_array_equal(spread.trajectories, serial.trajectories)
    np.testing.assert_array_equal(spread.labels, serial.labels)
    assert spread.task_names == serial.task_names
    assert spread.context.keys() == serial.context.keys()
    for name, values in serial.context.items():
        np.testing.assert_array_equal(spread.context[name], values)
