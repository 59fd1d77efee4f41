"""Batched via-point fine-tune of the decoder's last layers (one copy per trajectory), with
recovery of the trajectories that did not converge."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from cvae_dmp.data.loaders import real_array
from cvae_dmp.dynamics import DMPConfig, via_point_distance
from cvae_dmp.errors import NonFiniteError, OutOfRangeError, ShapeError
from cvae_dmp.model.config import ModelConfig
from cvae_dmp.model.parts import ForceDecoder, TrajectoryMap

__all__ = ["FinetuneOutcome", "ViaPoints", "finetune_decoder", "finetune_loss", "minimise"]

#: Per-trajectory weights ``(n, out, in)`` and biases ``(n, out)`` of the tuned layers.
Layers = list[tuple[torch.Tensor, torch.Tensor]]

#: A trajectory that missed by at most this many tolerances is a near miss: the first
#: recovery round polishes it from where it stopped instead of restarting it.
_NEAR = 10.0
#: A restart starts from the untuned layers plus Gaussian noise of this many standard
#: deviations of each weight and bias tensor: from the untuned layers themselves every round
#: ended in the same local minimum (a digit-1 stroke of the MNIST strokes stuck at 0.0065
#: through 4 rounds; at 0.1 too; at 0.5 it converged in the first).
_RESTART_NOISE = 0.5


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
            if stamps.shape == array.shape[1:2]:
                stamps = np.broadcast_to(stamps, array.shape[:2])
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

    def smoothed_distance(self, y: torch.Tensor, temperature: float) -> torch.Tensor:
        """A smooth stand-in for :meth:`distance`, shape (n, M).

        Without times, the soft minimum ``-T log sum_k exp(-|y_k - p| / T)`` over the
        samples ``k`` (an upper bound of the distance to the samples, off by at most
        ``T log L``): every sample near the via-point gets a gradient, not only the nearest
        one, which may be the fixed start. With times, the Huber form of the distance
        (quadratic within ``T`` of the via-point).

        Parameters
        ----------
        y : torch.Tensor, shape (n, L, d)
        temperature : float
            ``T`` > 0, in the units of ``y``.
        """
        if self.times is None:
            d = _norm(y[:, None] - self.points[:, :, None])
            return -temperature * torch.logsumexp(-d / temperature, dim=2)
        d = self.distance(y)
        return torch.where(d < temperature, 0.5 * d.square() / temperature + 0.5 * temperature, d)

    def select(self, rows: torch.Tensor) -> ViaPoints:
        """The via-points of some trajectories ``rows`` (int64, shape (k,))."""
        return ViaPoints(self.points[rows], None if self.times is None else self.times[rows])


def _norm(v: torch.Tensor) -> torch.Tensor:
    """Euclidean norm over the last axis, with a finite gradient at 0."""
    return torch.sqrt(v.square().sum(-1) + 1e-24)


def finetune_loss(
    y: torch.Tensor,
    initial: torch.Tensor,
    goal: torch.Tensor,
    via: ViaPoints,
    weights: Sequence[float],
    smoothing: float = 0.0,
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
    smoothing : float
        0 for the exact via term, else the temperature of
        :meth:`ViaPoints.smoothed_distance`.

    Returns
    -------
    torch.Tensor, shape (n,)
        The mean distance to ``initial`` times ``p1``, plus the end's distance to the goal
        times ``p2``, plus the summed via-point distances times ``p3``.
    """
    p_shape, p_end, p_via = weights
    distance = via.distance(y) if smoothing == 0 else via.smoothed_distance(y, smoothing)
    return (
        p_shape * _norm(y - initial).mean(1)
        + p_end * _norm(y[:, -1] - goal)
        + p_via * distance.sum(1)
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


@dataclass(frozen=True)
class FinetuneOutcome:
    """What :func:`finetune_decoder` returns, per trajectory.

    Attributes
    ----------
    positions : torch.Tensor, shape (n, L, d), float64
        The fine-tuned trajectories.
    loss : torch.Tensor, shape (n,)
        Their final (exact) losses.
    via_distance : torch.Tensor, shape (n, M)
        Distances of the via-points to them.
    converged : torch.Tensor of bool, shape (n,)
        Every via-point and the end within the tolerance.
    restarts : torch.Tensor of int64, shape (n,)
        Recovery rounds each went through (0: the first run converged).
    """

    positions: torch.Tensor
    loss: torch.Tensor
    via_distance: torch.Tensor
    converged: torch.Tensor
    restarts: torch.Tensor


def finetune_decoder(
    decoder: ForceDecoder,
    to_trajectory: TrajectoryMap,
    config: ModelConfig,
    z: torch.Tensor,
    tasks: torch.Tensor,
    start: torch.Tensor,
    goal: torch.Tensor,
    initial: torch.Tensor,
    via: ViaPoints,
    steps: int,
    context: torch.Tensor | None = None,
) -> FinetuneOutcome:
    """Tune per-trajectory copies of the decoder's last layers, then recover the misses.

    The first run optimises every trajectory's copy together (Adam, ``steps`` steps, the
    exact loss). A trajectory converged when every via-point and its end lie within
    ``config.finetune_tolerance``. Up to ``config.finetune_restarts`` recovery rounds
    follow for the ones that did not. In the first, a near miss (via-points within 10
    tolerances: a slow convergence) is polished from where it stopped, ``steps`` steps at a
    tenth of the learning rate. Every other miss is restarted from the untuned layers:
    ``steps // 2`` steps on the loss with the via term smoothed (temperature
    ``r * config.finetune_smoothing`` in round ``r``: a soft minimum over the samples gives
    every nearby sample a gradient, so a via-point whose nearest point is the fixed start
    still pulls), then ``(r + 1) * steps`` steps on the exact loss and ``steps`` more at a
    tenth of the learning rate; each restart starts from another point, the untuned layers
    perturbed by noise (:data:`_RESTART_NOISE`, seeded by ``config.seed`` and the round).
    A round's result replaces the previous one where it brings
    the via-points closer.

    Parameters
    ----------
    decoder : ForceDecoder
        The trained decoder (not changed).
    to_trajectory : TrajectoryMap
        Decoder outputs to world trajectories.
    config : ModelConfig
        Its ``finetune_*`` fields.
    z : torch.Tensor, shape (n, latent_dim)
    tasks : torch.Tensor of int64, shape (n,)
    start, goal : torch.Tensor, shape (n, d), float64
    initial : torch.Tensor, shape (n, L, d), float64
        The untuned trajectories (the shape reference).
    via : ViaPoints
    steps : int
        Adam steps of the first run.
    context : torch.Tensor, shape (n, C), optional
        The contexts, for a decoder with one.

    Returns
    -------
    FinetuneOutcome
    """
    frozen = config.finetune_frozen
    features = decoder.features(z, tasks, frozen, context)
    frame = to_trajectory.frame(start, goal)
    lr = config.finetune_lr

    def tune(rows: torch.Tensor, layers: Layers, round_: int) -> tuple[torch.Tensor, torch.Tensor]:
        # round_ 0: the first run; -1: the polish of a near miss; r > 0: a restart in round r.
        part_frame = (frame[0][rows], frame[1][rows])
        part_via = via.select(rows)

        def positions() -> torch.Tensor:
            out = decoder.head(features[rows], tasks[rows], layers)
            return to_trajectory(out, tasks[rows], start[rows], part_frame)

        def objective(temperature: float) -> Callable[[], torch.Tensor]:
            weights = config.finetune_weights
            return lambda: finetune_loss(
                positions(), initial[rows], goal[rows], part_via, weights, temperature
            )

        parameters = [p for pair in layers for p in pair]
        if round_ > 0:
            smoothing = round_ * config.finetune_smoothing
            minimise(parameters, objective(smoothing), max(1, steps // 2), lr)
        if round_ >= 0:
            minimise(parameters, objective(0.0), (round_ + 1) * steps, lr)
        if round_ != 0:
            minimise(parameters, objective(0.0), steps, 0.1 * lr)
        with torch.no_grad():
            y = positions()
        return y, part_via.distance(y)

    everyone = torch.arange(len(z))
    first = decoder.layer_copies(len(z), frozen)
    y, distance = tune(everyone, first, 0)
    restarts = torch.zeros(len(z), dtype=torch.int64)
    tolerance = config.finetune_tolerance
    for round_ in range(1, config.finetune_restarts + 1):
        missed = ~_converged(y, goal, distance, tolerance)
        if not missed.any():
            break
        near = missed & (distance.amax(1) <= _NEAR * tolerance) & (restarts == 0)
        for rows, layers, kind in (
            (everyone[near], _select(first, near), -1),
            (everyone[missed & ~near], None, round_),
        ):
            if len(rows) == 0:
                continue
            if layers is None:
                noise = torch.Generator().manual_seed(config.seed + round_)
                layers = _perturbed(decoder.layer_copies(len(rows), frozen), noise)
            y_new, distance_new = tune(rows, layers, kind)
            better = distance_new.amax(1) < distance[rows].amax(1)
            y[rows[better]], distance[rows[better]] = y_new[better], distance_new[better]
            restarts[rows] = round_
    with torch.no_grad():
        loss = finetune_loss(y, initial, goal, via, config.finetune_weights)
    return FinetuneOutcome(y, loss, distance, _converged(y, goal, distance, tolerance), restarts)


def _perturbed(layers: Layers, generator: torch.Generator) -> Layers:
    """Trainable ``layers`` plus noise of :data:`_RESTART_NOISE` standard deviations of each
    tensor (a tensor without spread is kept)."""
    out = []
    for pair in layers:
        noisy = []
        for tensor in pair:
            with torch.no_grad():
                draw = torch.randn(tensor.shape, generator=generator, dtype=tensor.dtype)
                moved = tensor + _RESTART_NOISE * tensor.std(correction=0) * draw
            noisy.append(moved.requires_grad_(True))
        out.append(tuple(noisy))
    return out


def _select(layers: Layers, rows: torch.Tensor) -> Layers:
    """Trainable copies of the per-trajectory ``layers`` of some trajectories ``rows``."""
    return [tuple(p[rows].detach().clone().requires_grad_(True) for p in pair) for pair in layers]


def _converged(
    y: torch.Tensor, goal: torch.Tensor, distance: torch.Tensor, tolerance: float
) -> torch.Tensor:
    """Whether every via-point ``distance`` ``(n, M)`` and the end of ``y`` are within tolerance."""
    return (distance.amax(1) <= tolerance) & (_norm(y[:, -1] - goal) <= tolerance)
