"""The discrete DMP: configuration and batched operations on the Rust core."""

from cvae_dmp.dynamics.config import DMPConfig
from cvae_dmp.dynamics.ops import (
    box_penetration,
    fit_weights,
    forcing,
    frame_matrices,
    inverse_dynamics,
    rollout,
    step,
    via_point_distance,
)

__all__ = [
    "DMPConfig",
    "box_penetration",
    "fit_weights",
    "forcing",
    "frame_matrices",
    "inverse_dynamics",
    "rollout",
    "step",
    "via_point_distance",
]
