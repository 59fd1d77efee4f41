"""The paper's robot experiment: a model of handwritten digits reaches and pushes, with no
robot demonstration."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cvae_dmp.cli import main
from cvae_dmp.data import Dataset
from cvae_dmp.dynamics import DMPConfig
from cvae_dmp.model import CVAEDMP, ModelConfig
from cvae_dmp.robot.adapters import resolve
from cvae_dmp.robot.episodes import read_scenes
from cvae_dmp.robot.handwriting import PAPER_TASKS, VIA_TIMES, handwriting_plan
from cvae_dmp.robot.runner import HANDWRITING_METHODS, methods_of, run_methods
from cvae_dmp.robot.skills import scene_frame
from cvae_dmp.robot.teacher import Geometry


@pytest.fixture(scope="module")
def digits():
    """A small model of the paper's four digits."""
    data = Dataset.builtin(digits=("1", "2", "3", "7"), n_per_task=6)
    return CVAEDMP(ModelConfig(epochs=6, augment_per_demo=2)).fit(data, progress=False)


@pytest.fixture(scope="module")
def scenes():
    return {task: read_scenes(resolve(task)[0], task, 1000, range(3)) for task in PAPER_TASKS}


def test_a_reach_stroke_runs_from_the_hand_to_the_goal(digits, scenes) -> None:
    for scene in scenes["reach"]:
        plan, skill, chosen = handwriting_plan(digits, "reach", scene, "1")
        (stroke,) = plan.episode(0)
        assert chosen == "1" and stroke.shape == (digits.dmp.n_steps, 4)
        np.testing.assert_allclose(stroke[0, :3], scene["ee"], atol=1e-9)
        np.testing.assert_allclose(stroke[-1, :3], scene["goal"], atol=1e-6)
        assert np.all(stroke[:, 2] >= scene["goal"][2] - 1e-9)  # never below the goal
        np.testing.assert_allclose(skill.goal(0, scene, np.eye(3))[:3], scene["goal"])
        # re-timed: at the arm's speed all the way (chords of the path: no faster)
        steps = np.linalg.norm(np.diff(stroke[:, :3], axis=0), axis=1)
        per_tick = steps * (len(stroke) - 1) / skill.ticks[0]
        assert per_tick.max() <= 0.035 + 1e-9 and np.median(per_tick) == pytest.approx(0.035, 1e-3)


def test_the_chosen_reach_is_the_shortest_stroke(digits, scenes) -> None:
    scene = scenes["reach"][0]
    lengths = {}
    for name in digits.task_names:
        (stroke,) = handwriting_plan(digits, "reach", scene, name)[0].episode(0)
        lengths[name] = np.linalg.norm(np.diff(stroke[:, :2], axis=0), axis=1).sum()  # plane
    assert handwriting_plan(digits, "reach", scene)[2] == min(lengths, key=lengths.get)


def test_a_push_stroke_meets_the_cube_behind_it_along_its_line(digits, scenes) -> None:
    geometry = Geometry()
    scene = scenes["push"][0]
    plan, skill, _ = handwriting_plan(digits, "push", scene, "2")
    (stroke,) = plan.episode(0)
    cube, goal = scene["object"], scene["goal"]
    along = (goal[:2] - cube[:2]) / np.linalg.norm(goal[:2] - cube[:2])
    low = cube[2] + geometry.push_height
    behind = np.append(cube[:2] - (geometry.contact + geometry.standoff) * along, low)
    touch = np.append(cube[:2] - geometry.contact * along, low)
    end = np.append(goal[:2] - geometry.contact * along, low)
    for point in (behind, touch, end):  # the fine-tune's tolerance, and the resampling
        assert np.linalg.norm(stroke[:, :3] - point, axis=1).min() < 0.01
    np.testing.assert_allclose(stroke[-1, :3], end, atol=1e-3)
    first = np.argmin(np.linalg.norm(stroke[:, :3] - behind, axis=1))
    away = np.linalg.norm(stroke[:first, :2] - behind[:2], axis=1) > 0.01
    assert np.all(stroke[:first][away, 2] >= low + geometry.hover - 1e-9)  # lowered at the via
    assert np.all(stroke[first:, 2] <= low + 1e-9)
    assert skill.spec.follow and VIA_TIMES[0] < VIA_TIMES[1] < 1.0
    np.testing.assert_allclose(skill.goal(0, scene, scene_frame(scene, skill.spec))[:3], end)


def test_the_runner_plays_the_handwriting_methods_and_counts_the_digits(digits) -> None:
    results = run_methods("reach", list(HANDWRITING_METHODS), 3, 1000, digits, workers=1)
    assert results["handwriting"]["handwriting_tasks"] == {"1": 3}
    assert sum(results["handwriting-auto"]["handwriting_tasks"].values()) == 3
    assert results["handwriting"]["success_rate"] == 1.0  # a reach in the plane: every digit
    assert not set(HANDWRITING_METHODS) & set(methods_of("push"))  # not in --method all


def test_handwriting_bad_input_is_refused(digits, tmp_path, capsys) -> None:
    with pytest.raises(ValueError, match="reach and push"):
        run_methods("pick_place", ["handwriting"], 1, 1000, digits, workers=1)
    with pytest.raises(ValueError, match="run \\['model'\\] apart"):
        run_methods("push", ["handwriting", "model"], 1, 1000, digits, workers=1)
    paths = np.cumsum(np.random.default_rng(0).normal(0.0, 0.01, (2, 100, 4)), axis=1)
    robot = CVAEDMP(ModelConfig(epochs=1, augment_per_demo=1), DMPConfig(n_dims=4)).fit(
        Dataset(paths, np.zeros(2, dtype=np.int64), ("a",)), progress=False
    )
    with pytest.raises(ValueError, match="2-D strokes"):
        run_methods("push", ["handwriting"], 1, 1000, robot, workers=1)
    with pytest.raises(ValueError, match="not one of the model's"):
        handwriting_plan(digits, "push", {"ee": np.zeros(3)}, "9")
    model = tmp_path / "robot.pt"
    robot.save(model)
    out = tmp_path / "out.json"
    argv = ["robot", "--env", "push", "--method", "handwriting", "--model", str(model)]
    assert main([*argv, "--episodes", "1", "--json", str(out)]) == 2
    assert "2-D strokes" in capsys.readouterr().err and not out.exists()


def test_cli_robot_handwriting_writes_the_digits_it_played(digits, tmp_path) -> None:
    model, out = tmp_path / "digits.pt", tmp_path / "push.json"
    digits.save(model)
    argv = ["robot", "--env", "push", "--method", "handwriting", "--model", str(model)]
    assert main([*argv, "--episodes", "2", "--seed", "1000", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["method"] == "handwriting" and result["handwriting_tasks"] == {"2": 2}
