"""Tests of the Dataset container and the built-in synthetic digits."""

from __future__ import annotations

import numpy as np
import pytest
from cvae_dmp.data import DIGITS, Dataset, UnknownTaskError, resample, synthetic_digits


def _mean_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mean over the L points of the distance between trajectories, shapes (..., L, d)."""
    return np.linalg.norm(a - b, axis=-1).mean(axis=-1)


@pytest.fixture(scope="module")
def builtin() -> Dataset:
    return Dataset.builtin()


def _small(n: int = 6, n_steps: int = 5) -> Dataset:
    rng = np.random.default_rng(1)
    return Dataset(rng.random((n, n_steps, 2)), np.arange(n) % 3, ("a", "b", "c"))


# ------------------------------------------------------------------ built-in digits


def test_builtin_shapes_types_and_labels(builtin: Dataset) -> None:
    assert builtin.trajectories.shape == (200, 100, 2)
    assert builtin.trajectories.dtype == np.float64
    assert builtin.labels.dtype == np.int64
    assert builtin.task_names == DIGITS == tuple("0123456789")
    assert (len(builtin), builtin.n_tasks, builtin.n_steps, builtin.n_dims) == (200, 10, 100, 2)
    assert np.array_equal(np.bincount(builtin.labels), np.full(10, 20))


def test_builtin_is_normalised_per_axis(builtin: Dataset) -> None:
    x = builtin.trajectories
    assert np.all(np.isfinite(x))
    assert x.min() >= 0.0 and x.max() <= 1.0
    np.testing.assert_allclose(x.min(axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(x.max(axis=1), 1.0, atol=1e-12)


def test_builtin_uniform_normalisation_keeps_aspect_ratio() -> None:
    raw = Dataset.builtin(("2", "8"), n_per_task=5, normalize=None).trajectories
    uniform = Dataset.builtin(("2", "8"), n_per_task=5, normalize="uniform").trajectories
    raw_extent = np.ptp(raw, axis=1)
    extent = np.ptp(uniform, axis=1)
    np.testing.assert_allclose(extent.max(axis=1), 1.0)
    np.testing.assert_allclose(extent[:, 0] / extent[:, 1], raw_extent[:, 0] / raw_extent[:, 1])
    np.testing.assert_allclose(uniform.min(axis=1) + uniform.max(axis=1), 1.0)


def test_builtin_same_seed_same_data_other_seed_other_data() -> None:
    first = Dataset.builtin(n_per_task=5, seed=3)
    again = Dataset.builtin(n_per_task=5, seed=3)
    other = Dataset.builtin(n_per_task=5, seed=4)
    assert np.array_equal(first.trajectories, again.trajectories)
    assert np.array_equal(first.labels, again.labels)
    assert _mean_distance(first.trajectories, other.trajectories).min() > 1e-3


def test_builtin_digit_does_not_depend_on_the_other_digits(builtin: Dataset) -> None:
    alone = Dataset.builtin(digits=("7", "3"))
    assert alone.task_names == ("7", "3")
    assert np.array_equal(alone.of_task("7"), builtin.of_task("7"))
    assert np.array_equal(alone.of_task("3"), builtin.of_task("3"))


def test_builtin_sizes_follow_arguments() -> None:
    data = Dataset.builtin(digits=("1", "2"), n_per_task=25, n_steps=37)
    assert data.trajectories.shape == (50, 37, 2)
    assert np.array_equal(data.labels, np.repeat([0, 1], 25))


def test_builtin_is_smooth_and_starts_and_ends_at_rest(builtin: Dataset) -> None:
    step = np.linalg.norm(np.diff(builtin.trajectories, axis=1), axis=2)
    mean_step = step.mean(axis=1)
    # No jumps: a minimum-jerk profile peaks at 1.875 x its mean speed.
    assert np.all(step.max(axis=1) < 4.5 * mean_step)
    # No kinks at speed: the change of velocity per step stays below about a step.
    second = np.linalg.norm(np.diff(builtin.trajectories, 2, axis=1), axis=2)
    assert np.all(second.max(axis=1) < 2.0 * mean_step)
    assert np.all(step[:, 0] < 0.25 * mean_step)
    assert np.all(step[:, -1] < 0.25 * mean_step)


def test_builtin_speed_varies_along_each_trajectory(builtin: Dataset) -> None:
    step = np.linalg.norm(np.diff(builtin.trajectories, axis=1), axis=2)
    variation = step.std(axis=1) / step.mean(axis=1)
    assert variation.min() > 0.3


def test_builtin_demonstrations_of_a_digit_are_distinct() -> None:
    for normalize, threshold in (("per_axis", 1e-3), (None, 1e-2)):
        data = Dataset.builtin(normalize=normalize)
        for name in data.task_names:
            demos = data.of_task(name)
            pairwise = _mean_distance(demos[:, None], demos[None])
            np.fill_diagonal(pairwise, np.inf)
            assert pairwise.min() > threshold, (name, normalize)


def test_builtin_shapes_vary_beyond_an_affine_map() -> None:
    """Samples of a digit are not just slanted / stretched copies of one another."""
    data = Dataset.builtin(n_per_task=8, normalize=None)
    residuals = []
    for name in data.task_names:
        paths = np.stack([resample(path, 100) for path in data.of_task(name)])
        design = np.concatenate((paths, np.ones((*paths.shape[:2], 1))), axis=2)
        pair_residuals = []
        for i in range(len(paths)):
            for j in range(i + 1, len(paths)):
                affine, *_ = np.linalg.lstsq(design[i], paths[j], rcond=None)
                error = design[i] @ affine - paths[j]
                pair_residuals.append(np.sqrt(np.mean(np.sum(error**2, axis=1))))
        residuals.append(np.median(pair_residuals))
    assert min(residuals) > 0.01
    assert np.mean(residuals) > 0.035


def test_builtin_digits_differ_more_than_samples_of_one_digit(builtin: Dataset) -> None:
    means = np.stack([builtin.of_task(name).mean(axis=0) for name in builtin.task_names])
    spread = np.array(
        [_mean_distance(builtin.of_task(name), means[k]).mean() for k, name in enumerate(DIGITS)]
    )
    between = _mean_distance(means[:, None], means[None])
    for a in range(10):
        for b in range(a + 1, 10):
            assert between[a, b] > max(spread[a], spread[b]), (DIGITS[a], DIGITS[b])
    nearest = _mean_distance(builtin.trajectories[:, None], means[None]).argmin(axis=1)
    assert np.mean(nearest == builtin.labels) >= 0.95


# Where each digit's stroke starts and ends in the normalised box: (x range, y range).
_ENDS = {
    "0": (((0.4, 1.0), (0.8, 1.0)), ((0.3, 0.8), (0.75, 1.0))),
    "1": (((0.0, 1.0), (0.7, 1.0)), ((0.0, 0.1), (0.0, 0.1))),
    "2": (((0.0, 0.4), (0.5, 0.9)), ((0.7, 1.0), (0.0, 0.2))),
    "3": (((0.0, 0.4), (0.7, 1.0)), ((0.0, 0.2), (0.0, 0.35))),
    "4": (((0.0, 0.45), (0.8, 1.0)), ((0.4, 1.0), (0.0, 0.1))),
    "5": (((0.75, 1.0), (0.8, 1.0)), ((0.0, 0.2), (0.0, 0.3))),
    "6": (((0.5, 1.0), (0.9, 1.0)), ((0.0, 0.3), (0.15, 0.5))),
    "7": (((0.0, 0.25), (0.75, 1.0)), ((0.0, 0.7), (0.0, 0.1))),
    "8": (((0.7, 1.0), (0.75, 1.0)), ((0.7, 1.0), (0.7, 1.0))),
    "9": (((0.7, 1.0), (0.75, 1.0)), ((0.25, 1.0), (0.0, 0.1))),
}


@pytest.mark.parametrize("digit", DIGITS)
def test_builtin_digit_is_written_upright_from_its_usual_start(
    builtin: Dataset, digit: str
) -> None:
    demos = builtin.of_task(digit)
    for point, box in ((demos[:, 0], _ENDS[digit][0]), (demos[:, -1], _ENDS[digit][1])):
        (x_low, x_high), (y_low, y_high) = box
        assert np.all((point[:, 0] >= x_low) & (point[:, 0] <= x_high)), point
        assert np.all((point[:, 1] >= y_low) & (point[:, 1] <= y_high)), point


def test_builtin_rejects_unknown_repeated_or_no_digits() -> None:
    with pytest.raises(ValueError, match=r"unknown digits \['x'\]"):
        Dataset.builtin(digits=("1", "x"))
    with pytest.raises(ValueError, match="must not repeat"):
        Dataset.builtin(digits=("1", "1"))
    with pytest.raises(ValueError, match="unknown digits"):
        Dataset.builtin(digits=())
    with pytest.raises(ValueError, match="n_per_task"):
        Dataset.builtin(n_per_task=0)
    with pytest.raises(ValueError, match="n_steps"):
        Dataset.builtin(n_steps=1)


def test_synthetic_digits_are_in_the_unit_square_before_normalisation() -> None:
    trajectories, labels = synthetic_digits(n_per_task=10, n_steps=50, seed=2)
    assert trajectories.shape == (100, 50, 2)
    assert np.array_equal(labels, np.repeat(np.arange(10), 10))
    assert trajectories.min() > -0.4 and trajectories.max() < 1.4


# ------------------------------------------------------------------ Dataset


def test_dataset_copies_and_freezes_its_arrays() -> None:
    source = np.zeros((2, 3, 2))
    source[:, :, 0] = np.arange(3)
    data = Dataset(source, np.array([0, 1], dtype=np.int32), ["a", "b"])
    source[0, 0, 0] = 99.0
    assert data.trajectories[0, 0, 0] == 0.0
    assert data.labels.dtype == np.int64
    assert data.task_names == ("a", "b")
    with pytest.raises(ValueError, match="read-only"):
        data.trajectories[0, 0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        data.labels[0] = 1
    with pytest.raises(AttributeError):
        data.labels = np.array([1, 0])  # type: ignore[misc]


@pytest.mark.parametrize(
    ("trajectories", "labels", "names", "message"),
    [
        (np.zeros((3, 2)), [0, 0, 0], ("a",), r"shape \(B, L, d\), got shape \(3, 2\)"),
        (np.zeros((0, 5, 2)), np.zeros(0, dtype=int), ("a",), r"empty \(B = 0\)"),
        (np.zeros((2, 1, 2)), [0, 0], ("a",), r"L >= 2 steps, got L = 1"),
        (np.zeros((2, 5, 0)), [0, 0], ("a",), r"d >= 1"),
        (np.full((2, 5, 2), np.nan), [0, 0], ("a",), "20 NaN or infinite values"),
        (np.zeros((2, 5, 2)), [0.0, 1.0], ("a", "b"), "labels: must be integers"),
        (np.zeros((2, 5, 2)), [0, 0, 0], ("a",), r"shape \(B,\) = \(2,\), got shape \(3,\)"),
        (np.zeros((2, 5, 2)), [0, 2], ("a", "b"), "label 2 at position 1 is out of range"),
        (np.zeros((2, 5, 2)), [-1, 0], ("a", "b"), "label -1 at position 0"),
        (np.zeros((2, 5, 2)), [0, 0], (), "task_names is empty"),
        (np.zeros((2, 5, 2)), [0, 0], ("a", "a"), "must be distinct"),
        (np.zeros((2, 5, 2)), [0, 0], ("a", ""), "non-empty strings"),
        (np.zeros((2, 5, 2)), [0, 0], ("a", 1), "non-empty strings"),
        (np.zeros((2, 5, 2)), [0, 0], "ab", "not the str 'ab'"),
    ],
)
def test_dataset_rejects_bad_fields(trajectories, labels, names, message) -> None:
    with pytest.raises(ValueError, match=message):
        Dataset(trajectories, np.asarray(labels), names)


def test_dataset_reports_where_the_first_non_finite_value_is() -> None:
    trajectories = np.zeros((3, 4, 2))
    trajectories[2, 1, 0] = np.inf
    with pytest.raises(
        ValueError, match="1 NaN or infinite values, the first in trajectory 2 at step 1"
    ):
        Dataset(trajectories, np.zeros(3, dtype=int), ("a",))


def test_dataset_queries() -> None:
    data = _small()
    assert (len(data), data.n_tasks, data.n_steps, data.n_dims) == (6, 3, 5, 2)
    assert data.task_index("c") == 2
    assert data.of_task("b").shape == (2, 5, 2)
    assert np.array_equal(data.of_task("b"), data.trajectories[[1, 4]])
    assert repr(data) == "Dataset(B=6, L=5, d=2, task_names=('a', 'b', 'c'))"


def test_unknown_task_is_a_key_error_and_a_value_error_listing_known_tasks() -> None:
    data = _small()
    for error in (KeyError, ValueError, UnknownTaskError):
        with pytest.raises(error, match=r"unknown task 'z'; known tasks: \['a', 'b', 'c'\]"):
            data.task_index("z")
    with pytest.raises(KeyError):
        data.of_task("z")


def test_task_without_trajectories_is_allowed_and_empty() -> None:
    data = Dataset(np.zeros((2, 3, 1)), np.array([0, 0]), ("a", "b"))
    assert data.of_task("b").shape == (0, 3, 1)


def test_subset_keeps_order_and_relabels() -> None:
    data = _small()
    part = data.subset(["c", "a"])
    assert part.task_names == ("c", "a")
    assert len(part) == 4
    assert np.array_equal(part.labels, [1, 0, 1, 0])
    assert np.array_equal(part.trajectories, data.trajectories[[0, 2, 3, 5]])
    for name in part.task_names:
        assert np.array_equal(part.of_task(name), data.of_task(name))


def test_subset_rejects_bad_requests() -> None:
    data = Dataset(np.zeros((2, 3, 1)), np.array([0, 0]), ("a", "b"))
    with pytest.raises(UnknownTaskError, match="known tasks"):
        data.subset(["a", "z"])
    with pytest.raises(ValueError, match="non-empty and distinct"):
        data.subset([])
    with pytest.raises(ValueError, match="non-empty and distinct"):
        data.subset(["a", "a"])
    with pytest.raises(ValueError, match=r"e.g. \['a'\], not a str"):
        data.subset("a")
    with pytest.raises(ValueError, match=r"tasks \['b'\] have no trajectories"):
        data.subset(["b"])
