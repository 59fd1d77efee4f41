"""Data augmentation of the paper: perturbed basis weights ``w_i (1 + k eps)``."""

from __future__ import annotations

import numpy as np

from cvae_dmp.dynamics import DMPConfig, fit_weights, forcing, rollout

__all__ = ["augment"]


def augment(
    trajectories: np.ndarray,
    config: DMPConfig,
    n_per_demo: int,
    k: float = 0.1,
    rng: np.random.Generator | None = None,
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

    Returns
    -------
    samples : ndarray, shape (B * n_per_demo, L, d)
        Rollouts of the perturbed forcing from each demonstration's start to its goal,
        grouped by demonstration.
    source : ndarray of int64, shape (B * n_per_demo,)
        Index of the demonstration of each sample.
    """
    if n_per_demo < 0:
        raise ValueError(f"n_per_demo must be >= 0, got {n_per_demo}")
    if not np.isfinite(k) or k < 0:
        raise ValueError(f"k must be a finite number >= 0, got {k}")
    rng = np.random.default_rng() if rng is None else rng
    demos = np.ascontiguousarray(trajectories, dtype=np.float64)
    weights = fit_weights(demos, config)
    noise = rng.standard_normal((demos.shape[0], n_per_demo, *weights.shape[1:]))
    perturbed = (weights[:, None] * (1.0 + k * noise)).reshape(-1, *weights.shape[1:])
    source = np.repeat(np.arange(demos.shape[0], dtype=np.int64), n_per_demo)
    y0, goal = demos[source, 0], demos[source, -1]
    return rollout(forcing(perturbed, config, y0, goal), y0, goal, config), source
