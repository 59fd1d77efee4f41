"""The per-trajectory context of a Dataset: validation, subsetting and the npz layout."""

from __future__ import annotations

import numpy as np
import pytest
from cvae_dmp.data import Dataset, load_npz_context


def _data(context=None) -> Dataset:
    trajectories = np.arange(3 * 4 * 2, dtype=float).reshape(3, 4, 2)
    return Dataset(trajectories, np.array([0, 1, 0]), ("a", "b"), context or {})


def test_context_is_a_read_only_float64_copy_and_empty_by_default():
    goal = np.array([[1, 2], [3, 4], [5, 6]])
    data = _data({"goal": goal})
    assert _data().context == {}
    assert data.context["goal"].dtype == np.float64
    goal[0, 0] = 9
    assert data.context["goal"][0, 0] == 1.0
    with pytest.raises(ValueError, match="read-only"):
        data.context["goal"][0, 0] = 2.0


@pytest.mark.parametrize(
    ("context", "message"),
    [
        ({"goal": np.zeros(3)}, r"shape \(B, k\) = \(3, k\), got shape \(3,\)"),
        ({"goal": np.zeros((2, 3))}, r"got shape \(2, 3\)"),
        ({"goal": np.array([[0.0], [np.nan], [1.0]])}, "NaN"),
        ({"": np.zeros((3, 1))}, "non-empty strings"),
        ([("goal", np.zeros((3, 1)))], "mapping"),
    ],
)
def test_context_rejects_bad_entries(context, message):
    with pytest.raises(ValueError, match=message):
        _data(context)


def test_subset_keeps_the_context_rows():
    data = _data({"steps": np.array([[10.0], [20.0], [30.0]])})
    np.testing.assert_array_equal(data.subset(["a"]).context["steps"], [[10.0], [30.0]])
    np.testing.assert_array_equal(
        data.subset(["b", "a"]).context["steps"], [[10.0], [20.0], [30.0]]
    )


def test_npz_round_trip_keeps_the_context(tmp_path):
    data = _data({"goal": np.ones((3, 3)), "steps": np.array([[1.0], [2.0], [3.0]])})
    path = tmp_path / "d.npz"
    data.to_npz(path)
    with np.load(path) as stored:
        assert sorted(stored.files) == [
            "context_goal",
            "context_steps",
            "labels",
            "task_names",
            "trajectories",
        ]
    loaded = Dataset.from_npz(path)
    assert loaded.context.keys() == data.context.keys()
    for name in data.context:
        np.testing.assert_array_equal(loaded.context[name], data.context[name])
    _data().to_npz(tmp_path / "plain.npz")
    assert load_npz_context(tmp_path / "plain.npz") == {}
