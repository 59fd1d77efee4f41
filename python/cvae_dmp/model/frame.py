"""The canonical frame of the forcing term: ``f = S(y0, g) u`` (see ``docs/dynamics.md``).

The linear system of the DMP commutes with ``S`` (the identity, a diagonal, or a rotation
with uniform scaling), so ``y = y0 + S y~`` where ``y~`` is the rollout of the canonical
force ``u`` from 0 to the canonical goal ``S^{-1} (g - y0)``.
"""

from __future__ import annotations

import torch

from cvae_dmp.dynamics import DMPConfig

__all__ = ["frame_matrix", "to_canonical"]


def frame_matrix(y0: torch.Tensor, goal: torch.Tensor, config: DMPConfig) -> torch.Tensor:
    """The frames ``S(y0, g)`` of ``config.scaling``.

    Parameters
    ----------
    y0, goal : torch.Tensor, shape (B, d)
    config : DMPConfig

    Returns
    -------
    torch.Tensor, shape (B, d, d)
    """
    v = goal - y0
    batch, dims = v.shape
    if config.scaling == "none":
        return torch.eye(dims, dtype=v.dtype).expand(batch, dims, dims)
    if config.scaling == "paper" or dims == 1:
        return torch.diag_embed(v)
    return torch.stack((torch.stack((v[:, 0], -v[:, 1]), 1), torch.stack((v[:, 1], v[:, 0]), 1)), 1)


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
    torch.Tensor, shape (B, L, d)

    Raises
    ------
    ValueError
        If a frame is singular (``g == y0``, or in a dimension under ``"paper"`` scaling).
    """
    frames = frame_matrix(y0, goal, config)
    singular = torch.linalg.det(frames).abs() <= 1e-12
    if singular.any():
        index = int(torch.nonzero(singular)[0, 0])
        raise ValueError(
            f"trajectory {index}: its start and goal give a singular {config.scaling!r} "
            "frame (the goal equals the start in a scaled dimension)"
        )
    return torch.linalg.solve(frames[:, None], (y - y0[:, None])[..., None])[..., 0]
