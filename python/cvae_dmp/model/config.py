"""Hyper-parameters of :class:`~cvae_dmp.model.CVAEDMP`."""

from __future__ import annotations

import math
import operator
from dataclasses import asdict, dataclass, fields
from typing import Any

from cvae_dmp.errors import ArgumentTypeError, ConfigError, shown

__all__ = ["FORCE_NORMALISATIONS", "INTEGER_FIELDS", "MAX_FINETUNE_STEPS", "ModelConfig"]

#: The ways :attr:`ModelConfig.normalise_force` standardises the decoder's target.
FORCE_NORMALISATIONS = ("global", "task")

#: The most Adam steps of one fine-tune.
MAX_FINETUNE_STEPS = 10**6

#: Integer fields and their ranges (upper bounds keep the network and the training finite).
INTEGER_FIELDS = {
    "latent_dim": (1, 4096),
    "encoder_hidden": (1, 65536),
    "epochs": (1, 10**6),
    "batch_size": (1, 10**7),
    "augment_per_demo": (0, 10**6),
    "max_steps": (1, 10**7),
    "finetune_steps": (1, MAX_FINETUNE_STEPS),
    "finetune_restarts": (0, 100),
    "seed": (0, 2**63 - 1),
}
#: Integer sequences: their lengths and the range of each entry.
_WIDTHS = {"channels": ((1, 8), (1, 4096)), "decoder_hidden": ((1, 8), (1, 65536))}
#: Real fields: lower bound, whether it is excluded, and upper bound (inf: any finite).
_REALS = {
    "learning_rate": (0.0, True, math.inf),
    "weight_decay": (0.0, False, math.inf),
    "kl_weight": (0.0, False, math.inf),
    "kl_anneal": (0.0, False, 1.0),
    "augment_k": (0.0, False, math.inf),
    "finetune_lr": (0.0, True, math.inf),
    "finetune_tolerance": (0.0, True, math.inf),
    "finetune_smoothing": (0.0, True, math.inf),
    "finetune_avoid_weight": (0.0, False, math.inf),
}


def _integer(name: str, value: object, bounds: tuple[int, int]) -> int:
    if isinstance(value, bool):
        raise ArgumentTypeError(f"ModelConfig.{name} must be an integer, got {shown(value)}")
    try:
        value = operator.index(value)
    except TypeError:
        raise ArgumentTypeError(
            f"ModelConfig.{name} must be an integer, got {shown(value)}"
        ) from None
    low, high = bounds
    if not low <= value <= high:
        raise ConfigError(
            f"ModelConfig.{name} must be in [{low}, {shown(high)}], got {shown(value)}"
        )
    return value


def _real(name: str, value: object) -> float:
    if isinstance(value, (bool, str, bytes)):
        raise ArgumentTypeError(f"ModelConfig.{name} must be a real number, got {shown(value)}")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise ArgumentTypeError(
            f"ModelConfig.{name} must be a real number, got {shown(value)}"
        ) from None


@dataclass(frozen=True)
class ModelConfig:
    """Network, training, augmentation and fine-tune settings.

    Parameters
    ----------
    latent_dim : int
        Size of the latent ``z``.
    channels : tuple of int
        Encoder convolution channels (kernel 5, stride 2).
    encoder_hidden : int
        Encoder fully connected width.
    decoder_hidden : tuple of int
        Decoder hidden widths (two: three fully connected layers in all).
    context : tuple of str
        Entries of the training data's ``Dataset.context`` that encoder and decoder are
        conditioned on besides the task (beyond the paper, whose condition is the task
        alone): each trajectory's entries, standardised, follow the one-hot task. Generation
        and fine-tune then take the same entries per trajectory. Empty by default.
    normalise_force : {"global", "task"}
        How the decoder's target, the canonical force ``(L, d)``, is standardised:
        ``"global"`` by its mean and spread at each sample over the whole training set;
        ``"task"`` by each task's own mean force and its spread per dimension, so that the
        decoder learns each task's deviations from its mean on one common scale (a task
        whose forces are small beside the others' is then fit as closely as they are).
    epochs, batch_size : int
        Adam epochs over the (augmented) training set, minibatch size.
    max_steps : int
        Budget of Adam steps: training stops after ``min(epochs * batches per epoch,
        max_steps)`` steps (the learning rate and KL schedules span that many), so its cost
        does not grow with the number of demonstrations past the budget.
    learning_rate, weight_decay : float
        Adam settings; the learning rate decays by cosine to 5% of its start.
    kl_weight : float
        Weight of the KL term against the summed squared reconstruction error of the
        normalised force (both summed per sample, averaged over the batch).
    kl_anneal : float
        Fraction of the epochs over which the KL weight ramps up linearly from 0.
    augment_per_demo : int
        Augmented samples per demonstration (0: train on the demonstrations only).
    augment_k : float
        Relative weight noise ``k`` of the augmentation ``w (1 + k eps)`` (with
        ``augment_spread``: of the tasks with a single demonstration only).
    augment_spread : float or None
        Shrink the augmentation per task to the demonstrations' own variety: the samples
        of a task deviate from their demonstration by at most this fraction of the task's
        RMS spread, and never by more than ``augment_k`` gives (see
        :func:`cvae_dmp.model.augment`); None for the paper's fixed ``k``.
    calibrate_prior : bool
        After training, scale the prior's ``z`` per task (shrink it, or widen it by at most
        4) so that the generated trajectories vary as much as the task's demonstrations
        (tasks with two or more); near-identical demonstrations then give near-identical
        trajectories, varied ones varied trajectories.
    task_scale : bool
        Fit the paper's per-task, per-dimension force scale ``s`` (exactly, from two rollouts
        of the task's mean-latent force). Off by default: with a phase that fades, the
        force moves the end point only a little, so the ``s`` that fixes the end is far
        from 1 (or 0 in a dimension where the canonical goal is 0) and ruins the shape;
        ``end_correction`` fixes the end instead.
    end_correction : bool
        Add to each generated force the minimum-norm force change that puts the end exactly
        on the goal (the end is affine in the force).
    finetune_weights : tuple of float
        ``(p1, p2, p3)``: weights of shape, end and via-point terms.
    finetune_avoid_weight : float
        ``p4``: weight of the obstacle term (the mean depth of the samples in each grown box),
        larger than ``p1`` so that leaving a box pays for the change of shape.
    finetune_frozen : int
        Decoder layers frozen in the fine-tune (the paper: the first two).
    finetune_steps : int
        Adam steps of a fine-tune.
    finetune_lr : float
        Adam learning rate of a fine-tune (cosine decay to 1%).
    finetune_tolerance : float
        A fine-tuned trajectory converged when every via-point and its end lie within this
        distance (normalised units); the others are recovered.
    finetune_restarts : int
        Recovery rounds for the trajectories that did not converge (0: none).
    finetune_smoothing : float
        Temperature of the smoothed via term in the first recovery round (round ``r``
        uses ``r`` times it); see :func:`cvae_dmp.model.finetune.finetune_decoder`.
    max_via_distance : float
        A via-point farther than this from the untuned trajectory (normalised units) is out
        of reach; ``inf`` turns the check off.
    seed : int
        Seed of initialisation, augmentation, minibatches and sampling, in ``[0, 2**63)``.

    Raises
    ------
    ArgumentTypeError
        (a ``TypeError``) for a field of the wrong type (``epochs=1.5``), naming it.
    ConfigError
        For a field out of its domain (sizes and counts have upper bounds that keep the
        network finite: ``latent_dim`` <= 4096, widths <= 4096 / 65536, at most 8 layers),
        naming it.
    """

    latent_dim: int = 8
    channels: tuple[int, ...] = (8, 16)
    encoder_hidden: int = 64
    decoder_hidden: tuple[int, ...] = (64, 128)
    context: tuple[str, ...] = ()
    normalise_force: str = "global"
    epochs: int = 40
    batch_size: int = 512
    max_steps: int = 400
    learning_rate: float = 3e-3
    weight_decay: float = 0.0
    kl_weight: float = 1.0
    kl_anneal: float = 0.3
    augment_per_demo: int = 25
    augment_k: float = 0.1
    augment_spread: float | None = 0.5
    calibrate_prior: bool = True
    task_scale: bool = False
    end_correction: bool = True
    finetune_weights: tuple[float, float, float] = (0.6, 0.2, 0.2)
    finetune_avoid_weight: float = 20.0
    finetune_frozen: int = 2
    finetune_steps: int = 200
    finetune_lr: float = 1e-2
    finetune_tolerance: float = 1e-3
    finetune_restarts: int = 2
    finetune_smoothing: float = 0.02
    max_via_distance: float = 0.5
    seed: int = 0

    def __post_init__(self) -> None:
        for name, bounds in INTEGER_FIELDS.items():
            object.__setattr__(self, name, _integer(name, getattr(self, name), bounds))
        for name, (length, bounds) in _WIDTHS.items():
            widths = self._sequence(name)
            if not length[0] <= len(widths) <= length[1]:
                raise ConfigError(
                    f"ModelConfig.{name} must have {length[0]} to {length[1]} entries, got {widths}"
                )
            object.__setattr__(
                self, name, tuple(_integer(f"{name}[{i}]", w, bounds) for i, w in enumerate(widths))
            )
        for name, (low, open_low, high) in _REALS.items():
            value = _real(name, getattr(self, name))
            if not (low < value if open_low else low <= value) or not value <= high:
                wanted = f"{'>' if open_low else '>='} {low}" + (
                    f" and <= {high}" if high < math.inf else ", finite"
                )
                raise ConfigError(f"ModelConfig.{name} must be {wanted}, got {shown(value)}")
            object.__setattr__(self, name, value)
        weights = tuple(_real("finetune_weights", w) for w in self._sequence("finetune_weights"))
        if len(weights) != 3 or not all(math.isfinite(w) and w >= 0 for w in weights):
            raise ConfigError(
                f"ModelConfig.finetune_weights must be three finite numbers >= 0, got {weights}"
            )
        object.__setattr__(self, "finetune_weights", weights)
        context = self._sequence("context")
        if not all(isinstance(name, str) and name for name in context) or len(set(context)) != len(
            context
        ):
            raise ConfigError(
                f"ModelConfig.context must be distinct non-empty entry names, got {context}"
            )
        object.__setattr__(self, "context", context)
        reach = _real("max_via_distance", self.max_via_distance)
        if not reach > 0:  # also NaN; inf turns the reach check off explicitly
            raise ConfigError(f"ModelConfig.max_via_distance must be > 0, got {reach}")
        object.__setattr__(self, "max_via_distance", reach)
        if not isinstance(self.normalise_force, str):
            raise ArgumentTypeError(
                f"ModelConfig.normalise_force must be a str, got {self.normalise_force!r}"
            )
        if self.normalise_force not in FORCE_NORMALISATIONS:
            raise ConfigError(
                f"ModelConfig.normalise_force must be one of {list(FORCE_NORMALISATIONS)}, "
                f"got {self.normalise_force!r}"
            )
        for name in ("task_scale", "end_correction"):
            if not isinstance(getattr(self, name), bool):
                raise ArgumentTypeError(
                    f"ModelConfig.{name} must be True or False, got {getattr(self, name)!r}"
                )
        if self.augment_spread is not None:
            spread = _real("augment_spread", self.augment_spread)
            if not spread >= 0 or not math.isfinite(spread):
                raise ConfigError(f"ModelConfig.augment_spread must be None or >= 0, got {spread}")
            object.__setattr__(self, "augment_spread", spread)
        frozen = _integer("finetune_frozen", self.finetune_frozen, (0, len(self.decoder_hidden)))
        object.__setattr__(self, "finetune_frozen", frozen)

    def _sequence(self, name: str) -> tuple:
        """Field ``name`` as a tuple; a non-sequence is an ArgumentTypeError naming it."""
        value = getattr(self, name)
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            raise ArgumentTypeError(f"ModelConfig.{name} must be a sequence, got {value!r}")
        return tuple(value)

    def to_dict(self) -> dict[str, Any]:
        """The fields as a plain dictionary (for saving)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> ModelConfig:
        """The inverse of :meth:`to_dict`; unknown keys are an error.

        Raises
        ------
        ConfigError
            Naming the unknown keys (or a field out of its domain).
        """
        if not isinstance(values, dict):
            raise ConfigError(
                f"ModelConfig: expected a dict of fields, got {type(values).__name__}"
            )
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigError(f"ModelConfig: unknown fields {unknown}")
        return cls(**values)
