"""Meta-World's fifty tasks behind the adapter, on the benchmark's protocol: read / action
round trip, the benchmark's variations, the experts through the recorder, and executor
episodes (two tasks, two episodes each)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cvae_dmp.cli import main
from cvae_dmp.data import Dataset
from cvae_dmp.dynamics import DMPConfig
from cvae_dmp.model import CVAEDMP, ModelConfig
from cvae_dmp.robot.adapters import (
    DIFFICULTY,
    ENTRIES,
    FEW_SHOT,
    GROUPS,
    MT10_TASKS,
    MT50_TASKS,
    environments,
    expand,
    resolve,
)
from cvae_dmp.robot.adapters.metaworld import MOCAP_STEP
from cvae_dmp.robot.demos import record_many
from cvae_dmp.robot.few_shot import few_shot_models, run_few_shot
from cvae_dmp.robot.outline import infer_specs
from cvae_dmp.robot.runner import DEMO_SEED, FAMILY_ENVS, run_group, run_methods
from cvae_dmp.robot.skills import split_strokes
from cvae_dmp.robot.tasks import spec_for

metaworld = pytest.importorskip(
    "metaworld", reason="Meta-World is not installed: pip install 'cvae_dmp[metaworld]'"
)

policies = pytest.importorskip("metaworld.policies")

TASKS = ("reach-v3", "push-v3")


def test_the_task_lists_are_the_benchmarks():
    assert tuple(metaworld.env_dict.MT50_V3) == MT50_TASKS
    assert tuple(metaworld.env_dict.MT10_V3) == MT10_TASKS
    assert sorted(t for names in DIFFICULTY.values() for t in names) == sorted(MT50_TASKS)
    assert [len(names) for names in DIFFICULTY.values()] == [28, 11, 6, 5]
    assert set(policies.ENV_POLICY_MAP) >= set(MT50_TASKS)
    for name, tasks in FEW_SHOT.items():
        listed = getattr(metaworld.env_dict, f"{name.upper()}_V3")
        assert {part: set(tasks[part]) for part in tasks} == {
            part: set(listed[part]) for part in ("train", "test")
        }


def test_mt50_names_groups_and_specs():
    assert FAMILY_ENVS["mt10"] == MT10_TASKS and FAMILY_ENVS["mt50"] == MT50_TASKS
    assert expand("mt10") == GROUPS["mt10"] == MT10_TASKS and expand("push") == ("push",)
    assert expand("mt50") == MT50_TASKS
    for task in MT50_TASKS:
        adapter, name = resolve(task)
        assert (adapter.family, name, adapter.max_steps(task)) == ("metaworld", task, 500)
    for task in MT10_TASKS:
        assert spec_for(task).task == task
    with pytest.raises(ValueError, match=r"window-close-v3.*got 'mt100'"):
        expand("mt100")
    with pytest.raises(ValueError, match="window-close-v3"):
        resolve("push-v3")[0].make("push-v2")


@pytest.mark.parametrize("task", TASKS)
def test_read_action_round_trip_and_the_benchmarks_variations(task):
    adapter, _ = resolve(task)
    benchmark = metaworld.MT1(task, seed=5)
    with environments(adapter, task) as environment:
        env = environment()
        obs, _ = adapter.reset(env, task, 5, 3)
        entries = adapter.read(obs)
        for key, size in {**ENTRIES, "object2": 3, "setpoint": 3}.items():
            assert entries[key].shape == (size,) and entries[key].dtype == np.float64
        np.testing.assert_array_equal(entries["ee"], obs[0:3])
        np.testing.assert_array_equal(entries["object"], obs[4:7])
        np.testing.assert_array_equal(entries["object2"], obs[11:14])
        np.testing.assert_array_equal(entries["goal"], obs[36:39])
        # the variation is the benchmark's: its 3rd train task, set through the public API
        reference = benchmark.train_classes[task]()
        reference.set_task(benchmark.train_tasks[3])
        reference.reset()
        np.testing.assert_allclose(entries["goal"], reference._target_pos, atol=1e-6)
        reference.close()
        assert environment() is env  # one environment serves a task's episodes
        move = np.array([0.5, -0.25, 1.0])
        action = adapter.action(entries, entries["setpoint"] + move * MOCAP_STEP, 1.0)
        np.testing.assert_allclose(action, [*move, 1.0], atol=1e-6)
        far = adapter.action(entries, entries["setpoint"] + np.array([1.0, -1.0, 0.0]), 0.0)
        np.testing.assert_array_equal(far, np.float32([1.0, -1.0, 0.0, -1.0]))
        assert adapter.action(entries, entries["ee"], 0.8)[3] == np.float32(0.6)  # an effort
        assert env.unwrapped.action_scale == MOCAP_STEP
        offset = env.unwrapped.data.mocap_pos[0] - entries["setpoint"]
        target, up, errors = entries["ee"] + [0.0, 0.0, 0.05], entries, []
        for tick in range(30):
            up = adapter.read(env.step(adapter.action(up, target, 0.0))[0])
            # the setpoint is MuJoCo's mocap, less its offset at the reset
            np.testing.assert_allclose(up["setpoint"] + offset, env.unwrapped.data.mocap_pos[0],
                                       atol=1e-6)  # fmt: skip
            if tick >= 4:  # 5 cm at 1 cm per tick
                np.testing.assert_allclose(up["setpoint"], target, atol=1e-6)
            errors.append(np.linalg.norm(up["ee"] - target))
        # the hand follows its setpoint without ringing about it
        assert max(errors[10:]) < 0.01 and errors[-1] < errors[10]
        again = adapter.read(adapter.reset(env, task, 5, 3)[0])
        other = adapter.read(adapter.reset(env, task, 5, 4)[0])
        with pytest.raises(ValueError, match="50 variations"):
            adapter.reset(env, task, 5, 50)
    np.testing.assert_array_equal(again["raw"], entries["raw"])  # the same episode start
    assert np.linalg.norm(other["goal"] - entries["goal"]) > 1e-3


def test_the_reset_observation_shows_the_scene_as_it_is():
    """window-close's handle reads 0.2 m off in Meta-World's own reset observation."""
    task = "window-close-v3"
    adapter, _ = resolve(task)
    benchmark = metaworld.MT1(task, seed=0)
    with environments(adapter, task) as environment:
        env = environment()
        scene = adapter.read(adapter.reset(env, task, 0, 0)[0])
        stale = env.unwrapped.reset()[0]  # the benchmark's reset, as set by adapter.reset
        settled = env.step(np.array([0.0, 0.0, 0.0, -1.0], dtype=np.float32))[0]
    assert benchmark.train_tasks  # built (cached) by the adapter too
    assert np.linalg.norm(stale[4:7] - settled[4:7]) > 0.1
    np.testing.assert_allclose(scene["object"], settled[4:7], atol=1e-3)


def test_the_reset_waits_for_the_scene_to_settle():
    """hammer's hammer is still dropping 2 cm after Meta-World's reset."""
    task = "hammer-v3"
    adapter, _ = resolve(task)
    hold = np.array([0.0, 0.0, 0.0, -1.0], dtype=np.float32)
    with environments(adapter, task) as environment:
        env = environment()
        scene = adapter.read(adapter.reset(env, task, 0, 0)[0])
        later = [adapter.read(env.step(hold)[0]) for _ in range(10)]
        env.unwrapped.reset()
        falling = adapter.read(env.step(hold)[0])  # one tick after the benchmark's reset
    for tick in later:
        np.testing.assert_allclose(tick["object"], scene["object"], atol=2e-3)
    assert np.linalg.norm(falling["object"] - scene["object"]) > 0.01


@pytest.fixture(scope="module")
def demos():
    """Two expert demonstrations of each of :data:`TASKS`, from the demo seeds."""
    return record_many(TASKS, 2, DEMO_SEED, n_steps=50)


def test_the_experts_are_recorded_with_their_grip(demos):
    assert demos.task_names == TASKS and demos.trajectories.shape == (4, 50, 4)
    grips = demos.trajectories[..., 3]
    assert np.all((grips >= 0.0) & (grips <= 1.0))
    np.testing.assert_array_equal(grips[demos.labels == 0], 0.5)  # reach: effort 0
    push = demos.labels == 1
    np.testing.assert_array_equal(grips[push, 0], 0.5)
    np.testing.assert_allclose(grips[push, -1], 0.8)  # push closes with effort 0.6
    assert np.all(demos.context["grip_changes"][push] < demos.context["object_moves"][push])
    assert np.all(demos.context["object_moves"][push] < 1.0)
    ends = demos.trajectories[:, -1, :3]
    np.testing.assert_array_less(np.linalg.norm(ends - demos.context["goal"], axis=1)[~push], 0.05)


@pytest.fixture(scope="module")
def model(demos):
    """A tiny CVAE-DMP on the strokes of :data:`TASKS` alone."""
    strokes = split_strokes(demos, infer_specs(demos))
    dmp = DMPConfig(n_dims=4, n_steps=strokes.n_steps, scaling="upright")
    return CVAEDMP(ModelConfig(epochs=2, augment_per_demo=1), dmp).fit(strokes, progress=False)


def test_executor_and_expert_episodes(model):
    for task in TASKS:
        results = run_methods(
            task, ["straight-line", "scripted"], 2, seed=0, model=model, workers=1
        )
        for method, result in results.items():
            assert [r["index"] for r in result["episodes"]] == [0, 1], method
            assert all(1 <= r["steps"] <= 500 for r in result["episodes"]), method
            assert np.isfinite(result["final_error"]), method
        assert results["scripted"]["success_rate"] == 1.0
    reach = run_methods("reach-v3", ["straight-line"], 2, seed=0, model=model, workers=2)
    assert reach["straight-line"]["success_rate"] == 1.0
    with pytest.raises(ValueError, match="50 variations"):
        run_methods("reach-v3", ["scripted"], 51, workers=1)


def test_cli_robot_mt10_reports_each_task_and_their_mean(model, tmp_path):
    path, out, figures = tmp_path / "m.pt", tmp_path / "mt10.json", tmp_path / "fig"
    model.save(path)
    argv = ["robot", "--env", "mt10", "--tasks", "push-v3", "reach-v3", "--method",
            "straight-line", "--episodes", "1", "--seed", "4", "--model", str(path),
            "--json", str(out), "--render", str(figures), "--workers", "1"]  # fmt: skip
    assert main(argv) == 0
    result = json.loads(out.read_text())
    assert (result["env"], result["method"]) == ("mt10", "straight-line")
    assert list(result["tasks"]) == list(TASKS)  # the group's order
    for task, metrics in result["tasks"].items():
        assert (metrics["env"], [e["index"] for e in metrics["episodes"]]) == (task, [0])
        assert (figures / task / "paths.png").stat().st_size > 0
        assert (figures / task / "straight-line.gif").stat().st_size > 0
    rates = [m["success_rate"] for m in result["tasks"].values()]
    steps = [m["mean_steps"] for m in result["tasks"].values()]
    assert result["success_rate"] == np.mean(rates) and result["mean_steps"] == np.mean(steps)
    assert result["groups"] == {
        "easy": {"success_rate": rates[0], "mean_steps": steps[0], "tasks": 1},
        "hard": {"success_rate": rates[1], "mean_steps": steps[1], "tasks": 1},
    }


def test_run_group_and_cli_reject_bad_tasks_before_any_episode(model, tmp_path, capsys):
    with pytest.raises(ValueError, match=r"\['push-v2'\] not in mt10.*window-close-v3"):
        run_group("mt10", ["scripted"], 1, tasks=["push-v2"])
    with pytest.raises(ValueError, match="no strokes of task 'door-open-v3'"):
        run_group("mt10", ["model"], 1, model=model, tasks=["reach-v3", "door-open-v3"])
    with pytest.raises(ValueError, match="difficulty"):
        run_group("mt50", ["scripted"], 1, difficulty="hardest")
    path, out = tmp_path / "m.pt", tmp_path / "r.json"
    model.save(path)
    for extra, named in (
        (["--env", "mt10", "--tasks", "push-v2"], "push-v2"),
        (["--env", "push-v3", "--tasks", "push-v3"], "--tasks"),
        (["--env", "mt10", "--tasks", "window-open-v3"], "window-open-v3"),
        (["--env", "mt50", "--group", "hardest"], "--group"),
        (["--env", "mt10", "--group", "hard"], "--group"),
        (["--env", "mt50", "--tasks", "push-v3", "--group", "easy"], "easy"),
        (["--env", "mt51"], "mt50"),
    ):
        argv = ["robot", *extra, "--episodes", "1", "--model", str(path), "--json", str(out)]
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and named in err, err
        assert not out.exists()
    # A malformed option exits through argparse, while parsing (also with 2).
    with pytest.raises(SystemExit) as exited:
        main(["robot", "--env", "mt50", "--workers", "0", "--json", str(out)])
    assert exited.value.code == 2
    assert "--workers: expected an integer in [1, " in capsys.readouterr().err
    assert not out.exists()


def test_held_out_tasks_are_added_from_a_few_demos(model, tmp_path):
    """ML10's held-out tasks from one demonstration each, added to a model of two of its
    train tasks: the train tasks generate as before, the held-out ones have their outlines,
    and the run reports them (and the train task asked for) on the benchmark's protocol."""
    stroke = model.demonstrations.task_names[0]
    ends = model.demonstrations.trajectories[model.demonstrations.labels == 0][:, [0, -1]]
    before = model.generate(stroke, ends[:, 0], ends[:, 1], sample=False).positions
    models, timing = few_shot_models("ml10", 1, model)
    extended = models["extended"]
    held_out = FEW_SHOT["ml10"]["test"]
    assert {name.split(":")[0] for name in extended.task_names} == set(TASKS + held_out)
    assert model.task_names != extended.task_names  # the given model is left as it was
    after = extended.generate(stroke, ends[:, 0], ends[:, 1], sample=False).positions
    np.testing.assert_allclose(after, before, atol=1e-6)
    assert timing["train_s"] == 0.0 and timing["add_s"] > 0.0
    path, out = tmp_path / "m.pt", tmp_path / "ml10.json"
    model.save(path)
    argv = ["robot", "--env", "ml10", "--shots", "1", "--tasks", "reach-v3", "--method",
            "scripted", "--episodes", "1", "--model", str(path), "--json", str(out),
            "--workers", "1"]  # fmt: skip
    assert main(argv) == 0
    result = json.loads(out.read_text())
    assert (result["env"], result["shots"]) == ("ml10", 1)
    assert list(result["tasks"]) == [t for t in MT50_TASKS if t in (*held_out, "reach-v3")]
    assert result["success_rate"] == 1.0  # the experts


def test_few_shot_runs_reject_bad_input_before_any_work(model, tmp_path, capsys):
    with pytest.raises(ValueError, match=r"\['push-v2'\] not in ml45"):
        run_few_shot("ml45", ["model"], 3, 1, model=model, tasks=["push-v2"])
    with pytest.raises(ValueError, match="shots"):
        run_few_shot("ml10", ["model"], 0, 1, model=model)
    with pytest.raises(ValueError, match="benchmark"):
        run_few_shot("ml20", ["model"], 1, 1, model=model)
    strokes = model.demonstrations
    renamed = [name.replace("reach-v3", "door-close-v3") for name in strokes.task_names]
    holding = Dataset(strokes.trajectories, strokes.labels, tuple(renamed), strokes.context)
    held = CVAEDMP(model.config, model.dmp).fit(holding, progress=False)
    with pytest.raises(ValueError, match="already holds strokes of held-out tasks"):
        few_shot_models("ml10", 1, held)
    path, out = tmp_path / "m.pt", tmp_path / "r.json"
    model.save(path)
    for extra, named in (
        (["--env", "ml10"], "--shots"),
        (["--env", "mt10", "--shots", "3"], "--shots"),
        (["--env", "ml10", "--shots", "1", "--context", "goal"], "--context"),
        (["--env", "ml45", "--shots", "1", "--tasks", "reach"], "reach"),
    ):
        argv = ["robot", *extra, "--episodes", "1", "--json", str(out)]
        if "--context" not in extra:
            argv += ["--model", str(path)]
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and named in err, err
        assert not out.exists()
    with pytest.raises(SystemExit):
        main(["robot", "--env", "ml10", "--shots", "51", "--json", str(out)])
    assert "--shots: expected an integer in [1, 50]" in capsys.readouterr().err
