"""Reproducible float64 inputs shared by the Python benchmarks."""

from dataclasses import dataclass

import numpy as np

N_STEPS = 100
N_DIMS = 2
N_BASIS = 50
N_VIA_POINTS = 4


@dataclass(frozen=True)
class Inputs:
    """One batch of C-contiguous float64 arrays; B trajectories, L steps, d dims, N basis."""

    force: np.ndarray  # (B, L, d)
    y0: np.ndarray  # (B, d)
    goal: np.ndarray  # (B, d), at least 0.3 away from y0
    weights: np.ndarray  # (B, d, N)
    demos: np.ndarray  # (B, L, d), smooth, from y0 to goal
    points: np.ndarray  # (M, d) via-points

    @property
    def batch(self) -> int:
        return self.force.shape[0]


def make_inputs(
    batch: int,
    n_steps: int = N_STEPS,
    n_dims: int = N_DIMS,
    n_basis: int = N_BASIS,
    seed: int = 0,
) -> Inputs:
    """Random forces and weights, and smooth demonstrations (minimum jerk plus a bump)."""
    rng = np.random.default_rng(seed)
    y0 = rng.uniform(0.0, 1.0, (batch, n_dims))
    direction = rng.normal(size=(batch, n_dims))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    goal = y0 + rng.uniform(0.3, 1.0, (batch, 1)) * direction
    t = np.linspace(0.0, 1.0, n_steps)[None, :, None]
    min_jerk = 10 * t**3 - 15 * t**4 + 6 * t**5
    phase = rng.uniform(0.0, np.pi, (batch, 1, n_dims))
    bump = np.sin(np.pi * t) ** 2 * np.sin(2 * np.pi * t + phase)
    demos = y0[:, None] + (goal - y0)[:, None] * min_jerk + 0.2 * bump
    return Inputs(
        force=50.0 * rng.normal(size=(batch, n_steps, n_dims)),
        y0=y0,
        goal=goal,
        weights=50.0 * rng.normal(size=(batch, n_dims, n_basis)),
        demos=np.ascontiguousarray(demos),
        points=rng.uniform(0.0, 1.0, (N_VIA_POINTS, n_dims)),
    )


@dataclass(frozen=True)
class OrientationInputs:
    """One batch of orientation inputs: unit quaternions (w, x, y, z), tangent forces."""

    force: np.ndarray  # (B, L, 3)
    q0: np.ndarray  # (B, 4)
    goal: np.ndarray  # (B, 4)
    weights: np.ndarray  # (B, 3, N)

    @property
    def batch(self) -> int:
        return self.force.shape[0]


def make_orientation_inputs(
    batch: int, n_steps: int = N_STEPS, n_basis: int = N_BASIS, seed: int = 0
) -> OrientationInputs:
    """Random unit starts and goals, tangent forces and weights."""
    rng = np.random.default_rng(seed)
    q0, goal = (rng.normal(size=(batch, 4)) for _ in range(2))
    return OrientationInputs(
        force=20.0 * rng.normal(size=(batch, n_steps, 3)),
        q0=q0 / np.linalg.norm(q0, axis=1, keepdims=True),
        goal=goal / np.linalg.norm(goal, axis=1, keepdims=True),
        weights=20.0 * rng.normal(size=(batch, 3, n_basis)),
    )
