"""Resampling and normalisation of trajectories.

A *path* is one trajectory, an array of shape ``(n, d)``: ``n`` samples of a point in ``d``
dimensions. A batch of equally long trajectories has shape ``(B, L, d)``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from scipy.ndimage import gaussian_filter1d

from cvae_dmp.errors import ConfigError, NonFiniteError, OutOfRangeError, ShapeError

#: The most points a resampled path may have (the cap on ``DMPConfig.n_steps``).
MAX_STEPS = 1_000_000

ResampleBy = Literal["arclength", "index"]
NormalizeMode = Literal["per_axis", "uniform"]

#: Extents at or below this fraction of a trajectory's magnitude count as zero.
_DEGENERATE_RTOL = 1e-12


def resample(path: np.ndarray, n_steps: int, by: ResampleBy = "arclength") -> np.ndarray:
    """Resample a path to ``n_steps`` points by linear interpolation.

    Parameters
    ----------
    path : ndarray, shape (n, d)
        The samples of one trajectory, in order; ``n >= 1``.
    n_steps : int
        Number of output points, at least 2.
    by : {"arclength", "index"}
        ``"arclength"`` places the output points at equal distances along the polyline
        (constant speed; repeated points are dropped); ``"index"`` places them at equal
        steps of the sample index, which keeps the timing of a path sampled at a fixed
        rate. A path of zero length resamples to copies of its first point either way.

    Returns
    -------
    ndarray, shape (n_steps, d)
        The resampled path (float64); its first and last points are those of ``path``.

    Raises
    ------
    CvaeDmpError
        If ``path`` is not a non-empty 2-D array (:class:`~cvae_dmp.ShapeError`) of finite
        values (:class:`~cvae_dmp.NonFiniteError`), if ``n_steps`` is not in ``[2,
        MAX_STEPS]`` (:class:`~cvae_dmp.OutOfRangeError`) or if ``by`` is unknown
        (:class:`~cvae_dmp.ConfigError`).
    """
    points = np.asarray(path, dtype=np.float64)
    if points.ndim != 2 or points.shape[0] == 0 or points.shape[1] == 0:
        raise ShapeError(f"path must have shape (n, d) with n, d >= 1, got shape {points.shape}")
    if not np.all(np.isfinite(points)):
        raise NonFiniteError("path contains NaN or infinite values")
    if n_steps < 2:
        raise OutOfRangeError(f"n_steps must be at least 2, got {n_steps}")
    if n_steps > MAX_STEPS:
        raise OutOfRangeError(f"n_steps must be at most {MAX_STEPS}, got {n_steps}")
    if by == "index":
        position = np.arange(points.shape[0], dtype=np.float64)
    elif by == "arclength":
        step = np.linalg.norm(np.diff(points, axis=0), axis=1)
        moves = np.concatenate(([True], step > 0.0))
        points = points[moves]
        position = np.concatenate(([0.0], np.cumsum(step[step > 0.0])))
    else:
        raise ConfigError(f'by must be "arclength" or "index", got {by!r}')
    if points.shape[0] == 1:
        return np.repeat(points, n_steps, axis=0)
    query = np.linspace(position[0], position[-1], n_steps)
    return np.stack([np.interp(query, position, column) for column in points.T], axis=1)


def normalize_unit_box(trajectories: np.ndarray, mode: NormalizeMode = "per_axis") -> np.ndarray:
    """Map each trajectory into the unit box ``[0, 1]^d``.

    Parameters
    ----------
    trajectories : ndarray, shape (B, L, d)
        A batch of trajectories.
    mode : {"per_axis", "uniform"}
        ``"per_axis"`` min-max scales each axis of each trajectory to ``[0, 1]`` on its own
        (the paper's normalisation; it does not keep the aspect ratio). ``"uniform"`` scales
        all axes of a trajectory by one factor, so that its longest axis spans ``[0, 1]``
        and the others are centred on 0.5 (aspect ratio kept).

    Returns
    -------
    ndarray, shape (B, L, d)
        The normalised trajectories (float64). An axis of zero extent (constant, within
        round-off) is placed at 0.5 instead of being divided by zero.

    Raises
    ------
    ShapeError
        If ``trajectories`` is not 3-D.
    ConfigError
        If ``mode`` is unknown.
    """
    x = np.asarray(trajectories, dtype=np.float64)
    if x.ndim != 3:
        raise ShapeError(f"trajectories must have shape (B, L, d), got shape {x.shape}")
    if mode not in ("per_axis", "uniform"):
        raise ConfigError(f'mode must be "per_axis" or "uniform", got {mode!r}')
    if x.size == 0:
        return x.copy()
    low = x.min(axis=1, keepdims=True)
    extent = x.max(axis=1, keepdims=True) - low
    scale = extent if mode == "per_axis" else extent.max(axis=2, keepdims=True)
    magnitude = np.maximum(1.0, np.abs(x).max(axis=(1, 2), keepdims=True))
    degenerate = scale <= _DEGENERATE_RTOL * magnitude
    scale = np.where(degenerate, 1.0, scale)
    # Centre every axis in [0, 1]; the offset is 0 for an axis that spans the full scale.
    offset = np.where(degenerate, 0.5, 0.5 - 0.5 * extent / scale)
    unit = np.where(degenerate, 0.0, (x - low) / scale) + offset
    return np.clip(unit, 0.0, 1.0)


def smooth(path: np.ndarray, sigma: float) -> np.ndarray:
    """Low-pass a path with a Gaussian filter along its samples.

    Parameters
    ----------
    path : ndarray, shape (n, d)
        The samples of one trajectory.
    sigma : float
        Standard deviation of the Gaussian, in samples; 0 returns a copy. The path is
        extended by repeating its end points, so the ends move only slightly.

    Returns
    -------
    ndarray, shape (n, d)
        The smoothed path (float64).

    Raises
    ------
    ShapeError
        If ``path`` is not 2-D.
    OutOfRangeError
        If ``sigma`` is negative.
    """
    points = np.asarray(path, dtype=np.float64)
    if points.ndim != 2:
        raise ShapeError(f"path must have shape (n, d), got shape {points.shape}")
    if sigma < 0:
        raise OutOfRangeError(f"sigma must be non-negative, got {sigma}")
    if sigma == 0:
        return points.copy()
    return gaussian_filter1d(points, sigma, axis=0, mode="nearest")
