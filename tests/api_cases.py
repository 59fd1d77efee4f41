"""One valid call of each public function, shared by the interface and validation tests.

``ARGS`` lists each function's array arguments with their axes (B batch, L steps, d dims,
N basis, M via-points or boxes); ``call(name, arrays)`` runs the function on a dict of those arrays.
"""

from __future__ import annotations

import numpy as np
import torch
from cvae_dmp import (
    DMPConfig,
    box_penetration,
    fit_weights,
    forcing,
    inverse_dynamics,
    rollout,
    step,
    via_point_distance,
)
from helpers import random_walk

B, L, D, N, M = 3, 12, 2, 6, 4
CFG = DMPConfig(n_dims=D, n_basis=N, n_steps=L, run_time=0.5)  # dt * alpha_z = 1.14: stable

ARGS = {
    "rollout": {"force": "BLd", "y0": "Bd", "goal": "Bd", "z0": "Bd", "scale": "Bd"},
    "inverse_dynamics": {"y": "BLd", "goal": "Bd", "z0": "Bd"},
    "fit_weights": {"y": "BLd"},
    "forcing": {"weights": "BdN", "y0": "Bd", "goal": "Bd"},
    "via_point_distance": {"y": "BLd", "points": "Md"},
    "box_penetration": {"y": "BLd", "centres": "Md", "half_extents": "Md"},
    "step": {"y": "Bd", "z": "Bd", "k": "B", "force": "BLd", "goal": "Bd", "scale": "Bd"},
}


def valid_arrays(name: str, seed: int = 0) -> dict:
    """Valid float64 numpy inputs of ``name`` (k is int64)."""
    rng = np.random.default_rng(seed)
    sizes = {"B": B, "L": L, "d": D, "N": N, "M": M}
    arrays = {arg: rng.normal(size=[sizes[a] for a in axes]) for arg, axes in ARGS[name].items()}
    if "y" in arrays and arrays["y"].ndim == 3:
        arrays["y"] = random_walk(rng, B, L, D, step=0.3)  # start != end in every dimension
    if "k" in arrays:
        arrays["k"] = np.array([0, 5, L - 1], dtype=np.int64)
    if "half_extents" in arrays:
        arrays["half_extents"] = np.abs(arrays["half_extents"]) + 0.5  # some samples inside
    return arrays


def call(name: str, a: dict):
    """Run the public function ``name`` on the arrays ``a`` (keyed as in ``ARGS``)."""
    if name == "rollout":
        return rollout(a["force"], a["y0"], a["goal"], CFG, z0=a["z0"], scale=a["scale"])
    if name == "inverse_dynamics":
        return inverse_dynamics(a["y"], CFG, goal=a["goal"], z0=a["z0"])
    if name == "fit_weights":
        return fit_weights(a["y"], CFG)
    if name == "forcing":
        return forcing(a["weights"], CFG, a["y0"], a["goal"])
    if name == "via_point_distance":
        return via_point_distance(a["y"], a["points"])
    if name == "box_penetration":
        return box_penetration(a["y"], a["centres"], a["half_extents"])
    if name == "step":
        return step(a["y"], a["z"], a["k"], a["force"], a["goal"], CFG, n_steps=3, scale=a["scale"])
    raise KeyError(name)


def as_kind(a: np.ndarray, kind: str, dtype=None):
    """``a`` as a numpy array or torch tensor; floating arrays cast to ``dtype`` if given."""
    if dtype is not None and np.issubdtype(a.dtype, np.floating):
        a = a.astype(dtype)
    return torch.from_numpy(np.array(a, order="C")) if kind == "torch" else a


def outputs(result) -> tuple:
    """A function's result as a tuple (step returns (y, z, k))."""
    return result if isinstance(result, tuple) else (result,)
