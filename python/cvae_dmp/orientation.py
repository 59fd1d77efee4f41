"""Orientation DMPs: unit quaternions ``(w, x, y, z)`` run in the log space of their goal.

The functions of :mod:`cvae_dmp.dynamics.orientation` (see there for the formulation):
batched, numpy or torch, float32 or float64, configured by a
:class:`~cvae_dmp.DMPConfig` with ``n_dims = 3``.
"""

from cvae_dmp.dynamics.orientation import (
    exp_map,
    fit_weights,
    forcing,
    inverse_dynamics,
    log_map,
    rollout,
    step,
)

__all__ = [
    "exp_map",
    "fit_weights",
    "forcing",
    "inverse_dynamics",
    "log_map",
    "rollout",
    "step",
]
