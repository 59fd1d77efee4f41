"""The parts of a CVAE-DMP on their own: the force decoder and the force-to-trajectory map.

:class:`ForceDecoder` turns latents and tasks (and contexts, for a model trained with one)
into canonical forces (the decoder network
and the de-normalisation of its output); a :class:`TrajectoryMap` turns canonical decoder
outputs into world trajectories for a start and a goal (:class:`ForceToTrajectory`: the DMP
rollout in the canonical frame, the per-task scale, the end correction and the frame). The
via-point fine-tune and the points-CVAE baseline are written against these two objects.
"""

from __future__ import annotations

import abc
from functools import lru_cache

import torch

from cvae_dmp.dynamics import DMPConfig, rollout
from cvae_dmp.errors import SingularError
from cvae_dmp.model.frame import frame_matrix, to_canonical
from cvae_dmp.model.network import CVAE

__all__ = [
    "ForceDecoder",
    "ForceToTrajectory",
    "Frame",
    "TrajectoryMap",
    "end_response",
    "force_statistics",
]

#: Canonical goals ``(n, d)`` and frame matrices ``(n, d, d)`` of a batch.
Frame = tuple[torch.Tensor, torch.Tensor]


def force_statistics(
    force: torch.Tensor, labels: torch.Tensor, n_tasks: int, how: str
) -> tuple[torch.Tensor, torch.Tensor]:
    """The standardisation of the decoder's target (``ModelConfig.normalise_force``).

    Parameters
    ----------
    force : torch.Tensor, shape (B, L, d), float64
        Canonical forces of the training samples (at least two).
    labels : torch.Tensor of int64, shape (B,)
        Their tasks, each of ``range(n_tasks)`` present.
    n_tasks : int
    how : {"global", "task"}
        ``"global"``: the mean and spread at each sample over all of ``force``; ``"task"``:
        each task's mean force, and its spread per dimension (over its samples and steps).

    Returns
    -------
    mean, spread : torch.Tensor, shape (K, L, d), float32
        Per task; a spread is at least ``1e-6`` of the largest (a constant dimension does not
        divide by zero).
    """
    if how == "global":
        mean, spread = (v.expand(n_tasks, -1, -1) for v in (force.mean(0), force.std(0)))
    else:
        tasks = [force[labels == k] for k in range(n_tasks)]
        mean = torch.stack([f.mean(0) for f in tasks])
        per_dim = torch.stack(
            [(f - m).square().mean((0, 1)).sqrt() for f, m in zip(tasks, mean, strict=True)]
        )
        spread = per_dim[:, None].expand_as(mean)
    floor = 1e-6 * float(spread.max()) + 1e-12
    return mean.float().contiguous(), torch.clamp(spread, min=floor).float().contiguous()


class ForceDecoder:
    """The trained decoder with its de-normalisation: ``(z, task, context)`` to a canonical force.

    Parameters
    ----------
    network : CVAE
        The trained network (only its decoder and condition are used; not changed).
    mean, std : torch.Tensor, shape (K, L, d), float32
        The normalisation of the decoder's output, per task.
    """

    def __init__(self, network: CVAE, mean: torch.Tensor, std: torch.Tensor) -> None:
        self.network = network
        self.mean = mean
        self.std = std

    @property
    def n_layers(self) -> int:
        """Number of fully connected layers."""
        return len(self.network.decoder.layers)

    def features(
        self,
        z: torch.Tensor,
        tasks: torch.Tensor,
        n_layers: int,
        context: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """The activations after the first ``n_layers`` layers, without gradient.

        Parameters
        ----------
        z : torch.Tensor, shape (n, latent_dim)
        tasks : torch.Tensor of int64, shape (n,)
        n_layers : int
            ``0 <= n_layers < self.n_layers``.
        context : torch.Tensor, shape (n, C), optional
            Needed for a network with a context.

        Returns
        -------
        torch.Tensor, shape (n, width), float32
        """
        with torch.no_grad():
            condition = self.network.condition(tasks, context)
            return self.network.decoder.features(z.float(), condition, n_layers)

    def layer_copies(self, n: int, first: int) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Per-trajectory copies of the layers from ``first`` on, as trainable leaves.

        Parameters
        ----------
        n : int
            Trajectories.
        first : int
            Index of the first copied layer.

        Returns
        -------
        list of (torch.Tensor, torch.Tensor)
            Per layer, the weight ``(n, out, in)`` and the bias ``(n, out)``, with
            ``requires_grad``.
        """
        return [
            (
                layer.weight.detach().expand(n, -1, -1).clone().requires_grad_(True),
                layer.bias.detach().expand(n, -1).clone().requires_grad_(True),
            )
            for layer in self.network.decoder.layers[first:]
        ]

    def head(
        self,
        features: torch.Tensor,
        tasks: torch.Tensor,
        layers: list[tuple[torch.Tensor, torch.Tensor]],
    ) -> torch.Tensor:
        """Canonical forces from features through per-trajectory layers (differentiable).

        Parameters
        ----------
        features : torch.Tensor, shape (n, width)
            :meth:`features` of the layers before ``layers``.
        tasks : torch.Tensor of int64, shape (n,)
        layers : list of (torch.Tensor, torch.Tensor)
            :meth:`layer_copies` (or any weights and biases of those shapes); ReLU between.

        Returns
        -------
        torch.Tensor, shape (n, L, d), float64
        """
        h = features
        for i, (weight, bias) in enumerate(layers):
            h = torch.baddbmm(bias[:, :, None], weight, h[:, :, None])[:, :, 0]
            h = torch.relu(h) if i < len(layers) - 1 else h
        return self.denormalise(h.reshape(-1, *self.network.decoder.shape), tasks)

    def denormalise(self, out: torch.Tensor, tasks: torch.Tensor) -> torch.Tensor:
        """Canonical force ``(n, L, d)`` float64 from the decoder's normalised output of
        tasks ``(n,)``."""
        return (out * self.std[tasks] + self.mean[tasks]).double()

    def __call__(
        self, z: torch.Tensor, tasks: torch.Tensor, context: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Canonical forces of latents.

        Parameters
        ----------
        z : torch.Tensor, shape (n, latent_dim)
        tasks : torch.Tensor of int64, shape (n,)
        context : torch.Tensor, shape (n, C), optional
            Needed for a network with a context.

        Returns
        -------
        torch.Tensor, shape (n, L, d), float64
        """
        condition = self.network.condition(tasks, context)
        return self.denormalise(self.network.decoder(z.float(), condition), tasks)


class TrajectoryMap(abc.ABC):
    """Canonical decoder outputs to world trajectories, through the frame of start and goal.

    Parameters
    ----------
    dmp : DMPConfig
        Its ``scaling`` sets the frame.
    """

    def __init__(self, dmp: DMPConfig) -> None:
        self.dmp = dmp

    def frame(self, start: torch.Tensor, goal: torch.Tensor) -> Frame:
        """The canonical goals ``S^{-1} (g - y0)`` ``(n, d)`` and frames ``S`` ``(n, d, d)``.

        Parameters
        ----------
        start, goal : torch.Tensor, shape (n, d)

        Returns
        -------
        (torch.Tensor, torch.Tensor), float64

        Raises
        ------
        SingularError
            If a frame is singular (the goal equals the start), naming ``start, goal``.
        """
        start, goal = start.double(), goal.double()
        try:
            canonical = to_canonical(goal[:, None], start, goal, self.dmp)[:, 0]
        except SingularError as err:
            raise SingularError(f"start, goal: {err}") from None
        return canonical, frame_matrix(start, goal, self.dmp)

    @abc.abstractmethod
    def __call__(
        self, out: torch.Tensor, tasks: torch.Tensor, start: torch.Tensor, frame: Frame
    ) -> torch.Tensor:
        """World trajectories, shape (n, L, d), float64, differentiable in ``out``.

        Parameters
        ----------
        out : torch.Tensor, shape (n, L, d), float64
            Canonical decoder outputs.
        tasks : torch.Tensor of int64, shape (n,)
        start : torch.Tensor, shape (n, d), float64
        frame : (torch.Tensor, torch.Tensor)
            :meth:`frame` of the starts and goals.
        """


class ForceToTrajectory(TrajectoryMap):
    """Canonical forces to world trajectories: the DMP rollout in the canonical frame.

    The rollout runs from 0 to the canonical goal with the force scaled by the task's
    ``s``; with ``end_correction`` the minimum-norm force change that ends it exactly on
    the canonical goal is added (its rollout is :func:`end_response`); the frame maps it
    onto the start and the goal.

    Parameters
    ----------
    dmp : DMPConfig
    task_scale : torch.Tensor, shape (K, d), float64
        The per-task, per-dimension scale ``s``.
    end_correction : bool
    """

    def __init__(self, dmp: DMPConfig, task_scale: torch.Tensor, end_correction: bool) -> None:
        super().__init__(dmp)
        self.task_scale = task_scale
        self.end_correction = end_correction

    def __call__(
        self, out: torch.Tensor, tasks: torch.Tensor, start: torch.Tensor, frame: Frame
    ) -> torch.Tensor:
        canonical_goal, matrix = frame
        y = rollout(
            out,
            torch.zeros_like(canonical_goal),
            canonical_goal,
            self.dmp,
            scale=self.task_scale[tasks],
        )
        if self.end_correction:
            response = end_response(self.dmp)
            y = y + response[:, None] * (canonical_goal - y[:, -1])[:, None]
        return start[:, None] + torch.einsum("nij,nlj->nli", matrix, y)


@lru_cache(maxsize=16)
def end_response(dmp: DMPConfig) -> torch.Tensor:
    """Rollout ``(L,)`` of the minimum-norm force that moves the end by 1 (from 0 to 0).

    The force is ``G / |G|^2`` with ``G = d y[L-1] / d f``, from the Rust adjoint (the
    same in every dimension).

    Parameters
    ----------
    dmp : DMPConfig

    Returns
    -------
    torch.Tensor, shape (L,), float64
    """
    force = torch.zeros(1, dmp.n_steps, dmp.n_dims, dtype=torch.float64, requires_grad=True)
    zero = torch.zeros(1, dmp.n_dims, dtype=torch.float64)
    with torch.enable_grad():
        rollout(force, zero, zero, dmp)[0, -1, 0].backward()
    gain = force.grad[0, :, :1].expand(-1, dmp.n_dims)
    unit = (gain / gain.square().sum(0)).unsqueeze(0).contiguous()
    with torch.no_grad():
        return rollout(unit, zero, zero, dmp)[0, :, 0]
