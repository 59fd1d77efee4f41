"""Batched via-point fine-tune of the decoder's last layers (one copy per trajectory)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch

from cvae_dmp.data.loaders import real_array
from cvae_dmp.dynamics import DMPConfig, via_point_distance
from cvae_dmp.errors import NonFiniteError, OutOfRangeError, ShapeError

if TYPE_CHECKING:
    from cvae_dmp.model.cvae_dmp import CVAEDMP

__all__ = ["ViaPoints", "finetune_decoder", "finetune_loss", "minimise"]


@dataclass(frozen=True)
class ViaPoints:
    """Via-points of a batch, with optional pass times.

    Attributes
    ----------
    points : torch.Tensor, shape (n, M, d), float64
    times : torch.Tensor or None, shape (n, M), float64
        Fractional sample indices ``t / dt`` of the pass times, or None (polyline distance).
    """

    points: torch.Tensor
    times: torch.Tensor | None

    @classmethod
    def make(cls, points: object, times: object, size: int, dmp: DMPConfig) -> ViaPoints:
        """Validated via-points for ``size`` trajectories.

        Parameters
        ----------
        points : array_like, shape (M, d) or (size, M, d)
        times : array_like, shape (M,) or (size, M), or None
            In ``[0, dmp.run_time]``.
        size : int
        dmp : DMPConfig

        Returns
        -------
        ViaPoints

        Raises
        ------
        ShapeError
            For wrong shapes or no points.
        DataError
            For values that are not real numbers, not finite, or times outside the run.
        """
        array = real_array(points, "via_points").astype(np.float64)
        dims = dmp.n_dims
        if array.ndim == 2:
            array = np.broadcast_to(array, (size, *array.shape))
        if array.ndim != 3 or array.shape[0] != size or array.shape[2] != dims:
            raise ShapeError(
                f"via_points: expected shape (M, {dims}) or ({size}, M, {dims}), got "
                f"{np.shape(points)}"
            )
        if array.shape[1] == 0:
            raise ShapeError("via_points: expected at least one via-point")
        if not np.isfinite(array).all():
            raise NonFiniteError("via_points: contains NaN or infinite values")
        index = None
        if times is not None:
            stamps = real_array(times, "via_times").astype(np.float64)
            stamps = np.broadcast_to(stamps, array.shape[:2]) if stamps.ndim == 1 else stamps
            if stamps.shape != array.shape[:2]:
                raise ShapeError(
                    f"via_times: expected shape ({array.shape[1]},) or {array.shape[:2]}, got "
                    f"{np.shape(times)}"
                )
            if not (
                np.isfinite(stamps).all() and (stamps >= 0).all() and (stamps <= dmp.run_time).all()
            ):
                raise OutOfRangeError(f"via_times: must lie in [0, run_time = {dmp.run_time}]")
            index = torch.from_numpy(stamps / dmp.dt)
        return cls(torch.from_numpy(np.array(array)), index)

    def distance(self, y: torch.Tensor) -> torch.Tensor:
        """Distances of the via-points to trajectories ``y`` ``(n, L, d)``: shape (n, M).

        The polyline distance (Rust, differentiable) without times; with times, the
        distance to the trajectory linearly interpolated at that time.
        """
        if self.times is None:
            return via_point_distance(y, self.points)
        low = self.times.floor().long().clamp(max=y.shape[1] - 2)
        frac = (self.times - low)[..., None]
        take = lambda i: torch.gather(y, 1, i[..., None].expand(-1, -1, y.shape[2]))  # noqa: E731
        at = (1.0 - frac) * take(low) + frac * take(low + 1)
        return _norm(at - self.points)


def _norm(v: torch.Tensor) -> torch.Tensor:
    """Euclidean norm over the last axis, with a finite gradient at 0."""
    return torch.sqrt(v.square().sum(-1) + 1e-24)


def finetune_loss(
    y: torch.Tensor,
    initial: torch.Tensor,
    goal: torch.Tensor,
    via: ViaPoints,
    weights: Sequence[float],
) -> torch.Tensor:
    """The fine-tune objective ``p1 shape + p2 end + p3 via`` of each trajectory.

    Parameters
    ----------
    y : torch.Tensor, shape (n, L, d)
        Current trajectories.
    initial : torch.Tensor, shape (n, L, d)
        The untuned trajectories (the shape reference).
    goal : torch.Tensor, shape (n, d)
    via : ViaPoints
    weights : sequence of float
        ``(p1, p2, p3)``.

    Returns
    -------
    torch.Tensor, shape (n,)
        The mean distance to ``initial`` times ``p1``, plus the end's distance to the goal
        times ``p2``, plus the summed via-point distances times ``p3``.
    """
    p_shape, p_end, p_via = weights
    return (
        p_shape * _norm(y - initial).mean(1)
        + p_end * _norm(y[:, -1] - goal)
        + p_via * via.distance(y).sum(1)
    )


def minimise(
    parameters: Sequence[torch.Tensor],
    objective: Callable[[], torch.Tensor],
    steps: int,
    lr: float,
) -> None:
    """Adam on the sum of a batched objective, learning rate decaying by cosine to 1%.

    Parameters
    ----------
    parameters : sequence of torch.Tensor
        Leaf tensors with ``requires_grad``, changed in place.
    objective : callable
        Returns the per-trajectory losses, shape (n,).
    steps : int
    lr : float
    """
    optimizer = torch.optim.Adam(parameters, lr=lr, fused=True)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, steps, eta_min=0.01 * lr)
    for _ in range(steps):
        loss = objective()
        optimizer.zero_grad()
        loss.sum().backward()
        optimizer.step()
        schedule.step()


def finetune_decoder(
    model: CVAEDMP,
    z: torch.Tensor,
    tasks: torch.Tensor,
    start: torch.Tensor,
    goal: torch.Tensor,
    initial: torch.Tensor,
    via: ViaPoints,
    steps: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Tune per-trajectory copies of the decoder's last layers, all in one optimisation.

    Parameters
    ----------
    model : CVAEDMP
        A trained model (its network is not changed).
    z : torch.Tensor, shape (n, latent_dim)
    tasks : torch.Tensor of int64, shape (n,)
    start, goal : torch.Tensor, shape (n, d), float64
    initial : torch.Tensor, shape (n, L, d), float64
        The untuned trajectories (the shape reference).
    via : ViaPoints
    steps : int
        Adam steps.

    Returns
    -------
    positions : torch.Tensor, shape (n, L, d), float64
        The fine-tuned trajectories.
    loss : torch.Tensor, shape (n,)
        Their final losses.
    """
    cfg = model.config
    decoder = model.network.decoder
    frozen = cfg.finetune_frozen
    frame = model.frame(start, goal)
    with torch.no_grad():
        features = decoder.features(z.float(), model.network.condition(tasks), frozen)
    layers = [
        (
            layer.weight.detach().expand(len(z), -1, -1).clone().requires_grad_(True),
            layer.bias.detach().expand(len(z), -1).clone().requires_grad_(True),
        )
        for layer in decoder.layers[frozen:]
    ]

    def forward() -> tuple[torch.Tensor, torch.Tensor]:
        h = features
        for i, (weight, bias) in enumerate(layers):
            h = torch.baddbmm(bias[:, :, None], weight, h[:, :, None])[:, :, 0]
            h = torch.relu(h) if i < len(layers) - 1 else h
        force = model.denormalise(h.reshape(-1, *decoder.shape))
        y = model.trajectory(force, tasks, start, frame)
        return y, finetune_loss(y, initial, goal, via, cfg.finetune_weights)

    minimise(
        [p for pair in layers for p in pair],
        lambda: forward()[1],
        steps,
        cfg.finetune_lr,
    )
    with torch.no_grad():
        y, loss = forward()
    return y, loss
