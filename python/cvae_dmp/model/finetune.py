"""Batched fine-tune of the decoder's last layers (one copy per trajectory) through via-points
and around box obstacles, with recovery of the trajectories that did not converge."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from cvae_dmp.data.loaders import real_array
from cvae_dmp.dynamics import DMPConfig, box_penetration, via_point_distance
from cvae_dmp.errors import (
    ArgumentTypeError,
    DataError,
    NonFiniteError,
    OutOfRangeError,
    ShapeError,
)
from cvae_dmp.model.config import ModelConfig
from cvae_dmp.model.parts import ForceDecoder, TrajectoryMap

__all__ = [
    "Box",
    "Constraints",
    "FinetuneOutcome",
    "Obstacles",
    "ViaPoints",
    "finetune_decoder",
    "finetune_loss",
    "minimise",
]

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


@dataclass(frozen=True)
class Box:
    """An axis-aligned box that fine-tuned trajectories keep out of.

    It acts on the first ``k`` dimensions of a trajectory (the position of an
    ``(x, y, z, grip)`` stroke, ``k = 3``), grown by ``margin`` on every side: the
    fine-tune moves every sample out of the grown box, which keeps the polyline out of the
    box itself where its segments are shorter than twice the margin.

    Attributes
    ----------
    centre : tuple of float, shape (k,)
    half_extents : tuple of float, shape (k,)
        Half the size along each axis, ``>= 0``.
    margin : float
        Clearance, ``>= 0``, in the trajectories' units.

    Raises
    ------
    ShapeError
        For a centre and half extents of different lengths, or empty.
    DataError
        For values that are not finite real numbers, a negative half extent or margin.
    """

    centre: tuple[float, ...]
    half_extents: tuple[float, ...]
    margin: float = 0.0

    def __post_init__(self) -> None:
        centre = real_array(self.centre, "Box.centre").astype(np.float64)
        half = real_array(self.half_extents, "Box.half_extents").astype(np.float64)
        margin = real_array(self.margin, "Box.margin").astype(np.float64)
        if centre.ndim != 1 or centre.shape != half.shape or len(centre) == 0:
            raise ShapeError(
                f"Box: expected a centre and half extents of one length k >= 1, got shapes "
                f"{centre.shape} and {half.shape}"
            )
        if margin.ndim != 0:
            raise ShapeError(f"Box.margin: expected a number, got shape {margin.shape}")
        for name, value in (("centre", centre), ("half_extents", half), ("margin", margin)):
            if not np.isfinite(value).all():
                raise NonFiniteError(f"Box.{name}: contains NaN or infinite values")
        if (half < 0).any() or margin < 0:
            raise DataError(
                f"Box: half extents and margin must be >= 0, got {half.tolist()} and "
                f"{float(margin)}"
            )
        object.__setattr__(self, "centre", tuple(centre.tolist()))
        object.__setattr__(self, "half_extents", tuple(half.tolist()))
        object.__setattr__(self, "margin", float(margin))

    @property
    def grown(self) -> tuple[float, ...]:
        """The half extents grown by the margin, shape (k,): the box trajectories keep out
        of."""
        return tuple(h + self.margin for h in self.half_extents)


@dataclass(frozen=True)
class Obstacles:
    """The boxes of a batch, grown by their margins.

    Attributes
    ----------
    centres, half_extents : torch.Tensor, shape (n, M, k), float64
    """

    centres: torch.Tensor
    half_extents: torch.Tensor

    @classmethod
    def make(cls, boxes: Sequence[Box], size: int, dmp: DMPConfig) -> Obstacles:
        """The boxes, shared by ``size`` trajectories of ``dmp``.

        Raises
        ------
        ArgumentTypeError
            For an entry that is not a :class:`Box`.
        ShapeError
            For no boxes, boxes of different widths, or wider than ``dmp.n_dims``.
        """
        boxes = list(boxes)
        for i, box in enumerate(boxes):
            if not isinstance(box, Box):
                raise ArgumentTypeError(f"avoid[{i}]: expected a Box, got {type(box).__name__}")
        widths = {len(box.centre) for box in boxes}
        if len(widths) != 1 or not 1 <= min(widths) <= dmp.n_dims:
            raise ShapeError(
                f"avoid: expected one or more boxes of one width k <= {dmp.n_dims}, got "
                f"widths {sorted(widths)}"
            )
        centres = torch.tensor([box.centre for box in boxes], dtype=torch.float64)
        half = torch.tensor([box.grown for box in boxes], dtype=torch.float64)
        shape = (size, *centres.shape)
        return cls(centres.expand(shape), half.expand(shape))

    def depth(self, y: torch.Tensor) -> torch.Tensor:
        """Depths of the samples of ``y`` ``(n, L, d)`` in the grown boxes: (n, M, L)."""
        return box_penetration(y, self.centres, self.half_extents)

    def penetration(self, y: torch.Tensor) -> torch.Tensor:
        """The deepest sample of ``y`` ``(n, L, d)`` in each grown box: (n, M), 0 if clear."""
        return self.depth(y).amax(2)

    def select(self, rows: torch.Tensor) -> Obstacles:
        """The boxes of some trajectories ``rows`` (int64, shape (k,))."""
        return Obstacles(self.centres[rows], self.half_extents[rows])


@dataclass(frozen=True)
class Constraints:
    """What a fine-tune bends trajectories to: via-points, obstacles, or both."""

    via: ViaPoints | None
    obstacles: Obstacles | None

    def via_distance(self, y: torch.Tensor) -> torch.Tensor:
        """:meth:`ViaPoints.distance` of ``y`` ``(n, L, d)``, shape (n, M); (n, 0) without."""
        return y.new_zeros(len(y), 0) if self.via is None else self.via.distance(y)

    def penetration(self, y: torch.Tensor) -> torch.Tensor:
        """:meth:`Obstacles.penetration` of ``y``, shape (n, M); (n, 0) without boxes."""
        return y.new_zeros(len(y), 0) if self.obstacles is None else self.obstacles.penetration(y)

    def miss(self, y: torch.Tensor) -> torch.Tensor:
        """The worst via-point distance or penetration of each trajectory, shape (n,)."""
        parts = (y.new_zeros(len(y), 1), self.via_distance(y), self.penetration(y))
        return torch.cat(parts, 1).amax(1)

    def select(self, rows: torch.Tensor) -> Constraints:
        """The constraints of some trajectories ``rows`` (int64, shape (k,))."""
        return Constraints(
            None if self.via is None else self.via.select(rows),
            None if self.obstacles is None else self.obstacles.select(rows),
        )


def _norm(v: torch.Tensor) -> torch.Tensor:
    """Euclidean norm over the last axis, with a finite gradient at 0."""
    return torch.sqrt(v.square().sum(-1) + 1e-24)


def finetune_loss(
    y: torch.Tensor,
    initial: torch.Tensor,
    goal: torch.Tensor,
    constraints: Constraints,
    weights: Sequence[float],
    smoothing: float = 0.0,
) -> torch.Tensor:
    """The fine-tune objective ``p1 shape + p2 end + p3 via + p4 avoid`` of each trajectory.

    Parameters
    ----------
    y : torch.Tensor, shape (n, L, d)
        Current trajectories.
    initial : torch.Tensor, shape (n, L, d)
        The untuned trajectories (the shape reference).
    goal : torch.Tensor, shape (n, d)
    constraints : Constraints
    weights : sequence of float
        ``(p1, p2, p3, p4)``.
    smoothing : float
        0 for the exact via term, else the temperature of
        :meth:`ViaPoints.smoothed_distance`.

    Returns
    -------
    torch.Tensor, shape (n,)
        The mean distance to ``initial`` times ``p1``, plus the end's distance to the goal
        times ``p2``, plus the summed via-point distances times ``p3``, plus the mean depth
        of the samples in the (grown) boxes, summed over the boxes, times ``p4``.
    """
    p_shape, p_end, p_via, p_avoid = weights
    loss = p_shape * _norm(y - initial).mean(1) + p_end * _norm(y[:, -1] - goal)
    via = constraints.via
    if via is not None:
        distance = via.distance(y) if smoothing == 0 else via.smoothed_distance(y, smoothing)
        loss = loss + p_via * distance.sum(1)
    if constraints.obstacles is not None:
        loss = loss + p_avoid * constraints.obstacles.depth(y).mean(2).sum(1)
    return loss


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
        Distances of the via-points to them (M = 0 without via-points).
    penetration : torch.Tensor, shape (n, K)
        The deepest sample of each in each of the K grown boxes (0 where it is clear).
    converged : torch.Tensor of bool, shape (n,)
        Every via-point, every penetration and the end within the tolerance.
    restarts : torch.Tensor of int64, shape (n,)
        Recovery rounds each went through (0: the first run converged).
    """

    positions: torch.Tensor
    loss: torch.Tensor
    via_distance: torch.Tensor
    penetration: torch.Tensor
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
    constraints: Constraints,
    steps: int,
    context: torch.Tensor | None = None,
) -> FinetuneOutcome:
    """Tune per-trajectory copies of the decoder's last layers, then recover the misses.

    The first run optimises every trajectory's copy together (Adam, ``steps`` steps, the
    exact loss), except those that meet their constraints untuned (they are kept as they
    are). A trajectory converged when every via-point and its end lie within
    ``config.finetune_tolerance``, and no sample lies deeper than that in a grown box. Up to
    ``config.finetune_restarts`` recovery rounds follow for the ones that did not. In the
    first, a near miss (within 10 tolerances: a slow convergence) is polished from where it
    stopped, ``steps`` steps at a tenth of the learning rate. Every other miss is restarted
    from the untuned layers: ``steps // 2`` steps on the loss with the via term smoothed
    (temperature ``r * config.finetune_smoothing`` in round ``r``: a soft minimum over the
    samples gives every nearby sample a gradient, so a via-point whose nearest point is the
    fixed start still pulls), then ``(r + 1) * steps`` steps on the exact loss and ``steps``
    more at a tenth of the learning rate; each restart starts from another point, the
    untuned layers perturbed by noise (:data:`_RESTART_NOISE`, seeded by ``config.seed`` and
    the round). A round's result replaces the previous one where it misses by less.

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
    constraints : Constraints
        Via-points, boxes or both.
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
    weights = (*config.finetune_weights, config.finetune_avoid_weight)

    def tune(rows: torch.Tensor, layers: Layers, round_: int) -> torch.Tensor:
        # round_ 0: the first run; -1: the polish of a near miss; r > 0: a restart in round r.
        part_frame = (frame[0][rows], frame[1][rows])
        part = constraints.select(rows)

        def positions() -> torch.Tensor:
            out = decoder.head(features[rows], tasks[rows], layers)
            return to_trajectory(out, tasks[rows], start[rows], part_frame)

        def objective(temperature: float) -> Callable[[], torch.Tensor]:
            return lambda: finetune_loss(
                positions(), initial[rows], goal[rows], part, weights, temperature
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
            return positions()

    everyone = torch.arange(len(z))
    tolerance = config.finetune_tolerance
    y, miss = initial.clone(), constraints.miss(initial)
    # A trajectory that meets its constraints as it is stays as it is (Adam would move it
    # by the rounding noise of its zero gradient, at full step size).
    needs = ~_converged(y, goal, miss, tolerance)
    first = decoder.layer_copies(int(needs.sum()), frozen)
    if needs.any():
        y[needs] = tune(everyone[needs], first, 0)
        miss[needs] = constraints.select(everyone[needs]).miss(y[needs])
    restarts = torch.zeros(len(z), dtype=torch.int64)
    for round_ in range(1, config.finetune_restarts + 1):
        missed = ~_converged(y, goal, miss, tolerance)
        if not missed.any():
            break
        near = missed & (miss <= _NEAR * tolerance) & (restarts == 0)
        for rows, layers, kind in (
            (everyone[near], _select(first, near[needs]), -1),
            (everyone[missed & ~near], None, round_),
        ):
            if len(rows) == 0:
                continue
            if layers is None:
                noise = torch.Generator().manual_seed(config.seed + round_)
                layers = _perturbed(decoder.layer_copies(len(rows), frozen), noise)
            y_new = tune(rows, layers, kind)
            miss_new = constraints.select(rows).miss(y_new)
            better = miss_new < miss[rows]
            y[rows[better]], miss[rows[better]] = y_new[better], miss_new[better]
            restarts[rows] = round_
    with torch.no_grad():
        loss = finetune_loss(y, initial, goal, constraints, weights)
    return FinetuneOutcome(
        y,
        loss,
        constraints.via_distance(y),
        constraints.penetration(y),
        _converged(y, goal, miss, tolerance),
        restarts,
    )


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
    y: torch.Tensor, goal: torch.Tensor, miss: torch.Tensor, tolerance: float
) -> torch.Tensor:
    """Whether the worst ``miss`` ``(n,)`` (:meth:`Constraints.miss`) and the end of ``y`` are
    within tolerance."""
    return (miss <= tolerance) & (_norm(y[:, -1] - goal) <= tolerance)
