"""Data augmentation of the paper: perturbed basis weights ``w_i (1 + k eps)``, with the
relative noise ``k`` optionally scaled per task to the demonstrations' own variety."""

from __future__ import annotations

import numpy as np
import torch

from cvae_dmp.dynamics import DMPConfig, fit_weights, forcing, rollout
from cvae_dmp.model.frame import to_canonical

__all__ = ["augment", "canonical_spread"]


def canonical_spread(trajectories: np.ndarray, config: DMPConfig) -> float:
    """RMS distance to the mean trajectory, in the canonical frame of each trajectory.

    Parameters
    ----------
    trajectories : ndarray, shape (B, L, d)
    config : DMPConfig
        Its ``scaling`` sets the frame (start 0, goal ``S^{-1} (g - y0)``).

    Returns
    -------
    float
        0 for a single trajectory.
    """
    t = torch.from_numpy(np.ascontiguousarray(trajectories, dtype=np.float64))
    canonical = to_canonical(t, t[:, 0], t[:, -1], config)
    return float((canonical - canonical.mean(0)).square().sum(-1).mean().sqrt())


def _canonical_rms(deviation: np.ndarray, y: np.ndarray, config: DMPConfig) -> float:
    """RMS of deviations ``(n, L, d)`` of trajectories ``y`` in their canonical frames."""
    t, v = torch.from_numpy(y), torch.from_numpy(deviation)
    zero = torch.zeros_like(t[:, 0])
    return float(to_canonical(v, zero, t[:, -1] - t[:, 0], config).square().sum(-1).mean().sqrt())


def augment(
    trajectories: np.ndarray,
    config: DMPConfig,
    n_per_demo: int,
    k: float = 0.1,
    rng: np.random.Generator | None = None,
    labels: np.ndarray | None = None,
    spread: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """New trajectories from perturbed DMP weights: fit_weights -> perturb -> forcing -> rollout.

    Parameters
    ----------
    trajectories : ndarray, shape (B, L, d)
        Demonstrations (each starts at rest and ends at its goal).
    config : DMPConfig
    n_per_demo : int
        Samples per demonstration.
    k : float
        Relative size of the perturbation; each weight becomes ``w (1 + k eps)``,
        ``eps ~ N(0, 1)`` independently.
    rng : numpy.random.Generator, optional
        Source of ``eps``; a fresh unseeded one by default.
    labels : ndarray of int, shape (B,), optional
        The task of each demonstration; needed with ``spread``.
    spread : float, optional
        Shrink ``k`` per task to the demonstrations' variety: the samples of a task with two
        or more demonstrations deviate from their demonstration by at most ``spread`` times
        the task's :func:`canonical_spread` (RMS, in the canonical frame), and by no more
        than ``k`` gives; near-identical demonstrations then give near-identical samples. A
        task with one demonstration (or identical ones) keeps ``k``.

    Returns
    -------
    samples : ndarray, shape (B * n_per_demo, L, d)
        Rollouts of the perturbed forcing from each demonstration's start to its goal,
        grouped by demonstration.
    source : ndarray of int64, shape (B * n_per_demo,)
        Index of the demonstration of each sample.

    Raises
    ------
    ValueError
        For a negative ``n_per_demo``, ``k`` or ``spread``, or ``spread`` without
        ``labels`` of shape (B,).
    """
    if n_per_demo < 0:
        raise ValueError(f"n_per_demo must be >= 0, got {n_per_demo}")
    if not np.isfinite(k) or k < 0:
        raise ValueError(f"k must be a finite number >= 0, got {k}")
    demos = np.ascontiguousarray(trajectories, dtype=np.float64)
    if spread is not None and (not np.isfinite(spread) or spread < 0):
        raise ValueError(f"spread must be a finite number >= 0, got {spread}")
    if spread is not None and (labels is None or np.shape(labels) != (demos.shape[0],)):
        raise ValueError(f"labels: expected shape ({demos.shape[0]},) with spread")
    rng = np.random.default_rng() if rng is None else rng
    weights = fit_weights(demos, config)
    noise = rng.standard_normal((demos.shape[0], n_per_demo, *weights.shape[1:]))
    source = np.repeat(np.arange(demos.shape[0], dtype=np.int64), n_per_demo)
    y0, goal = demos[source, 0], demos[source, -1]
    base = np.repeat(weights, n_per_demo, 0)
    # The rollout is affine in the weights: a sample is its demo's rollout plus k times
    # the rollout of the weight noise alone.
    centre = rollout(forcing(base, config, y0, goal), y0, goal, config)
    unit = (weights[:, None] * noise).reshape(base.shape)
    deviation = rollout(forcing(base + unit, config, y0, goal), y0, goal, config) - centre
    scale = np.full(demos.shape[0], float(k))
    if spread is not None and n_per_demo > 0:
        for task in np.unique(labels):
            members = np.flatnonzero(labels == task)
            variety = canonical_spread(demos[members], config)
            if variety > 0:
                rows = np.isin(source, members)
                unit_spread = _canonical_rms(deviation[rows], centre[rows], config)
                scale[members] = min(k, spread * variety / unit_spread)
    return centre + scale[source][:, None, None] * deviation, source
