"""Meta-World's MT10 behind the adapter: read / action round trip, seeded variations, the
experts through the recorder, and executor episodes (two tasks, two episodes each)."""

from __future__ import annotations

import numpy as np
import pytest
from cvae_dmp.dynamics import DMPConfig
from cvae_dmp.model import CVAEDMP, ModelConfig
from cvae_dmp.robot.adapters import ENTRIES, GROUPS, MT10_TASKS, expand, resolve
from cvae_dmp.robot.adapters.metaworld import GAIN
from cvae_dmp.robot.demos import record_many
from cvae_dmp.robot.runner import DEMO_SEED, FAMILY_ENVS, run_methods
from cvae_dmp.robot.skills import split_strokes
from cvae_dmp.robot.tasks import spec_for

pytest.importorskip(
    "metaworld", reason="Meta-World is not installed: pip install 'cvae_dmp[metaworld]'"
)

TASKS = ("reach-v3", "push-v3")


def test_mt10_names_groups_and_specs():
    assert len(MT10_TASKS) == 10 and FAMILY_ENVS["metaworld"] == MT10_TASKS
    assert expand("mt10") == GROUPS["mt10"] == MT10_TASKS and expand("push") == ("push",)
    for task in MT10_TASKS:
        adapter, name = resolve(task)
        assert (adapter.family, name, adapter.max_steps(task)) == ("metaworld", task, 500)
        assert spec_for(task).task == task
    with pytest.raises(ValueError, match=r"window-close-v3.*got 'mt50'"):
        expand("mt50")
    with pytest.raises(ValueError, match="window-close-v3"):
        resolve("push-v2")[0].make("push-v2")


@pytest.mark.parametrize("task", TASKS)
def test_read_action_round_trip_and_seeded_variations(task):
    adapter, _ = resolve(task)
    env = adapter.make(task)
    try:
        obs, _ = env.reset(seed=7)
        entries = adapter.read(obs)
        for key, size in ENTRIES.items():
            assert entries[key].shape == (size,) and entries[key].dtype == np.float64
        np.testing.assert_array_equal(entries["ee"], obs[0:3])
        np.testing.assert_array_equal(entries["object"], obs[4:7])
        np.testing.assert_array_equal(entries["goal"], obs[36:39])
        np.testing.assert_allclose(entries["goal"], env.unwrapped._target_pos, atol=1e-6)
        move = np.array([0.5, -0.25, 1.0])
        action = adapter.action(entries, entries["ee"] + move / GAIN, 1.0)
        np.testing.assert_allclose(action, [*move, 1.0], atol=1e-6)
        far = adapter.action(entries, entries["ee"] + np.array([1.0, -1.0, 0.0]), 0.0)
        np.testing.assert_array_equal(far, np.float32([1.0, -1.0, 0.0, -1.0]))
        target, up, errors = entries["ee"] + [0.0, 0.0, 0.05], entries, []
        for _ in range(30):
            up = adapter.read(env.step(adapter.action(up, target, 0.0))[0])
            errors.append(np.linalg.norm(up["ee"] - target))
        # the hand reaches the target, then rings about it (the mocap lags at gain 50)
        assert min(errors[:10]) < 0.01 and max(errors[10:]) < 0.025
        again = env.reset(seed=7)[0]
        other = env.reset(seed=8)[0]
    finally:
        env.close()
    np.testing.assert_array_equal(again[36:39], obs[36:39])
    assert np.linalg.norm(other[36:39] - obs[36:39]) > 1e-3


@pytest.fixture(scope="module")
def demos():
    """Two expert demonstrations of each of :data:`TASKS`, from the demo seeds."""
    return record_many(TASKS, 2, DEMO_SEED, n_steps=50)


def test_the_experts_are_recorded_with_their_grip(demos):
    assert demos.task_names == TASKS and demos.trajectories.shape == (4, 50, 4)
    grips = demos.trajectories[..., 3]
    assert np.all((grips >= 0.0) & (grips <= 1.0))
    np.testing.assert_array_equal(grips[demos.labels == 0], 0.0)  # reach: effort 0
    push = demos.labels == 1
    np.testing.assert_array_equal(grips[push, 0], 0.0)
    np.testing.assert_array_equal(grips[push, -1], 1.0)  # push closes with effort 0.6
    assert np.all(demos.context["grip_changes"][push] < demos.context["object_moves"][push])
    assert np.all(demos.context["object_moves"][push] < 1.0)
    ends = demos.trajectories[:, -1, :3]
    np.testing.assert_array_less(np.linalg.norm(ends - demos.context["goal"], axis=1)[~push], 0.05)


def test_executor_and_expert_episodes(demos):
    strokes = split_strokes(demos)
    dmp = DMPConfig(n_dims=4, n_steps=strokes.n_steps, scaling="upright")
    model = CVAEDMP(ModelConfig(epochs=2, augment_per_demo=1), dmp).fit(strokes, progress=False)
    for task in TASKS:
        results = run_methods(task, ["straight-line", "scripted"], 2, seed=0, model=model)
        for method, result in results.items():
            assert [r["seed"] for r in result["episodes"]] == [0, 1], method
            assert all(1 <= r["steps"] <= 500 for r in result["episodes"]), method
            assert np.isfinite(result["final_error"]), method
        assert results["scripted"]["success_rate"] == 1.0
    reach = run_methods("reach-v3", ["straight-line"], 2, seed=0, model=model)["straight-line"]
    assert reach["success_rate"] == 1.0
