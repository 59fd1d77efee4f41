"""The baselines of the evaluation protocol: each method, and that all share the goals."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from cvae_dmp import CVAEDMP, Dataset, DMPConfig, via_point_distance
from cvae_dmp.data import UnknownTaskError
from cvae_dmp.evaluation import (
    BASELINES,
    evaluate,
    evaluate_baseline,
    make_baselines,
    protocol_cases,
    protocol_via_points,
)
from cvae_dmp.evaluation.baselines import (
    Baseline,
    PointsCVAEBaseline,
    ProMPBaseline,
    SingleDemoDMP,
)
from cvae_dmp.model import ModelConfig, Trajectories

TINY = ModelConfig(epochs=20, batch_size=64, augment_per_demo=4, finetune_steps=60)


@pytest.fixture(scope="module")
def data() -> Dataset:
    return Dataset.builtin(digits=("2", "7"), n_per_task=5)


@pytest.fixture(scope="module")
def case(data: Dataset):
    return protocol_cases(data.task_names, data, 6, seed=3)["2"]


def _check_fine_tune(baseline: Baseline, start, goals, tolerance: float) -> None:
    untuned = baseline.generate("2", start, goals)
    via = protocol_via_points(untuned.positions)
    before = via_point_distance(untuned.positions, via)
    tuned = baseline.finetune(untuned, via)
    after = via_point_distance(tuned, via)
    assert tuned.shape == untuned.positions.shape
    np.testing.assert_allclose(tuned[:, 0], start, atol=1e-6)
    assert before.min() > 0.05
    assert after.max() < tolerance


def test_single_demo_dmp_reproduces_its_demo_and_tunes(data: Dataset, case) -> None:
    baseline = SingleDemoDMP(config=replace(TINY, finetune_steps=200)).fit(data)
    demo = data.of_task("7")[0]
    again = baseline.generate("7", demo[None, 0], demo[None, -1]).positions[0]
    assert np.abs(again - demo).max() < 0.02
    other = baseline.generate("7", demo[None, 0], demo[None, -1], sample=True).positions[0]
    np.testing.assert_array_equal(other, again)
    _check_fine_tune(baseline, case.start, case.goals, 0.01)
    with pytest.raises(UnknownTaskError, match="unknown task '4'"):
        baseline.generate("4", case.start, case.goals)


def test_promp_hits_start_goal_and_via_point(data: Dataset, case) -> None:
    pytest.importorskip("movement_primitives")
    baseline = ProMPBaseline().fit(data)
    y = baseline.generate("2", case.start, case.goals).positions
    np.testing.assert_allclose(y[:, -1], case.goals, atol=1e-3)
    _check_fine_tune(baseline, case.start, case.goals, 1e-3)
    samples = baseline.generate("2", case.start[:2], case.goals[:2], sample=True).positions
    assert np.abs(samples[0] - y[0]).max() > 1e-3


def test_points_cvae_starts_where_asked_and_tunes(data: Dataset, case) -> None:
    baseline = PointsCVAEBaseline(TINY).fit(data)
    y = baseline.generate("2", case.start, case.goals).positions
    assert y.shape == (6, data.n_steps, 2)
    _check_fine_tune(baseline, case.start, case.goals, 0.05)


def test_unfitted_and_unknown_baselines() -> None:
    with pytest.raises(RuntimeError, match="not fitted"):
        SingleDemoDMP().generate("1", np.zeros((1, 2)), np.ones((1, 2)))
    with pytest.raises(ValueError, match="unknown baselines"):
        make_baselines(("points_cvae", "gmm"))
    baselines, notes = make_baselines(BASELINES, TINY, DMPConfig())
    assert [b.name for b in baselines] + [n.split()[0] for n in notes] == list(BASELINES)


class Recorder(Baseline):
    """A baseline that returns straight lines and records the goals it was given."""

    name = "recorder"
    note = "straight lines"

    def __init__(self) -> None:
        self.goals: dict[str, np.ndarray] = {}

    def fit(self, dataset: Dataset) -> Recorder:
        return self

    def generate(self, task, start, goal, sample=False) -> Trajectories:
        self.goals.setdefault(task, goal)
        s = np.linspace(0.0, 1.0, 100)[None, :, None]
        y = start[:, None] + s * (goal - start)[:, None]
        return Trajectories(y, np.zeros((len(y), 0)), (task,) * len(y), start, goal)

    def finetune(self, initial: Trajectories, via: np.ndarray) -> np.ndarray:
        return initial.positions


def test_baselines_get_the_protocol_goals_and_metrics() -> None:
    names = Dataset.builtin(digits=("1",), n_per_task=3)
    lines = Recorder()
    cases = protocol_cases(names.task_names, names, 5, seed=7)
    _, report = evaluate_baseline(lines, names, cases, DMPConfig())
    np.testing.assert_array_equal(lines.goals["1"], cases["1"].goals)
    np.testing.assert_allclose(cases["1"].start, np.tile([0.0, 1.0], (5, 1)))
    metrics = report["1"]
    assert metrics["end_error"] == pytest.approx(0.0, abs=1e-12)
    assert metrics["shape_error"] == 0.0
    assert metrics["via_error"] == pytest.approx(0.2 * np.sqrt(0.5), rel=0.05, abs=0.06)
    assert metrics["spread_ratio"] == pytest.approx(0.0, abs=1e-9)


def test_non_digit_tasks_start_at_their_mean(data: Dataset) -> None:
    renamed = Dataset(data.trajectories, data.labels, ("Sshape", "Angle"))
    cases = protocol_cases(renamed.task_names, renamed, 400, seed=0)
    demos = renamed.of_task("Angle")
    np.testing.assert_allclose(cases["Angle"].start[0], demos[:, 0].mean(0))
    assert np.abs(cases["Angle"].goals.mean(0) - demos[:, -1].mean(0)).max() < 0.05
    assert cases["Angle"].goals.std(0) == pytest.approx([0.3, 0.3], rel=0.15)
    with pytest.raises(ValueError, match="not a digit"):
        protocol_cases(("Angle",), None, 3, 0)


def test_evaluate_reports_baselines_on_the_same_tasks(data: Dataset) -> None:
    model = CVAEDMP(replace(TINY, epochs=3, finetune_steps=10))
    baselines, _ = make_baselines(("single_demo_dmp",), model.config)
    report = evaluate(model, data, n_goals=3, baselines=baselines)
    assert set(report["baselines"]) == {"single_demo_dmp"}
    assert set(report["baselines"]["single_demo_dmp"]) == {"2", "7"}
    assert report["baseline_train_s"]["single_demo_dmp"] >= 0
    with pytest.raises(ValueError, match="baselines need a Dataset"):
        evaluate(model, ["2"], n_goals=3, baselines=baselines)


def test_shape_distance_ignores_rotation_and_scale_not_mirroring() -> None:
    from cvae_dmp.evaluation.scaling import shape_distance

    two = Dataset.builtin(digits=("2",), n_per_task=1).trajectories[0]
    turn = 2.5 * np.array([[0.0, -1.0], [1.0, 0.0]])
    moved = np.stack((two @ turn.T + 3.0, two * [1.0, -1.0], two * [1.0, 0.3]))
    distance = shape_distance(two, moved)
    assert distance[0] < 1e-20
    assert distance[1] > 0.1 and distance[2] > 0.02
