"""Tests of resampling, smoothing and unit-box normalisation."""

from __future__ import annotations

import numpy as np
import pytest
from cvae_dmp.data import normalize_unit_box, resample, smooth


def test_resample_by_arclength_spaces_points_equally_along_the_polyline() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    out = resample(path, 4)
    np.testing.assert_allclose(out, [[0, 0], [1, 0], [1, 1], [1, 2]])


def test_resample_by_arclength_of_a_curve_has_equal_steps() -> None:
    angle = np.linspace(0.0, np.pi, 50) ** 2 / np.pi  # unevenly sampled half circle
    path = np.column_stack((np.cos(angle), np.sin(angle)))
    out = resample(path, 30)
    step = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert out.shape == (30, 2)
    np.testing.assert_allclose(step, step.mean(), rtol=2e-3)
    np.testing.assert_array_equal(out[[0, -1]], path[[0, -1]])


def test_resample_by_index_keeps_the_timing() -> None:
    path = np.array([[0.0], [1.0], [3.0]])
    np.testing.assert_allclose(resample(path, 5, by="index"), [[0], [0.5], [1], [2], [3]])
    np.testing.assert_allclose(resample(path, 4, by="arclength"), [[0], [1], [2], [3]])


def test_resample_of_a_standing_pen_repeats_the_point() -> None:
    for path in (np.array([[2.0, 3.0]]), np.array([[2.0, 3.0], [2.0, 3.0]])):
        for by in ("arclength", "index"):
            np.testing.assert_array_equal(resample(path, 3, by=by), [[2, 3]] * 3)


@pytest.mark.parametrize(
    ("path", "n_steps", "by", "message"),
    [
        (np.zeros(5), 10, "arclength", r"shape \(n, d\)"),
        (np.zeros((0, 2)), 10, "arclength", r"shape \(n, d\)"),
        (np.array([[0.0, np.nan], [1.0, 1.0]]), 10, "arclength", "NaN"),
        (np.zeros((3, 2)), 1, "arclength", "n_steps must be at least 2"),
        (np.zeros((3, 2)), 10, "time", 'by must be "arclength" or "index"'),
    ],
)
def test_resample_rejects_bad_input(path, n_steps, by, message) -> None:
    with pytest.raises(ValueError, match=message):
        resample(path, n_steps, by=by)


def test_normalize_per_axis_maps_every_axis_onto_the_unit_interval() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4, 20, 3)) * [1.0, 100.0, 0.01] + [5.0, -7.0, 1e3]
    out = normalize_unit_box(x)
    np.testing.assert_array_equal(out.min(axis=1), 0.0)
    np.testing.assert_array_equal(out.max(axis=1), 1.0)
    # Invariant under a positive affine change of every axis.
    np.testing.assert_allclose(normalize_unit_box(3.0 * x - 2.0), out, atol=1e-12)


def test_normalize_uniform_keeps_the_aspect_ratio_and_centres() -> None:
    rectangle = np.array([[[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0]]])
    out = normalize_unit_box(rectangle, mode="uniform")
    np.testing.assert_allclose(out[0], [[0, 0.25], [1, 0.25], [1, 0.75], [0, 0.75]])


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("mode", ["per_axis", "uniform"])
def test_normalize_puts_a_constant_axis_at_the_centre(mode) -> None:
    line = np.array([[[0.0, 5.0], [2.0, 5.0], [1.0, 5.0]]])
    out = normalize_unit_box(line, mode=mode)
    np.testing.assert_array_equal(out[0, :, 1], 0.5)
    np.testing.assert_array_equal(out[0, :, 0], [0.0, 1.0, 0.5])
    point = np.full((2, 4, 2), 3.0)
    np.testing.assert_array_equal(normalize_unit_box(point, mode=mode), 0.5)


def test_normalize_treats_round_off_extent_as_zero() -> None:
    x = np.array([[[1e6, 0.0], [1e6 + 1e-7, 1.0]]])
    np.testing.assert_array_equal(normalize_unit_box(x)[0, :, 0], 0.5)


def test_normalize_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match=r"shape \(B, L, d\)"):
        normalize_unit_box(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="mode must be"):
        normalize_unit_box(np.zeros((1, 3, 2)), mode="global")


def _roughness(path: np.ndarray) -> float:
    """Mean size of the second differences of a path, shape (n, d)."""
    return float(np.abs(np.diff(path, 2, axis=0)).mean())


def test_smooth_rounds_a_staircase_and_keeps_a_line() -> None:
    stairs = np.column_stack((np.arange(40) // 2, (np.arange(40) + 1) // 2)).astype(float)
    smoothed = smooth(stairs, 2.0)
    assert _roughness(smoothed) < 0.2 * _roughness(stairs)
    line = np.column_stack((np.linspace(0, 1, 30), np.linspace(2, 0, 30)))
    np.testing.assert_allclose(smooth(line, 2.0)[10:-10], line[10:-10], atol=1e-12)
    np.testing.assert_array_equal(smooth(line, 0.0), line)
    with pytest.raises(ValueError, match="non-negative"):
        smooth(line, -1.0)
    with pytest.raises(ValueError, match=r"shape \(n, d\)"):
        smooth(np.zeros(3), 1.0)
