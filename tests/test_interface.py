"""Array kinds and dtypes round-trip, single trajectories, and non-contiguous inputs."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from api_cases import ARGS, CFG, as_kind, call, outputs, valid_arrays
from cvae_dmp import rollout, via_point_distance
from helpers import assert_close

names = pytest.mark.parametrize("name", list(ARGS))
TOL = {np.float64: 1e-12, np.float32: 1e-5}


def numpy_dtype(out):
    return out.numpy().dtype if isinstance(out, torch.Tensor) else out.dtype


@names
@pytest.mark.parametrize("kind", ["numpy", "torch"])
@pytest.mark.parametrize("dtype", [np.float64, np.float32], ids=["f64", "f32"])
def test_kind_and_dtype_round_trip(name, kind, dtype):
    """numpy in -> numpy out, torch in -> torch out, the dtype kept; values as numpy's."""
    arrays = valid_arrays(name)
    got = outputs(call(name, {k: as_kind(v, kind, dtype) for k, v in arrays.items()}))
    want = outputs(call(name, {k: as_kind(v, "numpy", dtype) for k, v in arrays.items()}))
    for out, expected in zip(got, want, strict=True):
        assert isinstance(out, torch.Tensor if kind == "torch" else np.ndarray), type(out)
        if np.issubdtype(numpy_dtype(expected), np.integer):  # step's k
            assert np.issubdtype(numpy_dtype(out), np.integer)
            np.testing.assert_array_equal(np.asarray(out), expected)
            continue
        assert numpy_dtype(out) == dtype
        assert_close(out, expected, TOL[dtype])


@pytest.mark.parametrize("name", [n for n in ARGS if n != "fit_weights"])  # see test_dynamics
def test_float32_is_close_to_float64(name):
    arrays = {k: as_kind(v, "numpy", np.float32) for k, v in valid_arrays(name).items()}
    exact = {k: as_kind(v, "numpy", np.float64) for k, v in arrays.items()}
    for out, expected in zip(outputs(call(name, arrays)), outputs(call(name, exact)), strict=True):
        assert_close(out, expected, TOL[np.float32])


@pytest.mark.parametrize("kind", ["numpy", "torch"])
def test_single_trajectory_rollout(kind):
    a = {k: as_kind(v, kind) for k, v in valid_arrays("rollout").items()}
    batch_y, batch_z = rollout(a["force"], a["y0"], a["goal"], CFG, a["z0"], a["scale"], True)
    one = {k: v[1] for k, v in a.items()}
    y = rollout(one["force"], one["y0"], one["goal"], CFG, z0=one["z0"], scale=one["scale"])
    y2, z = rollout(one["force"], one["y0"], one["goal"], CFG, one["z0"], one["scale"], True)
    for out, want in [(y, batch_y[1]), (y2, batch_y[1]), (z, batch_z[1])]:
        assert tuple(out.shape) == (CFG.n_steps, CFG.n_dims)
        assert_close(out, want, 1e-14)


@pytest.mark.parametrize("kind", ["numpy", "torch"])
def test_single_trajectory_via_point_distance(kind):
    a = {k: as_kind(v, kind) for k, v in valid_arrays("via_point_distance").items()}
    dist = via_point_distance(a["y"][2], a["points"])
    assert tuple(dist.shape) == (a["points"].shape[0],)
    assert_close(dist, via_point_distance(a["y"], a["points"])[2], 1e-14)


def non_contiguous(a: np.ndarray, how: str) -> np.ndarray:
    """A view of a copy of ``a`` with the same values and a non-C-contiguous layout."""
    if how == "swapped":  # last two axes transposed in memory (for 1-D: a strided view)
        if a.ndim < 2:
            return non_contiguous(a, "strided")
        return np.ascontiguousarray(a.swapaxes(-1, -2)).swapaxes(-1, -2)
    if how == "strided":
        return np.repeat(a, 2, axis=-1)[..., ::2]
    if how == "reversed":
        return np.ascontiguousarray(a[::-1])[::-1]
    raise KeyError(how)


@names
@pytest.mark.parametrize(
    ("kind", "how"),
    [
        ("numpy", "swapped"),
        ("numpy", "strided"),
        ("numpy", "reversed"),
        ("torch", "swapped"),
        ("torch", "strided"),
    ],
)
def test_non_contiguous_inputs_give_the_contiguous_result(name, kind, how):
    arrays = valid_arrays(name)
    views = {k: non_contiguous(v, how) for k, v in arrays.items()}
    if kind == "torch":
        views = {k: torch.from_numpy(v) for k, v in views.items()}
    # A view must really be non-contiguous (0-d or size-1 axes aside).
    for k, v in views.items():
        contiguous = v.is_contiguous() if kind == "torch" else v.flags.c_contiguous
        assert not contiguous, k
    got = outputs(call(name, views))
    want = outputs(call(name, {k: as_kind(v, kind) for k, v in arrays.items()}))
    for out, expected in zip(got, want, strict=True):
        assert_close(out, expected, 1e-14)
