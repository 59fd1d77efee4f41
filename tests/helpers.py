"""Shared test helpers: random inputs, configurations and tolerance-aware comparisons."""

from __future__ import annotations

import numpy as np
import reference as ref
import torch

# Configurations exercised by the comparisons: every scaling, odd sizes, non-default gains;
# all stable (dt * alpha_z / tau below the bound of docs/dynamics.md), so the few-step ones
# run for a short time.
CONFIGS = [
    {"n_dims": 2, "n_basis": 50, "n_steps": 100, "scaling": "similarity"},
    {"n_dims": 2, "n_basis": 50, "n_steps": 100, "scaling": "paper"},
    {"n_dims": 2, "n_basis": 50, "n_steps": 100, "scaling": "none"},
    {"n_dims": 1, "n_basis": 7, "n_steps": 33, "scaling": "similarity", "tau": 0.7},
    {"n_dims": 3, "n_basis": 20, "n_steps": 64, "scaling": "paper", "alpha_z": 40.0},
    {"n_dims": 3, "n_basis": 2, "n_steps": 2, "scaling": "none", "beta_z": 3.0, "run_time": 0.05},
    {"n_dims": 2, "n_basis": 30, "n_steps": 3, "scaling": "paper", "alpha_x": 1.0, "run_time": 0.1},
    {"n_dims": 4, "n_basis": 20, "n_steps": 60, "scaling": "similarity"},
    {"n_dims": 4, "n_basis": 20, "n_steps": 60, "scaling": "upright"},
    {"n_dims": 3, "n_basis": 10, "n_steps": 40, "scaling": "similarity", "spatial_dims": 2},
    {"n_dims": 4, "n_basis": 10, "n_steps": 40, "scaling": "paper", "spatial_dims": 3},
    {
        "n_dims": 2,
        "n_basis": 12,
        "n_steps": 250,
        "scaling": "similarity",
        "run_time": 2.5,
        "tau": 1.3,
        "alpha_z": 12.0,
        "beta_z": 5.0,
        "alpha_x": 2.0,
    },
]
BATCHES = [1, 3, 64]


def config_id(kw: dict) -> str:
    """A short parametrize id for a configuration."""
    return "-".join(f"{k}={v}" for k, v in kw.items())


def to_numpy(a) -> np.ndarray:
    """A float64 numpy copy of an array or tensor."""
    if isinstance(a, torch.Tensor):
        a = a.detach().cpu().numpy()
    return np.asarray(a, dtype=np.float64)


def assert_close(actual, desired, rtol: float, scale: float | None = None) -> None:
    """assert_allclose with atol = rtol * scale, scale defaulting to max |desired| (or 1 if 0)."""
    actual, desired = to_numpy(actual), to_numpy(desired)
    assert actual.shape == desired.shape, (actual.shape, desired.shape)
    if scale is None:
        scale = float(np.abs(desired).max(initial=0.0)) or 1.0
    np.testing.assert_allclose(actual, desired, rtol=rtol, atol=rtol * scale)


def random_walk(rng: np.random.Generator, b: int, n: int, d: int, step: float = 0.1):
    """A random-walk trajectory batch, shape (B, L, d)."""
    start = rng.uniform(-1.0, 1.0, (b, 1, d))
    return start + np.cumsum(rng.normal(0.0, step, (b, n, d)), axis=1)


def smooth(rng: np.random.Generator, b: int, n: int, d: int, closed_dims=()):
    """Minimum-jerk reaches plus a sine bump, (B, L, d); ``closed_dims`` end where they start."""
    t = np.linspace(0.0, 1.0, n)[None, :, None]
    y0 = rng.uniform(-1.0, 1.0, (b, 1, d))
    g = rng.uniform(-1.0, 1.0, (b, 1, d))
    g[..., list(closed_dims)] = y0[..., list(closed_dims)]
    s = 10 * t**3 - 15 * t**4 + 6 * t**5
    bump = rng.uniform(-0.5, 0.5, (b, 1, d)) * np.sin(np.pi * t) ** 2
    return y0 + (g - y0) * s + bump


def random_inputs(rng: np.random.Generator, p: ref.Params, b: int) -> dict:
    """Random rollout inputs: force (B, L, d), y0, goal, z0, scale (B, d)."""
    d = p.n_dims
    return {
        "force": rng.normal(0.0, 50.0, (b, p.n_steps, d)),
        "y0": rng.uniform(-1.0, 1.0, (b, d)),
        "goal": rng.uniform(-1.0, 1.0, (b, d)),
        "z0": rng.normal(0.0, 1.0, (b, d)),
        "scale": rng.uniform(0.5, 2.0, (b, d)),
    }
