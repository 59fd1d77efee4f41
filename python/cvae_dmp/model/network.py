"""The torch modules of the CVAE over (normalised, canonical) DMP forces.

Encoder and decoder are conditioned on the task (one-hot) and, where the model was trained
with one, a context vector per trajectory (standardised by the statistics the network holds).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

import torch
from torch import nn

__all__ = ["CVAE", "Decoder", "Encoder"]


class Encoder(nn.Module):
    """1D-CNN and fully connected layers from a force and its condition to ``q(z | F, c)``.

    Parameters
    ----------
    n_dims, n_steps : int
        Force shape ``(L, d)``.
    n_conditions : int
        Width of the condition (K tasks one-hot, then the context).
    latent_dim : int
    channels : sequence of int
        Output channels of the stride-2 convolutions (kernel 5).
    hidden : int
        Width of the fully connected layer.
    """

    def __init__(
        self,
        n_dims: int,
        n_steps: int,
        n_conditions: int,
        latent_dim: int,
        channels: Sequence[int],
        hidden: int,
    ) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width, length = n_dims, n_steps
        for out in channels:
            layers += [nn.Conv1d(width, out, 5, stride=2, padding=2), nn.ReLU()]
            width, length = out, (length - 1) // 2 + 1
        self.conv = nn.Sequential(*layers, nn.Flatten())
        self.fc = nn.Sequential(nn.Linear(width * length + n_conditions, hidden), nn.ReLU())
        self.head = nn.Linear(hidden, 2 * latent_dim)

    def forward(
        self, force: torch.Tensor, condition: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Posterior mean and log-variance.

        Parameters
        ----------
        force : torch.Tensor, shape (B, L, d)
        condition : torch.Tensor, shape (B, n_conditions)

        Returns
        -------
        mean, logvar : torch.Tensor, shape (B, latent_dim)
        """
        features = self.conv(force.transpose(1, 2))
        mean, logvar = self.head(self.fc(torch.cat((features, condition), 1))).chunk(2, 1)
        return mean, logvar


class Decoder(nn.Module):
    """Fully connected layers from ``(z, condition)`` to a force; ReLU between layers.

    Parameters
    ----------
    n_dims, n_steps : int
        Force shape ``(L, d)``.
    n_conditions : int
        Width of the condition.
    latent_dim : int
    hidden : sequence of int
        Widths of the hidden layers (the paper: two, so three layers in all).
    """

    def __init__(
        self, n_dims: int, n_steps: int, n_conditions: int, latent_dim: int, hidden: Sequence[int]
    ) -> None:
        super().__init__()
        widths = [latent_dim + n_conditions, *hidden, n_dims * n_steps]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in pairwise(widths))
        self.shape = (n_steps, n_dims)

    def features(self, z: torch.Tensor, condition: torch.Tensor, n_layers: int) -> torch.Tensor:
        """The activations after the first ``n_layers`` layers (ReLU applied).

        Parameters
        ----------
        z : torch.Tensor, shape (B, latent_dim)
        condition : torch.Tensor, shape (B, n_conditions)
        n_layers : int
            Layers to apply, ``0 <= n_layers < len(self.layers)``.

        Returns
        -------
        torch.Tensor, shape (B, width)
        """
        h = torch.cat((z, condition), 1)
        for layer in self.layers[:n_layers]:
            h = torch.relu(layer(h))
        return h

    def forward(self, z: torch.Tensor, condition: torch.Tensor) -> torch.Tensor:
        """The normalised force.

        Parameters
        ----------
        z : torch.Tensor, shape (B, latent_dim)
        condition : torch.Tensor, shape (B, n_conditions)

        Returns
        -------
        torch.Tensor, shape (B, L, d)
        """
        h = self.features(z, condition, len(self.layers) - 1)
        return self.layers[-1](h).reshape(-1, *self.shape)


class CVAE(nn.Module):
    """Encoder and decoder of the conditional VAE.

    Parameters
    ----------
    n_dims, n_steps, n_tasks, latent_dim : int
    channels : sequence of int
        Encoder convolution channels.
    encoder_hidden : int
        Encoder fully connected width.
    decoder_hidden : sequence of int
        Decoder hidden widths.
    context_dim : int
        Width C of the context the condition carries besides the task (0: the task alone).

    Attributes
    ----------
    context_mean, context_std : torch.Tensor, shape (C,), float32
        Buffers (saved with the weights where ``C > 0``) that standardise the context; set
        them from the training contexts before training (:meth:`set_context_statistics`).
    """

    def __init__(
        self,
        n_dims: int,
        n_steps: int,
        n_tasks: int,
        latent_dim: int,
        channels: Sequence[int],
        encoder_hidden: int,
        decoder_hidden: Sequence[int],
        context_dim: int = 0,
    ) -> None:
        super().__init__()
        self.n_tasks = n_tasks
        self.latent_dim = latent_dim
        self.context_dim = context_dim
        width = n_tasks + context_dim
        self.encoder = Encoder(n_dims, n_steps, width, latent_dim, channels, encoder_hidden)
        self.decoder = Decoder(n_dims, n_steps, width, latent_dim, decoder_hidden)
        # Saved with the weights only where there is a context: files of models without one
        # keep the paper's layout.
        saved = context_dim > 0
        self.register_buffer("context_mean", torch.zeros(context_dim), persistent=saved)
        self.register_buffer("context_std", torch.ones(context_dim), persistent=saved)

    def set_context_statistics(self, contexts: torch.Tensor) -> None:
        """Standardise the context by the mean and spread of ``contexts`` (B, C).

        A column that does not vary keeps a unit spread (it only shifts the condition).
        """
        spread = contexts.double().std(0) if len(contexts) > 1 else torch.ones(self.context_dim)
        self.context_mean.copy_(contexts.double().mean(0))
        self.context_std.copy_(torch.where(spread > 0, spread, 1.0))

    def condition(self, tasks: torch.Tensor, context: torch.Tensor | None = None) -> torch.Tensor:
        """The condition of task indices ``(B,)`` and contexts ``(B, C)``: shape (B, K + C).

        The one-hot task, then the standardised context (none where ``C == 0``).
        """
        one_hot = nn.functional.one_hot(tasks, self.n_tasks).float()
        if self.context_dim == 0:
            return one_hot
        scaled = (context.float() - self.context_mean) / self.context_std
        return torch.cat((one_hot, scaled), 1)

    def forward(
        self,
        force: torch.Tensor,
        tasks: torch.Tensor,
        generator: torch.Generator | None = None,
        context: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Reconstruction through one reparameterised sample.

        Parameters
        ----------
        force : torch.Tensor, shape (B, L, d)
            Normalised forces.
        tasks : torch.Tensor of int64, shape (B,)
        generator : torch.Generator, optional
            Source of the latent noise.
        context : torch.Tensor, shape (B, C), optional
            Needed where ``context_dim > 0``.

        Returns
        -------
        reconstruction : torch.Tensor, shape (B, L, d)
        mean, logvar : torch.Tensor, shape (B, latent_dim)
        """
        condition = self.condition(tasks, context)
        mean, logvar = self.encoder(force, condition)
        noise = torch.randn(mean.shape, generator=generator)
        z = mean + torch.exp(0.5 * logvar) * noise
        return self.decoder(z, condition), mean, logvar
