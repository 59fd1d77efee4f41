"""The canonical frame of the forcing term: ``f = S(y0, g) u`` (see ``docs/dynamics.md``).

The linear system of the DMP commutes with ``S`` (the identity, a diagonal, or a rotation
with uniform scaling on the spatial group, the identity on the other dimensions), so
``y = y0 + S y~`` where ``y~`` is the rollout of the canonical force ``u`` from 0 to the
canonical goal ``S^{-1} (g - y0)``. The matrices come from the Rust core, the one
definition of the frames that the kernels use too.
"""

from __future__ import annotations

import torch

from cvae_dmp.dynamics import DMPConfig, frame_matrices

__all__ = ["frame_matrix", "to_canonical"]


def frame_matrix(
    y0: torch.Tensor, goal: torch.Tensor, config: DMPConfig, inverse: bool = False
) -> torch.Tensor:
    """The frames ``S(y0, g)`` of ``config.scaling`` (or their inverses).

    Parameters
    ----------
    y0, goal : torch.Tensor, shape (B, d)
    config : DMPConfig
    inverse : bool

    Returns
    -------
    torch.Tensor, shape (B, d, d), float64

    Raises
    ------
    ValueError
        If a frame is singular, naming the trajectory.
    """
    return frame_matrices(y0.double(), goal.double(), config, inverse)


def to_canonical(
    y: torch.Tensor, y0: torch.Tensor, goal: torch.Tensor, config: DMPConfig
) -> torch.Tensor:
    """Positions in the canonical frame, ``S^{-1} (y - y0)``.

    Parameters
    ----------
    y : torch.Tensor, shape (B, L, d)
    y0, goal : torch.Tensor, shape (B, d)
    config : DMPConfig

    Returns
    -------
    torch.Tensor, shape (B, L, d), float64

    Raises
    ------
    ValueError
        If a frame is singular (``g == y0``, or in a scaled dimension under ``"paper"``).
    """
    inverse = frame_matrix(y0, goal, config, inverse=True)
    return torch.einsum("bij,blj->bli", inverse, y.double() - y0.double()[:, None])
