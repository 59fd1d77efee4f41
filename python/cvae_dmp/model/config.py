"""Hyper-parameters of :class:`~cvae_dmp.model.CVAEDMP`."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

__all__ = ["ModelConfig"]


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
        After training, shrink the prior's ``z`` per task (never widen it) so that the
        generated trajectories vary at most as much as the task's demonstrations (tasks
        with two or more); near-identical demonstrations then give near-identical
        trajectories.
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
        of reach.
    seed : int
        Seed of initialisation, augmentation, minibatches and sampling.
    """

    latent_dim: int = 8
    channels: tuple[int, ...] = (8, 16)
    encoder_hidden: int = 64
    decoder_hidden: tuple[int, ...] = (64, 128)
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
    finetune_frozen: int = 2
    finetune_steps: int = 200
    finetune_lr: float = 1e-2
    finetune_tolerance: float = 1e-3
    finetune_restarts: int = 2
    finetune_smoothing: float = 0.02
    max_via_distance: float = 0.5
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("channels", "decoder_hidden", "finetune_weights"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        positive = (
            "latent_dim",
            "encoder_hidden",
            "epochs",
            "batch_size",
            "max_steps",
            "finetune_steps",
        )
        for name in positive:
            if int(getattr(self, name)) < 1:
                raise ValueError(f"ModelConfig.{name} must be >= 1, got {getattr(self, name)}")
        if len(self.finetune_weights) != 3 or min(self.finetune_weights) < 0:
            raise ValueError(
                f"ModelConfig.finetune_weights must be three numbers >= 0, got "
                f"{self.finetune_weights}"
            )
        if not 0 <= self.finetune_frozen <= len(self.decoder_hidden):
            raise ValueError(
                f"ModelConfig.finetune_frozen must be in [0, {len(self.decoder_hidden)}] (the "
                f"last decoder layer is always tuned), got {self.finetune_frozen}"
            )
        if self.finetune_restarts < 0 or not self.finetune_tolerance > 0:
            raise ValueError(
                "ModelConfig.finetune_restarts must be >= 0 and finetune_tolerance > 0"
            )
        if not self.finetune_smoothing > 0:
            raise ValueError("ModelConfig.finetune_smoothing must be > 0")
        if self.augment_spread is not None and not self.augment_spread >= 0:
            raise ValueError("ModelConfig.augment_spread must be None or >= 0")
        if self.augment_per_demo < 0 or self.augment_k < 0:
            raise ValueError("ModelConfig.augment_per_demo and augment_k must be >= 0")

    def to_dict(self) -> dict[str, Any]:
        """The fields as a plain dictionary (for saving)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> ModelConfig:
        """The inverse of :meth:`to_dict`; unknown keys are an error.

        Raises
        ------
        ValueError
            Naming the unknown keys.
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"ModelConfig: unknown fields {unknown}")
        return cls(**values)
