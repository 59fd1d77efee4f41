"""The :class:`CVAEDMP` model: a CVAE over canonical DMP forces, generation and fine-tune."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace

import numpy as np
import torch
from tqdm.auto import tqdm

from cvae_dmp._files import path_name
from cvae_dmp.data import Dataset, UnknownTaskError
from cvae_dmp.data.loaders import real_array
from cvae_dmp.dynamics import DMPConfig, inverse_dynamics, rollout
from cvae_dmp.errors import (
    ArgumentTypeError,
    ConfigError,
    DataError,
    NonFiniteError,
    OutOfRangeError,
    ShapeError,
    SingularError,
)
from cvae_dmp.model import io
from cvae_dmp.model.augment import augment, canonical_spread
from cvae_dmp.model.config import MAX_FINETUNE_STEPS, ModelConfig
from cvae_dmp.model.finetune import Box, Constraints, Obstacles, ViaPoints, finetune_decoder
from cvae_dmp.model.frame import to_canonical
from cvae_dmp.model.network import CVAE
from cvae_dmp.model.parts import (
    ForceDecoder,
    ForceToTrajectory,
    TrajectoryMap,
    force_statistics,
)

__all__ = ["CVAEDMP", "FinetuneResult", "Trajectories"]

_CHUNK = 65536  # trajectories decoded at once in generation
#: The most values (n * L * d) one generate call returns: 2 GiB of float64.
MAX_GENERATED_VALUES = 2**28


@contextmanager
def _frames_of(name: str) -> Iterator[None]:
    """Names the arguments ``name`` in the error of a singular frame (from the core)."""
    try:
        yield
    except SingularError as err:
        raise SingularError(f"{name}: {err}") from None


@dataclass(frozen=True)
class Trajectories:
    """Generated trajectories and what produced them.

    Attributes
    ----------
    positions : ndarray, shape (n, L, d)
    latents : ndarray, shape (n, latent_dim)
        The latent of each trajectory.
    tasks : tuple of str, length n
        The task of each trajectory.
    start, goal : ndarray, shape (n, d)
    context : ndarray, shape (n, C), or None
        The context each was generated for (its entries in the order of
        ``ModelConfig.context``), for a model conditioned on one.
    """

    positions: np.ndarray
    latents: np.ndarray
    tasks: tuple[str, ...]
    start: np.ndarray
    goal: np.ndarray
    context: np.ndarray | None = None

    def __len__(self) -> int:
        return self.positions.shape[0]


@dataclass(frozen=True)
class FinetuneResult:
    """The outcome of a fine-tune through via-points and around boxes.

    Attributes
    ----------
    trajectories : Trajectories
        The fine-tuned trajectories.
    initial : ndarray, shape (n, L, d)
        The untuned trajectories they started from.
    loss : ndarray, shape (n,)
        Final loss ``p1 shape + p2 end + p3 via + p4 avoid`` of each.
    via_distance : ndarray, shape (n, M)
        Distance of each via-point to its fine-tuned trajectory (to the sample at the
        given time when times were given); M = 0 without via-points.
    penetration : ndarray, shape (n, K)
        How deep the deepest sample of each trajectory lies in each of the K boxes of
        ``avoid``, grown by its margin (0: clear); K = 0 without boxes.
    converged : ndarray of bool, shape (n,)
        Whether every via-point and the end of the trajectory lie within
        ``config.finetune_tolerance`` and no sample lies deeper than that in a grown box;
        False also for a via-point out of reach.
    restarts : ndarray of int64, shape (n,)
        Recovery rounds the trajectory went through (0: its first run converged).
    """

    trajectories: Trajectories
    initial: np.ndarray
    loss: np.ndarray
    via_distance: np.ndarray
    penetration: np.ndarray
    converged: np.ndarray
    restarts: np.ndarray


#: The most the prior's ``z`` is widened by (:attr:`ModelConfig.calibrate_prior`). Digits 0
#: and 8 of the MNIST strokes need it (at 1 their generations varied a third as much as
#: their demos); the cap keeps a decoder that ignores its latent from being driven far out.
MAX_LATENT_SCALE = 4.0


class CVAEDMP:
    """Multi-task imitation: a conditional VAE over the forcing term of a DMP.

    The network learns the force in the canonical frame of the DMP (``u = S(y0, g)^{-1} f``),
    standardised per time step and dimension. A trajectory for a task, start and goal is
    the similarity transform (for the default scaling) of the rollout of a decoded force,
    scaled per task and dimension by the paper's ``s`` and, optionally, corrected by the
    minimum-norm force change that makes it end on the goal.

    Parameters
    ----------
    config : ModelConfig, optional
        Hyper-parameters; the defaults by default.
    dmp : DMPConfig, optional
        The dynamical system; by default ``DMPConfig(n_dims=d, n_steps=L)`` of the data
        (the similarity frame on the first ``min(d, 3)`` dimensions).

    Attributes
    ----------
    demonstrations : Dataset or None
        The training data set (with its context), kept and saved with the model: the robot
        layer learns the geometry of its tasks from it, and the single-demo baseline replays
        its demonstrations.
    context_widths : dict of str to int
        The width of each context entry the model is conditioned on
        (``ModelConfig.context``, in order); empty without.
    """

    def __init__(self, config: ModelConfig | None = None, dmp: DMPConfig | None = None) -> None:
        self.config = ModelConfig() if config is None else config
        self.dmp = dmp
        self.task_names: tuple[str, ...] = ()
        self.network: CVAE | None = None
        self.force_mean: torch.Tensor | None = None
        self.force_std: torch.Tensor | None = None
        self.task_scale: torch.Tensor | None = None
        self.demonstrations: Dataset | None = None
        self.latent_scale: torch.Tensor | None = None
        self.context_widths: dict[str, int] = {}
        self._generator = torch.Generator().manual_seed(self.config.seed)

    # ------------------------------------------------------------------ training

    def fit(self, dataset: Dataset, progress: bool = True) -> CVAEDMP:
        """Train on demonstrations (augmented as configured).

        Parameters
        ----------
        dataset : Dataset
            Trajectories ``(B, L, d)`` normalised as wanted (the paper: to [0, 1]); every
            task needs at least one trajectory.
        progress : bool
            Show a tqdm progress bar over the epochs.

        Returns
        -------
        CVAEDMP
            ``self``, trained.

        Raises
        ------
        ArgumentTypeError
            (a TypeError) if ``dataset`` is not a Dataset.
        DataError
            If a task has no trajectories, there is a single training sample (one
            demonstration without augmentation: the force's spread is undefined), a
            demonstration ends where it starts (a singular frame), an entry of
            ``config.context`` is missing from ``dataset.context``, or training gives a
            model that is not finite (then the model stays untrained).
        ConfigError
            If the DMP configuration does not fit the data.
        """
        _check_dataset(dataset)
        cfg = self.config
        if len(dataset) * (1 + cfg.augment_per_demo) < 2:
            raise DataError(
                "dataset: one demonstration and augment_per_demo = 0 give a single training "
                "sample, whose force spread is undefined; add demonstrations or augmentation"
            )
        dmp = self._dmp_for(dataset)
        self._check_context_entries(dataset)
        force, labels, source = self._training_samples(dataset, dmp)
        self.dmp, self.task_names = dmp, dataset.task_names
        self.demonstrations = dataset
        self.context_widths = {name: dataset.context[name].shape[1] for name in cfg.context}
        demo_context = self._context_of(dataset)
        context = None if demo_context is None else torch.cat((demo_context, demo_context[source]))
        self.force_mean, self.force_std = force_statistics(
            force, labels, len(dataset.task_names), cfg.normalise_force
        )
        x = ((force.float() - self.force_mean[labels]) / self.force_std[labels]).contiguous()
        with torch.random.fork_rng():
            torch.manual_seed(cfg.seed)
            self.network = self._new_network()
        if demo_context is not None:
            self.network.set_context_statistics(demo_context)
        self._train(x, labels, context, progress)
        self._generator = torch.Generator().manual_seed(cfg.seed)
        self.task_scale = (
            self._fit_task_scale()
            if cfg.task_scale
            else torch.ones(len(self.task_names), dmp.n_dims, dtype=torch.float64)
        )
        self.latent_scale = (
            self._fit_latent_scale(dataset)
            if cfg.calibrate_prior
            else torch.ones(len(self.task_names), dtype=torch.float64)
        )
        problem = self._problem()
        if problem is not None:
            self.network = None
            raise DataError(
                f"training gave a model that is not usable ({problem}); lower "
                f"learning_rate or check the demonstrations"
            )
        return self

    def _check_context_entries(self, dataset: Dataset) -> None:
        """Raise a DataError where ``dataset`` lacks an entry of ``config.context``."""
        missing = [name for name in self.config.context if name not in dataset.context]
        if missing:
            raise DataError(
                f"dataset: no context entries {missing} to condition on (ModelConfig.context); "
                f"it has {sorted(dataset.context)}"
            )

    def _training_samples(
        self, dataset: Dataset, dmp: DMPConfig
    ) -> tuple[torch.Tensor, torch.Tensor, np.ndarray]:
        """The demonstrations and their augmentations as canonical forces.

        Returns
        -------
        force : torch.Tensor, shape (B', L, d), float64
            The demonstrations' forces, then their augmentations'.
        labels : torch.Tensor of int64, shape (B',)
        source : ndarray of int, shape (B' - B,)
            The demonstration each augmentation was drawn from.
        """
        cfg = self.config
        samples, source = augment(
            dataset.trajectories,
            dmp,
            cfg.augment_per_demo,
            cfg.augment_k,
            np.random.default_rng(cfg.seed),
            dataset.labels,
            cfg.augment_spread,
        )
        y = torch.from_numpy(np.concatenate((dataset.trajectories, samples)))
        labels = torch.from_numpy(np.concatenate((dataset.labels, dataset.labels[source])))
        with _frames_of("dataset"):
            canonical = to_canonical(y, y[:, 0], y[:, -1], dmp)
        return self._targets(canonical, dmp), labels, source

    def add_tasks(self, dataset: Dataset, progress: bool = True) -> CVAEDMP:
        """Learn new tasks from their demonstrations without training again from scratch.

        The network's condition grows by one task column per new task (in the encoder's and
        the decoder's first layer, started at the mean of the known tasks' columns), and
        only those columns are trained, on the new tasks' demonstrations and their
        augmentations (the loss and budget of :meth:`fit`); every other weight, and the
        known tasks' statistics, scales and demonstrations, stay as they were. A known
        task's condition is zero on the new columns, so its generations do not change (up
        to the rounding of the wider matrix products). With ``normalise_force="task"``
        each new task's force is standardised by its own statistics, with ``"global"`` by
        the model's; after training, each new task's force mean is shifted so that its mean
        latent generates its demonstrations' mean force. The new tasks' prior scale is
        calibrated as :meth:`fit` does.

        Parameters
        ----------
        dataset : Dataset
            Trajectories ``(B, L, d)`` of the new tasks only, in the frame and length of the
            model's, with the context entries of its demonstrations.
        progress : bool
            Show a tqdm progress bar.

        Returns
        -------
        CVAEDMP
            ``self``, knowing ``task_names + dataset.task_names``; its ``demonstrations``
            hold both.

        Raises
        ------
        ArgumentTypeError
            If ``dataset`` is not a Dataset.
        DataError
            For a task the model already knows, a task without trajectories, demonstrations
            of another length or dimension, a context that differs from the model's
            demonstrations' (or lacks an entry of ``config.context``), a demonstration that
            ends where it starts, or training that gives a model that is not finite; the
            model is then left as it was.
        """
        self._require_fitted()
        _check_dataset(dataset)
        known = [name for name in dataset.task_names if name in self.task_names]
        if known:
            raise DataError(f"dataset: the model already has the tasks {known}")
        if (dataset.n_steps, dataset.n_dims) != (self.dmp.n_steps, self.dmp.n_dims):
            raise DataError(
                f"dataset: trajectories of L={dataset.n_steps}, d={dataset.n_dims}; the model's "
                f"are L={self.dmp.n_steps}, d={self.dmp.n_dims}"
            )
        self._check_context_entries(dataset)
        demonstrations = dataset
        if self.demonstrations is not None:
            demonstrations = self.demonstrations.joined(dataset)
        n_new = dataset.n_tasks
        force, labels, source = self._training_samples(dataset, self.dmp)
        if self.config.normalise_force == "task":
            new_mean, new_std = force_statistics(force, labels, n_new, "task")
        else:  # the known tasks' global statistics
            new_mean, new_std = (
                v[:1].expand(n_new, -1, -1) for v in (self.force_mean, self.force_std)
            )
        x = ((force.float() - new_mean[labels]) / new_std[labels]).contiguous()
        demo_context = self._context_of(dataset)
        context = None if demo_context is None else torch.cat((demo_context, demo_context[source]))
        with self._restored_on_failure():
            cfg, n_old = self.config, len(self.task_names)
            known_network, known_scale = self.network, self.task_scale
            self.task_names = self.task_names + dataset.task_names
            with torch.random.fork_rng():
                self.network = self._new_network()
            trained, frozen = _grow(known_network, self.network)
            for parameter in self.network.parameters():
                parameter.requires_grad_(any(parameter is weight for weight in trained))
            self.force_mean = torch.cat((self.force_mean, new_mean)).contiguous()
            self.force_std = torch.cat((self.force_std, new_std)).contiguous()
            self.demonstrations = demonstrations

            def restore_frozen() -> None:
                with torch.no_grad():
                    for weight, (columns, values) in zip(trained, frozen, strict=True):
                        weight[:, columns] = values

            self._train(x, labels + n_old, context, progress, trained, restore_frozen)
            self.network.requires_grad_(True)
            self.force_mean = self._recentred_mean(dataset, force[: len(dataset)], n_old)
            scale = torch.ones(n_new, self.dmp.n_dims, dtype=torch.float64)
            if cfg.task_scale:
                scale = self._fit_task_scale()[n_old:]
            self.task_scale = torch.cat((known_scale, scale))
            ones = torch.ones(n_new, dtype=torch.float64)
            self.latent_scale = torch.cat((self.latent_scale, ones))
            if cfg.calibrate_prior:
                self.latent_scale = self._fit_latent_scale(
                    demonstrations, range(n_old, n_old + n_new)
                )
            problem = self._problem()
            if problem is not None:
                raise DataError(
                    f"adding tasks gave a model that is not usable ({problem}); the model is "
                    f"unchanged; check the demonstrations"
                )
        return self

    def _recentred_mean(self, dataset: Dataset, force: torch.Tensor, n_old: int) -> torch.Tensor:
        """:attr:`force_mean` with each new task's (index ``n_old`` on) shifted so that its
        mean latent, at its demonstrations' contexts, decodes to their mean force: one task
        column alone does not fit the decoder's output to it.

        ``force`` (B, L, d) float64 are ``dataset``'s demonstrations' canonical forces.

        Returns
        -------
        torch.Tensor, shape (K, L, d), of :attr:`force_mean`'s dtype
        """
        contexts = self._context_of(dataset)
        mean = self.force_mean.clone()
        for task in range(dataset.n_tasks):
            rows = torch.from_numpy(np.flatnonzero(dataset.labels == task))
            index = n_old + task
            tasks = torch.full((len(rows),), index)
            context = None if contexts is None else contexts[rows]
            with torch.no_grad():
                decoded = self.force_decoder(
                    torch.zeros(len(rows), self.config.latent_dim), tasks, context
                )
            mean[index] += force[rows].mean(0) - decoded.mean(0)
        return mean.contiguous()

    @contextmanager
    def _restored_on_failure(self) -> Iterator[None]:
        """Puts the trained state (:data:`_TRAINED_STATE`) back where the block raises
        anything, an interrupt too: nothing half-changed is left."""
        saved = {name: getattr(self, name) for name in _TRAINED_STATE}
        try:
            yield
        except BaseException:
            for name, value in saved.items():
                setattr(self, name, value)
            raise

    def _new_network(self) -> CVAE:
        """An untrained network of the sizes of ``dmp``, ``config`` and ``task_names``."""
        dmp, cfg = self.dmp, self.config
        return CVAE(
            dmp.n_dims,
            dmp.n_steps,
            len(self.task_names),
            cfg.latent_dim,
            cfg.channels,
            cfg.encoder_hidden,
            cfg.decoder_hidden,
            sum(self.context_widths.values()),
        )

    def _context_of(self, dataset: Dataset) -> torch.Tensor | None:
        """The entries of ``config.context`` of every trajectory, shape (B, C), or None."""
        if not self.config.context:
            return None
        columns = [dataset.context[name] for name in self.config.context]
        return torch.from_numpy(np.concatenate(columns, 1))

    def _contexts(self, context: Mapping[str, object] | None, n: int) -> torch.Tensor | None:
        """``context`` (entry name to (k,) or (n, k)) as float64, shape (n, C), or None.

        Raises
        ------
        ArgumentTypeError
            For a context given to a model without one, or one that is not a mapping.
        DataError
            For a missing entry (naming the needed ones), of the wrong width or batch size
            (:class:`~cvae_dmp.ShapeError`), or not finite.
        """
        names = self.config.context
        if not names:
            if context is not None:
                raise ArgumentTypeError(
                    "context: this model is not conditioned on a context (ModelConfig.context)"
                )
            return None
        if context is None:
            raise ArgumentTypeError(
                f"context: this model is conditioned on the entries {list(names)}; give the "
                "value of each"
            )
        if not isinstance(context, Mapping):
            raise ArgumentTypeError(
                f"context: expected a mapping of the entries {list(names)} to arrays, "
                f"got {type(context).__name__}"
            )
        missing = [name for name in names if name not in context]
        if missing:
            raise DataError(f"context: missing entries {missing}; the model needs {list(names)}")
        columns = [
            _rows(f"context[{name!r}]", context[name], n, self.context_widths[name])
            for name in names
        ]
        return torch.from_numpy(np.concatenate(columns, 1))

    def _targets(self, canonical: torch.Tensor, dmp: DMPConfig) -> torch.Tensor:
        """What the network learns of canonical trajectories: here their forces.

        Parameters
        ----------
        canonical : torch.Tensor, shape (B, L, d), float64
            Trajectories in their canonical frames (start 0).
        dmp : DMPConfig

        Returns
        -------
        torch.Tensor, shape (B, L, d), float64
            The canonical forces (inverse dynamics); :meth:`trajectory` maps them back.
        """
        return torch.from_numpy(inverse_dynamics(canonical.numpy(), dmp))

    def _dmp_for(self, dataset: Dataset) -> DMPConfig:
        if self.dmp is None:
            return DMPConfig(n_dims=dataset.n_dims, n_steps=dataset.n_steps)
        if (self.dmp.n_dims, self.dmp.n_steps) != (dataset.n_dims, dataset.n_steps):
            raise ConfigError(
                f"dataset: trajectories of L={dataset.n_steps}, d={dataset.n_dims} do not fit "
                f"the DMPConfig (n_steps={self.dmp.n_steps}, n_dims={self.dmp.n_dims})"
            )
        return self.dmp

    def _train(
        self,
        x: torch.Tensor,
        labels: torch.Tensor,
        context: torch.Tensor | None,
        progress: bool,
        parameters: Sequence[torch.nn.Parameter] | None = None,
        after_step: Callable[[], None] | None = None,
    ) -> None:
        """Adam over shuffled minibatches: ``epochs`` passes, at most ``max_steps`` steps.

        ``x`` (B, L, d) normalised forces, ``labels`` (B,), ``context`` (B, C) or None;
        ``parameters`` the ones to train (all by default), ``after_step`` called after each
        step.
        """
        cfg, net = self.config, self.network
        generator = torch.Generator().manual_seed(cfg.seed)
        optimizer = torch.optim.Adam(
            net.parameters() if parameters is None else parameters,
            lr=cfg.learning_rate,
            weight_decay=cfg.weight_decay,
        )
        total = min(cfg.epochs * math.ceil(x.shape[0] / cfg.batch_size), cfg.max_steps)
        schedule = torch.optim.lr_scheduler.CosineAnnealingLR(
            optimizer, total, eta_min=0.05 * cfg.learning_rate
        )
        ramp = max(1.0, cfg.kl_anneal * total)
        bar = tqdm(total=total, desc="CVAEDMP.fit", disable=not progress, leave=False)
        step = 0
        while step < total:
            order = torch.randperm(x.shape[0], generator=generator)
            batches = order.split(cfg.batch_size)[: total - step]
            for batch in batches:
                part = None if context is None else context[batch]
                reconstruction, mean, logvar = net(x[batch], labels[batch], generator, part)
                error = (reconstruction - x[batch]).square().sum((1, 2)).mean()
                kl = 0.5 * (mean.square() + logvar.exp() - 1.0 - logvar).sum(1).mean()
                loss = error + cfg.kl_weight * min(1.0, step / ramp) * kl
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                if after_step is not None:
                    after_step()
                schedule.step()
                step += 1
            bar.update(len(batches))
            bar.set_postfix(reconstruction=f"{error.item():.3g}", kl=f"{kl.item():.3g}")
        bar.close()

    def _fit_task_scale(self) -> torch.Tensor:
        """The paper's ``s`` per task and dimension, solved exactly on the mean latent.

        In the canonical frame the end point is affine in ``s`` (``end = A + s B``, ``A``
        from ``s = 0``, ``B`` from ``s = 1``); ``s = (c - A) / B`` for the canonical goal
        ``c`` (``s = 1`` where ``B == 0``).
        """
        n_tasks, dims = len(self.task_names), self.dmp.n_dims
        tasks = torch.arange(n_tasks)
        context = None
        if self.context_widths:
            context = self.network.context_mean.expand(n_tasks, -1)
        with torch.no_grad():
            u = self.force_decoder(torch.zeros(n_tasks, self.config.latent_dim), tasks, context)
        goal, _ = self.trajectory_map.frame(torch.zeros(n_tasks, dims), torch.ones(n_tasks, dims))
        zero, one = torch.zeros(n_tasks, dims), torch.ones(n_tasks, dims)
        base = rollout(u, zero.double(), goal, self.dmp, scale=zero.double())[:, -1]
        gain = rollout(u, zero.double(), goal, self.dmp, scale=one.double())[:, -1] - base
        usable = gain != 0
        return torch.where(usable, (goal - base) / torch.where(usable, gain, 1.0), 1.0)

    def _fit_latent_scale(
        self, dataset: Dataset, tasks: Sequence[int] | None = None, n_per_demo: int = 10
    ) -> torch.Tensor:
        """Per task, the factor on the prior's ``z`` (at most :data:`MAX_LATENT_SCALE`) that
        makes the generated spread the demonstrations' own; only ``tasks`` (indices; all by
        default) are calibrated, the others keep :attr:`latent_scale` (1 before any).

        The spread (:func:`~cvae_dmp.model.augment.canonical_spread`) of ``n_per_demo``
        trajectories per demonstration, at the demonstrations' starts and goals and from a
        generator of its own (seed + 1), is compared with theirs; the factor is shrunk by
        their ratio three times (the spread is not quite linear in it), shrinking or
        widening. Tasks with a single demonstration keep 1 (their variety is the
        augmentation's, ``augment_k``).

        Returns
        -------
        torch.Tensor, shape (K,), float64
        """
        generator = torch.Generator().manual_seed(self.config.seed + 1)
        decoder, to_trajectory = self.force_decoder, self.trajectory_map
        scale = torch.ones(len(self.task_names), dtype=torch.float64)
        if tasks is not None:
            scale = self.latent_scale.clone()
        contexts = self._context_of(dataset)
        for index in range(len(self.task_names)) if tasks is None else tasks:
            rows = np.flatnonzero(dataset.labels == index)
            demos = dataset.trajectories[rows]
            wanted = canonical_spread(demos, self.dmp)
            if len(demos) < 2 or wanted == 0:
                continue
            start = torch.from_numpy(np.repeat(demos[:, 0], n_per_demo, 0))
            goal = torch.from_numpy(np.repeat(demos[:, -1], n_per_demo, 0))
            context = None
            if contexts is not None:
                context = contexts[torch.from_numpy(np.repeat(rows, n_per_demo))]
            frame, tasks = to_trajectory.frame(start, goal), torch.full((len(start),), index)
            noise = torch.randn(len(start), self.config.latent_dim, generator=generator)
            for _ in range(3):
                with torch.no_grad():
                    force = decoder(float(scale[index]) * noise, tasks, context)
                    y = to_trajectory(force, tasks, start, frame).numpy()
                got = canonical_spread(y, self.dmp)
                widened = float(scale[index]) * wanted / got if got > 0 else 1.0
                scale[index] = min(MAX_LATENT_SCALE, widened)
        return scale

    # ---------------------------------------------------------------- generation

    def _require_fitted(self) -> None:
        if self.network is None:
            raise RuntimeError("CVAEDMP: the model is not trained; call fit(dataset) or load(path)")

    def _task_index(self, task: str) -> int:
        self._require_fitted()
        if task not in self.task_names:
            raise UnknownTaskError(f"unknown task {task!r}; known tasks: {list(self.task_names)}")
        return self.task_names.index(task)

    @property
    def force_decoder(self) -> ForceDecoder:
        """The trained decoder with its de-normalisation: latents and tasks to forces."""
        self._require_fitted()
        return ForceDecoder(self.network, self.force_mean, self.force_std)

    @property
    def trajectory_map(self) -> TrajectoryMap:
        """Canonical forces to world trajectories (rollout, task scale, end correction, frame)."""
        self._require_fitted()
        return ForceToTrajectory(self.dmp, self.task_scale, self.config.end_correction)

    def _points(self, name: str, value: object, n: int) -> torch.Tensor:
        """``value`` as finite float64 points, shape (n, d)."""
        return torch.from_numpy(_rows(name, value, n, self.dmp.n_dims))

    def _batch_size(self, n: object, start: object, goal: object) -> int:
        """The number of trajectories of ``n`` and the rows of ``start`` / ``goal``."""
        if n is not None and (isinstance(n, bool) or not isinstance(n, (int, np.integer))):
            raise ArgumentTypeError(f"n: expected an integer >= 1, got {n!r}")
        shapes = [np.shape(real_array(v, name)) for name, v in (("start", start), ("goal", goal))]
        sizes = {shape[0] for shape in shapes if len(shape) == 2}
        if len(sizes) > 1:
            raise ShapeError(f"start and goal: batch sizes differ ({sorted(sizes)})")
        size = sizes.pop() if sizes else (1 if n is None else int(n))
        if n is not None and n != size:
            raise ShapeError(f"n={n} does not match the {size} starts / goals given")
        if size < 1:
            raise OutOfRangeError(f"n: must be >= 1, got {size}")
        limit = MAX_GENERATED_VALUES // (self.dmp.n_steps * self.dmp.n_dims)
        if size > limit:
            raise OutOfRangeError(
                f"n: at most {limit} trajectories of {self.dmp.n_steps} x {self.dmp.n_dims} "
                f"values per call ({MAX_GENERATED_VALUES} values), got {size}"
            )
        return size

    def latents(self, n: int, sample: bool = True) -> torch.Tensor:
        """Latents from the prior (``sample``) or its mean, shape (n, latent_dim)."""
        self._require_fitted()
        shape = (n, self.config.latent_dim)
        return torch.randn(shape, generator=self._generator) if sample else torch.zeros(shape)

    def generate(
        self,
        task: str,
        start: Sequence[float] | np.ndarray,
        goal: Sequence[float] | np.ndarray,
        n: int | None = None,
        sample: bool = True,
        context: Mapping[str, Sequence[float] | np.ndarray] | None = None,
    ) -> Trajectories:
        """A batch of trajectories of one task, in one call.

        Parameters
        ----------
        task : str
            A task name of the training data.
        start, goal : array_like, shape (d,) or (n, d)
            Start and goal of each trajectory (shared when one row is given).
        n : int, optional
            Number of trajectories; by default the rows of ``start`` / ``goal``, or 1.
        sample : bool
            Sample ``z ~ N(0, c^2 I)`` (the model's seeded generator; ``c`` the task's
            ``latent_scale``, see ``ModelConfig.calibrate_prior``); else the mean ``z = 0``.
        context : mapping of str to array_like, shape (k,) or (n, k), optional
            For a model conditioned on a context (``ModelConfig.context``): each of its
            entries, shared or per trajectory, as in the training data's ``Dataset.context``.

        Returns
        -------
        Trajectories
            ``positions`` of shape (n, L, d), starting at ``start``, ending at ``goal``.

        Raises
        ------
        UnknownTaskError
            For a task the model was not trained on.
        ArgumentTypeError
            For an ``n`` that is not an integer.
        CvaeDmpError
            For starts or goals of the wrong shape (:class:`~cvae_dmp.ShapeError`), not
            real or finite (:class:`~cvae_dmp.DataError`), equal (a singular frame), or more
            than ``MAX_GENERATED_VALUES / (L d)`` trajectories
            (:class:`~cvae_dmp.OutOfRangeError`); a context missing, given to a model without
            one, or of the wrong shape.
        """
        index = self._task_index(task)
        size = self._batch_size(n, start, goal)
        y0, g = self._points("start", start, size), self._points("goal", goal, size)
        contexts = self._contexts(context, size)
        z = self.latents(size, sample) * self.latent_scale[index].float()
        tasks = torch.full((size,), index)
        decoder, to_trajectory = self.force_decoder, self.trajectory_map
        frame = to_trajectory.frame(y0, g)
        positions = torch.empty(size, self.dmp.n_steps, self.dmp.n_dims, dtype=torch.float64)
        with torch.no_grad():
            for part in torch.arange(size).split(_CHUNK):
                part_context = None if contexts is None else contexts[part]
                force = decoder(z[part], tasks[part], part_context)
                part_frame = (frame[0][part], frame[1][part])
                positions[part] = to_trajectory(force, tasks[part], y0[part], part_frame)
        return Trajectories(
            positions.numpy(),
            z.numpy(),
            (task,) * size,
            y0.numpy(),
            g.numpy(),
            None if contexts is None else contexts.numpy(),
        )

    # ----------------------------------------------------------------- fine-tune

    def finetune(
        self,
        source: Trajectories | str | None,
        start: Sequence[float] | np.ndarray | None = None,
        goal: Sequence[float] | np.ndarray | None = None,
        via_points: Sequence[Sequence[float]] | np.ndarray = (),
        via_times: Sequence[float] | np.ndarray | None = None,
        sample: bool = False,
        steps: int | None = None,
        context: Mapping[str, Sequence[float] | np.ndarray] | None = None,
        avoid: Sequence[Box] = (),
    ) -> FinetuneResult:
        """Bend trajectories through via-points and around boxes by tuning the decoder's last
        layers.

        Each trajectory gets its own copy of the trainable layers (all but the first
        ``config.finetune_frozen``), and all are optimised together with Adam on
        ``p1 shape + p2 end + p3 via + p4 avoid``: the mean distance to the untuned
        trajectory, the distance of the end to the goal, the summed via-point distances and
        the mean depth of the samples in each box of ``avoid`` (grown by its margin; ``p4`` is
        ``config.finetune_avoid_weight``). Gradients flow through the Rust adjoints of the
        rollout, the via-point distance and the box depth. The trajectories whose
        via-points, end or penetrations are not within ``config.finetune_tolerance``
        afterwards are restarted, up to ``config.finetune_restarts`` times, with a smoothed
        via term first (:func:`cvae_dmp.model.finetune.finetune_decoder`); the result says
        per trajectory whether it converged.

        Parameters
        ----------
        source : Trajectories, str or None
            Untuned trajectories (from :meth:`generate`), a task (its trajectory is generated
            for ``start`` and ``goal``), or None to try every task and keep, per trajectory,
            the one whose fine-tune ends at the lowest loss.
        start, goal : array_like, shape (d,) or (n, d), optional
            Needed with a task or None; with Trajectories their own by default.
        via_points : array_like, shape (M, d) or (n, M, d)
            Via-points, shared or per trajectory; none where ``avoid`` is given.
        via_times : array_like, shape (M,) or (n, M), optional
            Times in ``[0, run_time]`` at which to pass the via-points; without them the
            distance is to the whole polyline.
        sample : bool
            With a task or None: sample the latent of the untuned trajectory (else ``z = 0``).
        steps : int, optional
            Adam steps of the first run (``config.finetune_steps`` by default); recovery
            round ``r`` takes ``r + 2.5`` times as many.
        context : mapping of str to array_like, optional
            With a task or None, for a model conditioned on a context: as in
            :meth:`generate`. Trajectories carry their own.
        avoid : sequence of Box
            Obstacles every trajectory keeps out of (on the first ``k`` dimensions of the
            boxes' width; the position of an ``(x, y, z, grip)`` stroke).

        Returns
        -------
        FinetuneResult
            With ``converged`` False where a trajectory still misses a via-point or its
            end, or runs into a box, after the recovery rounds (``via_distance``,
            ``penetration``).

        Raises
        ------
        UnknownTaskError
            For an unknown task (also among the tasks of ``source``).
        CvaeDmpError
            For inputs of the wrong shape (latents of another size, positions of another
            length) or not finite, via times outside the run, a via-point farther than
            ``config.max_via_distance`` from the untuned trajectory, neither a via-point nor
            a box, a box wider than the trajectories or (grown by its margin) holding a start
            or a goal, or ``steps`` outside ``[1, MAX_FINETUNE_STEPS]``.
        """
        self._require_fitted()
        steps = self.config.finetune_steps if steps is None else steps
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)):
            raise ArgumentTypeError(f"steps: expected an integer >= 1, got {steps!r}")
        if not 1 <= steps <= MAX_FINETUNE_STEPS:
            raise OutOfRangeError(
                f"steps: expected an integer in [1, {MAX_FINETUNE_STEPS}], got {steps!r}"
            )
        if isinstance(source, Trajectories):
            self._check_trajectories(source)
            initial = source
            start = source.start if start is None else start
            goal = source.goal if goal is None else goal
        else:
            if start is None or goal is None:
                raise ArgumentTypeError(
                    "start, goal: both are needed when source is a task or None"
                )
            names = self.task_names if source is None else (source,)
            parts = [
                self.generate(name, start, goal, sample=sample, context=context) for name in names
            ]
            initial = _concatenate(parts)
            start, goal = initial.start, initial.goal
        size = len(initial)
        y0, g = self._points("start", start, size), self._points("goal", goal, size)
        n_blocks = len(self.task_names) if source is None else 1
        constraints, far = self._constraints(
            via_points, via_times, avoid, initial.positions, y0, g, n_blocks
        )
        tasks = torch.tensor([self.task_names.index(t) for t in initial.tasks])
        contexts = None if initial.context is None else torch.from_numpy(initial.context)
        outcome = finetune_decoder(
            self.force_decoder,
            self.trajectory_map,
            self.config,
            torch.from_numpy(initial.latents),
            tasks,
            y0,
            g,
            torch.from_numpy(initial.positions),
            constraints,
            int(steps),
            contexts,
        )
        result = FinetuneResult(
            Trajectories(
                outcome.positions.numpy(),
                initial.latents,
                initial.tasks,
                y0.numpy(),
                g.numpy(),
                initial.context,
            ),
            initial.positions,
            np.where(far, np.inf, outcome.loss.numpy()),
            outcome.via_distance.numpy(),
            outcome.penetration.numpy(),
            outcome.converged.numpy() & ~far,
            outcome.restarts.numpy(),
        )
        return result if source is not None else _best_task(result, len(self.task_names))

    def _constraints(
        self,
        via_points: object,
        via_times: object,
        avoid: Sequence[Box],
        positions: np.ndarray,
        start: torch.Tensor,
        goal: torch.Tensor,
        n_blocks: int,
    ) -> tuple[Constraints, np.ndarray]:
        """The validated constraints of a fine-tune of ``positions`` ``(n, L, d)`` (``n_blocks``
        blocks of tasks tried in turn), and which trajectories have a via-point out of reach
        (n,)."""
        size = len(positions)
        via_points = real_array(via_points, "via_points")
        via, far = None, np.zeros(size, dtype=bool)
        if via_points.size == 0 and via_times is None and not avoid:
            raise ShapeError("via_points, avoid: expected at least one via-point or box")
        if via_points.size or via_times is not None:
            if via_times is not None:
                via_times = real_array(via_times, "via_times")
            if np.ndim(via_points) == 3:
                via_points = np.tile(via_points, (n_blocks, 1, 1))
            if via_times is not None and np.ndim(via_times) == 2:
                via_times = np.tile(via_times, (n_blocks, 1))
            via = ViaPoints.make(via_points, via_times, size, self.dmp)
            distance = via.distance(torch.from_numpy(positions)).numpy()
            far = (distance > self.config.max_via_distance).any(1)
            if far.reshape(n_blocks, -1).all(0).any():
                row = int(np.flatnonzero(far)[0])
                raise DataError(
                    f"via_points: a via-point is {distance[row].max():.3g} from the untuned "
                    f"trajectory {row % (size // n_blocks)}, out of reach "
                    f"(max_via_distance = {self.config.max_via_distance})"
                )
        obstacles = Obstacles.make(avoid, size, self.dmp) if avoid else None
        if obstacles is not None:
            for name, points in (("start", start), ("goal", goal)):
                inside = obstacles.penetration(points[:, None]) > 0
                if inside.any():
                    row, box = (int(i) for i in inside.nonzero()[0])
                    raise DataError(
                        f"avoid[{box}]: the box (grown by its margin) contains the {name} of "
                        f"trajectory {row % (size // n_blocks)}: no trajectory can clear it"
                    )
        return Constraints(via, obstacles), far

    def _check_trajectories(self, source: Trajectories) -> None:
        """Checks that ``source`` could come from :meth:`generate` of this model."""
        n, (dims, length) = len(source.tasks), (self.dmp.n_dims, self.dmp.n_steps)
        for task in source.tasks:
            self._task_index(task)
        shapes = {
            "positions": (n, length, dims),
            "latents": (n, self.config.latent_dim),
        }
        if self.context_widths:
            shapes["context"] = (n, sum(self.context_widths.values()))
        elif source.context is not None:
            raise ArgumentTypeError(
                "source.context: this model is not conditioned on a context (ModelConfig.context)"
            )
        for name, shape in shapes.items():
            array = real_array(getattr(source, name), f"source.{name}")
            if array.shape != shape:
                raise ShapeError(
                    f"source.{name}: expected shape {shape} for this model, got {array.shape}"
                )
            if not np.isfinite(array).all():
                raise NonFiniteError(f"source.{name}: contains NaN or infinite values")

    def _problem(self) -> str | None:
        """What makes the trained state unusable (shapes, NaN, infinities), or None."""
        dmp, n_tasks = self.dmp, len(self.task_names)
        expected = {
            "force_mean": (n_tasks, dmp.n_steps, dmp.n_dims),
            "force_std": (n_tasks, dmp.n_steps, dmp.n_dims),
            "task_scale": (n_tasks, dmp.n_dims),
            "latent_scale": (n_tasks,),
        }
        for name, shape in expected.items():
            value = getattr(self, name)
            if not isinstance(value, torch.Tensor) or not value.is_floating_point():
                return f"{name} is a {type(value).__name__}, not a float tensor"
            if tuple(value.shape) != shape:
                return f"{name} has shape {tuple(value.shape)}, expected {shape}"
            if not torch.isfinite(value).all():
                return f"{name} holds NaN or infinite values"
        for name in ("force_std", "latent_scale"):
            if not (getattr(self, name) > 0).all():
                return f"{name} is not positive"
        demos = self.demonstrations
        if demos is not None and (demos.n_steps, demos.n_dims) != (dmp.n_steps, dmp.n_dims):
            return (
                f"the demonstrations have (L, d) = {(demos.n_steps, demos.n_dims)}, the "
                f"configuration {(dmp.n_steps, dmp.n_dims)}"
            )
        for key, tensor in self.network.state_dict().items():
            if tensor.is_floating_point() and not torch.isfinite(tensor).all():
                return f"network weight {key} holds NaN or infinite values"
        return None

    # ---------------------------------------------------------------- save / load

    def save(self, path: str | os.PathLike) -> None:
        """Write the model (weights, configs, normalisation, task names) to one file, atomically.

        Parameters
        ----------
        path : str or os.PathLike

        Raises
        ------
        DataError
            If the model is not usable (NaN or infinite weights or statistics): it is not
            saved.
        OSError
            If the file cannot be written; the message names ``path``.
        """
        self._require_fitted()
        problem = self._problem()
        if problem is not None:
            raise DataError(f"{os.fspath(path)}: not saving a model that is not usable ({problem})")
        io.save_model(
            path,
            {
                "model_config": self.config.to_dict(),
                "dmp_config": self.dmp.to_dict(),
                "task_names": list(self.task_names),
                "state_dict": self.network.state_dict(),
                "force_mean": self.force_mean,
                "force_std": self.force_std,
                "task_scale": self.task_scale,
                "demonstrations": _demonstrations_content(self.demonstrations),
                "latent_scale": self.latent_scale,
                "context_widths": dict(self.context_widths),
            },
        )

    @classmethod
    def load(cls, path: str | os.PathLike) -> CVAEDMP:
        """Read a model written by :meth:`save`.

        Parameters
        ----------
        path : str or os.PathLike

        Returns
        -------
        CVAEDMP

        Raises
        ------
        ModelFileError
            (a :class:`~cvae_dmp.CvaeDmpError`) if the file is missing, truncated, not a
            model or of another format version, or its content is inconsistent: configs
            out of their domain (sizes above their caps, unstable), task names that are not
            distinct strings, weights whose shapes differ from the configuration's (checked
            before anything is allocated), statistics of the wrong shape, type or not finite.
        """
        name = path_name(path)
        content = io.load_model(name)

        def inconsistent(reason: object) -> io.ModelFileError:
            return io.ModelFileError(f"{name}: inconsistent model content ({reason})")

        try:
            model = cls(
                ModelConfig.from_dict(content["model_config"]), DMPConfig(**content["dmp_config"])
            )
            names = content["task_names"]
            if not isinstance(names, list) or not names:
                raise inconsistent("task_names is not a non-empty list")
            if not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
                raise inconsistent(f"task_names must be distinct non-empty str, got {names}")
            model.task_names = tuple(names)
            widths = content.get("context_widths", {})
            if not isinstance(widths, dict) or list(widths) != list(model.config.context):
                raise inconsistent(
                    f"context_widths {widths!r} do not name the configuration's context "
                    f"{list(model.config.context)}"
                )
            if not all(
                isinstance(w, int) and not isinstance(w, bool) and w > 0 for w in widths.values()
            ):
                raise inconsistent(f"context_widths must be positive integers, got {widths}")
            model.context_widths = dict(widths)
            with torch.device("meta"):
                wanted = {k: tuple(v.shape) for k, v in model._new_network().state_dict().items()}
            state = content["state_dict"]
            stored = {k: tuple(getattr(v, "shape", ())) for k, v in dict(state).items()}
            if stored != wanted:
                raise inconsistent("state_dict does not match the configuration's network")
            model.network = model._new_network()
            model.network.load_state_dict(state)
            model.force_mean, model.force_std = (
                _per_task(content[key], content["version"], len(names))
                for key in ("force_mean", "force_std")
            )
            model.task_scale = content["task_scale"]
            model.demonstrations = _demonstrations_of(content.get("demonstrations"))
            model.latent_scale = content.get(
                "latent_scale", torch.ones(len(model.task_names), dtype=torch.float64)
            )
        except io.ModelFileError:
            raise
        except (KeyError, TypeError, ValueError, RuntimeError, AttributeError) as err:
            raise inconsistent(err) from None
        problem = model._problem()
        if problem is not None:
            raise inconsistent(problem)
        return model

    def with_config(self, **changes: object) -> CVAEDMP:
        """A copy sharing the trained network, with some ``ModelConfig`` fields changed.

        Only fields used after training (fine-tune, end correction) make a difference.

        Returns
        -------
        CVAEDMP

        Raises
        ------
        ConfigError
            For a change of ``context``, which the trained network fixes.
        """
        if "context" in changes and tuple(changes["context"]) != self.config.context:
            raise ConfigError("with_config: context is fixed by the trained network; retrain")
        other = type(self)(replace(self.config, **changes), self.dmp)
        for name in (*_TRAINED_STATE, "context_widths"):
            setattr(other, name, getattr(self, name))
        return other


def _check_dataset(dataset: object) -> None:
    """Raise ArgumentTypeError for what is not a Dataset, DataError for a task of it
    without trajectories."""
    if not isinstance(dataset, Dataset):
        raise ArgumentTypeError(
            f"dataset: expected a cvae_dmp.Dataset, got {type(dataset).__name__}"
        )
    counts = np.bincount(dataset.labels, minlength=dataset.n_tasks)
    if (counts == 0).any():
        empty = [dataset.task_names[i] for i in np.flatnonzero(counts == 0)]
        raise DataError(f"dataset: tasks {empty} have no trajectories")


#: The trained state beside the configs (what :meth:`CVAEDMP.add_tasks` changes, and
#: restores where it fails).
_TRAINED_STATE = (
    "task_names",
    "network",
    "force_mean",
    "force_std",
    "task_scale",
    "latent_scale",
    "demonstrations",
)


def _grow(
    network: CVAE, grown: CVAE
) -> tuple[list[torch.nn.Parameter], list[tuple[torch.Tensor, torch.Tensor]]]:
    """Load ``network``'s weights into ``grown``, a network of the same sizes conditioned on
    more tasks: the new task columns of the encoder's and the decoder's first layer start
    at the mean of the known tasks' columns.

    Returns
    -------
    trained : list of torch.nn.Parameter
        ``grown``'s two first-layer weights, which hold the new columns.
    frozen : list of (torch.Tensor, torch.Tensor)
        Per weight of ``trained``, the indices of its other columns and their values.
    """
    n_old, n_new = network.n_tasks, grown.n_tasks - network.n_tasks
    state = network.state_dict()
    features = state["encoder.fc.0.weight"].shape[1] - n_old - network.context_dim
    frozen = []
    for name, begin in (
        ("encoder.fc.0.weight", features),
        ("decoder.layers.0.weight", network.latent_dim),
    ):
        old, end = state[name], begin + n_old
        new = old[:, begin:end].mean(1, keepdim=True).expand(-1, n_new)
        state[name] = torch.cat((old[:, :end], new, old[:, end:]), 1)
        kept = torch.cat((torch.arange(end), torch.arange(end + n_new, state[name].shape[1])))
        frozen.append((kept, state[name][:, kept].clone()))
    grown.load_state_dict(state)
    return [grown.encoder.fc[0].weight, grown.decoder.layers[0].weight], frozen


def _per_task(statistic: object, version: int, n_tasks: int) -> object:
    """A force statistic of a model file as (K, L, d): version 1 stored one (L, d) for all."""
    if version == 1 and isinstance(statistic, torch.Tensor) and statistic.dim() == 2:
        return statistic.expand(n_tasks, -1, -1).contiguous()
    return statistic


def _rows(name: str, value: object, n: int, width: int) -> np.ndarray:
    """``value``, shape (width,) shared or (n, width), as finite float64 rows (n, width).

    Raises
    ------
    CvaeDmpError
        Naming ``name``: not real (:class:`~cvae_dmp.DataError`), of another shape
        (:class:`~cvae_dmp.ShapeError`) or not finite (:class:`~cvae_dmp.NonFiniteError`).
    """
    array = real_array(value, name).astype(np.float64)
    if array.shape == (width,):
        array = np.tile(array, (n, 1))
    if array.shape != (n, width):
        raise ShapeError(f"{name}: expected shape ({width},) or ({n}, {width}), got {array.shape}")
    if not np.isfinite(array).all():
        raise NonFiniteError(f"{name}: contains NaN or infinite values")
    return np.ascontiguousarray(array)


def _demonstrations_content(dataset: Dataset | None) -> dict[str, object] | None:
    """The training demonstrations as plain tensors and lists, for the model file."""
    if dataset is None:
        return None
    return {
        "trajectories": torch.from_numpy(np.array(dataset.trajectories)),
        "labels": torch.from_numpy(np.array(dataset.labels)),
        "task_names": list(dataset.task_names),
        "context": {k: torch.from_numpy(np.array(v)) for k, v in dataset.context.items()},
    }


def _demonstrations_of(content: dict[str, object] | None) -> Dataset | None:
    """The inverse of :func:`_demonstrations_content` (files before it have none)."""
    if content is None:
        return None
    if not isinstance(content, dict):
        raise TypeError(f"demonstrations is a {type(content).__name__}, not a dict")
    arrays = {"trajectories": content["trajectories"], "labels": content["labels"]}
    context = content["context"]
    if not isinstance(context, dict):
        raise TypeError(f"demonstrations context is a {type(context).__name__}, not a dict")
    for name, value in {**arrays, **context}.items():
        if not isinstance(value, torch.Tensor):
            raise TypeError(f"demonstrations {name} is a {type(value).__name__}, not a tensor")
    return Dataset(
        arrays["trajectories"].numpy(),
        arrays["labels"].numpy(),
        tuple(content["task_names"]),
        {k: v.numpy() for k, v in context.items()},
    )


def _concatenate(parts: Sequence[Trajectories]) -> Trajectories:
    contexts = [p.context for p in parts]
    return Trajectories(
        *(np.concatenate([getattr(p, f) for p in parts]) for f in ("positions", "latents")),
        tuple(t for p in parts for t in p.tasks),
        *(np.concatenate([getattr(p, f) for p in parts]) for f in ("start", "goal")),
        None if contexts[0] is None else np.concatenate(contexts),
    )


def _best_task(result: FinetuneResult, n_tasks: int) -> FinetuneResult:
    """Per trajectory, the task (of ``n_tasks`` blocks of equal size) with the lowest loss
    among the converged ones (among all where none converged)."""
    size = len(result.loss) // n_tasks
    missed = ~result.converged.reshape(n_tasks, size)
    best = np.lexsort((result.loss.reshape(n_tasks, size), missed), axis=0)[0]
    best = best * size + np.arange(size)
    t = result.trajectories
    return FinetuneResult(
        Trajectories(
            t.positions[best],
            t.latents[best],
            tuple(t.tasks[i] for i in best),
            t.start[best],
            t.goal[best],
            None if t.context is None else t.context[best],
        ),
        result.initial[best],
        result.loss[best],
        result.via_distance[best],
        result.penetration[best],
        result.converged[best],
        result.restarts[best],
    )
