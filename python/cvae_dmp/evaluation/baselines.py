"""Baselines of the evaluation protocol, run on the same goals and via-points as CVAEDMP.

- :class:`PointsCVAEBaseline` (``"points_cvae"``): the same CVAE (encoder, decoder, latent,
  training, augmented data) over the trajectory points in the canonical frame instead of
  the DMP force, mapped onto a start and goal by the same frame; no dynamical system, so
  no end correction. Fine-tuned like CVAEDMP (the decoder's last layer, same loss).
- :class:`SingleDemoDMP` (``"single_demo_dmp"``): one DMP per task, the basis weights of the
  task's first demonstration, rolled out for the new start and goal; fine-tuned by Adam on
  the same loss over its weights, through the differentiable forcing and rollout.
- :class:`ProMPBaseline` (``"promp"``): a ProMP per task (``movement_primitives``) learned
  from all its demonstrations and conditioned on the start, the goal and, for the
  fine-tune, the via-point (at the time of the nearest sample of the untuned trajectory).
"""

from __future__ import annotations

import abc
import importlib.util
from typing import Any, ClassVar

import numpy as np
import torch

from cvae_dmp.data import Dataset, UnknownTaskError
from cvae_dmp.dynamics import DMPConfig, fit_weights, forcing, rollout
from cvae_dmp.model import CVAEDMP, ModelConfig, Trajectories
from cvae_dmp.model.finetune import Constraints, ViaPoints, finetune_loss, minimise
from cvae_dmp.model.parts import Frame, TrajectoryMap

__all__ = [
    "BASELINES",
    "Baseline",
    "PointsCVAE",
    "PointsCVAEBaseline",
    "PointsToTrajectory",
    "ProMPBaseline",
    "SingleDemoDMP",
    "make_baselines",
    "promp_available",
]


def _untrained(name: str) -> RuntimeError:
    return RuntimeError(f"{name}: the baseline is not fitted; call fit(dataset) first")


class Baseline(abc.ABC):
    """A method that, like CVAEDMP, generates a task's trajectory for a start and a goal and
    bends it through via-points.

    Subclasses set :attr:`name` and :attr:`note` and implement the three methods.
    """

    #: The key of the baseline in reports.
    name: ClassVar[str]
    #: One line on what the baseline is, for reports.
    note: ClassVar[str]

    @abc.abstractmethod
    def fit(self, dataset: Dataset) -> Baseline:
        """Learn every task of ``dataset`` (trajectories ``(B, L, d)``); returns ``self``."""

    @abc.abstractmethod
    def generate(
        self, task: str, start: np.ndarray, goal: np.ndarray, sample: bool = False
    ) -> Trajectories:
        """Trajectories of ``task`` from ``start`` to ``goal``.

        Parameters
        ----------
        task : str
        start, goal : ndarray, shape (n, d)
        sample : bool
            Draw from the method's distribution (where it has one) instead of its mean.

        Returns
        -------
        Trajectories
            ``positions`` of shape (n, L, d).
        """

    @abc.abstractmethod
    def finetune(self, initial: Trajectories, via: np.ndarray) -> np.ndarray:
        """Bend :meth:`generate`'s trajectories through via-points.

        Parameters
        ----------
        initial : Trajectories
            The untuned trajectories, n of them.
        via : ndarray, shape (n, M, d)

        Returns
        -------
        ndarray, shape (n, L, d)
        """


# ------------------------------------------------------------------- points CVAE


class PointsCVAE(CVAEDMP):
    """CVAEDMP's network, training and fine-tune over canonical trajectory points.

    The decoder outputs the trajectory itself in the canonical frame (start 0), standardised
    per sample and dimension like CVAEDMP's force; a start and goal map it to the world by
    the frame ``S(y0, g)``. Nothing makes the end land on the goal but the data (all
    canonical demonstrations end at the same canonical goal for ``"similarity"`` scaling).
    """

    def _targets(self, canonical: torch.Tensor, dmp: DMPConfig) -> torch.Tensor:
        """The canonical positions themselves, shape (B, L, d)."""
        return canonical

    @property
    def trajectory_map(self) -> TrajectoryMap:
        """Canonical points to world trajectories, ``y0 + S p``."""
        self._require_fitted()
        return PointsToTrajectory(self.dmp)


class PointsToTrajectory(TrajectoryMap):
    """World trajectories ``y0 + S p`` of canonical points ``p`` (no dynamical system).

    Parameters
    ----------
    dmp : DMPConfig
        Its ``scaling`` sets the frame ``S``.
    """

    def __call__(
        self, out: torch.Tensor, tasks: torch.Tensor, start: torch.Tensor, frame: Frame
    ) -> torch.Tensor:
        """``y0 + S p`` for the points ``out`` ``(n, L, d)``; ``tasks`` is unused."""
        return start[:, None] + torch.einsum("nij,nlj->nli", frame[1], out)


class PointsCVAEBaseline(Baseline):
    """The ``"points_cvae"`` baseline: :class:`PointsCVAE` with CVAEDMP's settings.

    Parameters
    ----------
    config : ModelConfig, optional
        The same configuration as the CVAEDMP it is compared with (``task_scale`` and
        ``end_correction`` have no effect).
    dmp : DMPConfig, optional
        Only its ``scaling`` (the frame) and sizes are used.
    """

    name = "points_cvae"
    note = "CVAE over canonical trajectory points (no dynamical system), fine-tuned the same way"

    def __init__(self, config: ModelConfig | None = None, dmp: DMPConfig | None = None) -> None:
        self.model = PointsCVAE(config, dmp)

    def fit(self, dataset: Dataset) -> PointsCVAEBaseline:
        self.model.fit(dataset, progress=False)
        return self

    def generate(
        self, task: str, start: np.ndarray, goal: np.ndarray, sample: bool = False
    ) -> Trajectories:
        return self.model.generate(task, start, goal, sample=sample)

    def finetune(self, initial: Trajectories, via: np.ndarray) -> np.ndarray:
        return self.model.finetune(initial, via_points=via).trajectories.positions


# --------------------------------------------------------------- single-demo DMP


def _no_latents(positions: np.ndarray, task: str, start: np.ndarray, goal: np.ndarray):
    """Trajectories of a method without latents (``latents`` of shape (n, 0))."""
    n = positions.shape[0]
    return Trajectories(positions, np.zeros((n, 0)), (task,) * n, start, goal)


class SingleDemoDMP(Baseline):
    """The ``"single_demo_dmp"`` baseline: the first demonstration of each task as a DMP.

    Parameters
    ----------
    dmp : DMPConfig, optional
        The dynamical system; ``DMPConfig(n_dims=d, n_steps=L)`` of the data by default
        (the default similarity frame, as CVAEDMP).
    config : ModelConfig, optional
        Its ``finetune_weights``, ``finetune_steps`` and ``finetune_lr`` set the fine-tune;
        the learning rate is relative to the RMS of each trajectory's weights.
    """

    name = "single_demo_dmp"
    note = "one DMP per task (its first demonstration), fine-tuned on its basis weights"

    def __init__(self, dmp: DMPConfig | None = None, config: ModelConfig | None = None) -> None:
        self.dmp = dmp
        self.config = ModelConfig() if config is None else config
        self.weights: dict[str, np.ndarray] = {}

    def fit(self, dataset: Dataset) -> SingleDemoDMP:
        if self.dmp is None:
            self.dmp = DMPConfig(n_dims=dataset.n_dims, n_steps=dataset.n_steps)
        first = {name: dataset.of_task(name)[:1] for name in dataset.task_names}
        self.weights = {name: fit_weights(demo, self.dmp)[0] for name, demo in first.items()}
        return self

    def _weights(self, task: str, n: int) -> np.ndarray:
        if not self.weights:
            raise _untrained(self.name)
        if task not in self.weights:
            raise UnknownTaskError(f"unknown task {task!r}; known tasks: {list(self.weights)}")
        return np.repeat(self.weights[task][None], n, 0)

    def generate(
        self, task: str, start: np.ndarray, goal: np.ndarray, sample: bool = False
    ) -> Trajectories:
        """The DMP's rollout (deterministic: ``sample`` has no effect)."""
        weights = self._weights(task, len(start))
        positions = rollout(forcing(weights, self.dmp, start, goal), start, goal, self.dmp)
        return _no_latents(positions, task, start, goal)

    def finetune(self, initial: Trajectories, via: np.ndarray) -> np.ndarray:
        cfg = self.config
        base = torch.from_numpy(self._weights(initial.tasks[0], len(initial)))
        unit = base.square().mean((1, 2), keepdim=True).sqrt()
        delta = torch.zeros_like(base, requires_grad=True)
        y0, goal = torch.from_numpy(initial.start), torch.from_numpy(initial.goal)
        reference = torch.from_numpy(initial.positions)
        points = Constraints(ViaPoints.make(via, None, len(initial), self.dmp), None)
        weights = (*cfg.finetune_weights, cfg.finetune_avoid_weight)

        def positions() -> torch.Tensor:
            force = forcing(base + unit * delta, self.dmp, y0, goal)
            return rollout(force, y0, goal, self.dmp)

        minimise(
            [delta],
            lambda: finetune_loss(positions(), reference, goal, points, weights),
            cfg.finetune_steps,
            cfg.finetune_lr,
        )
        with torch.no_grad():
            return positions().numpy()


# ------------------------------------------------------------------------ ProMP


def promp_available() -> bool:
    """Whether ``movement_primitives`` (for :class:`ProMPBaseline`) is installed."""
    return importlib.util.find_spec("movement_primitives") is not None


class ProMPBaseline(Baseline):
    """The ``"promp"`` baseline: ``movement_primitives.promp.ProMP`` per task.

    Learned by the package's EM (``imitate``) from all demonstrations of a task; a start
    and goal condition it at ``t = 0`` and ``t = 1``, a via-point additionally at the time of
    the untuned trajectory's sample nearest to it. ``generate`` returns the conditional mean
    (or samples of the conditional distribution).

    Parameters
    ----------
    n_weights_per_dim : int
        Radial basis functions per dimension.
    noise : float
        Standard deviation of the conditioning observations (normalised units).
    prior : float
        Variance added to the diagonal of the learned weight covariance, so that the
        conditioning can move every weight (with few demonstrations, or demonstrations
        that all end at the same point, the covariance is singular).
    seed : int
        Seed of the samples.
    """

    name = "promp"
    note = "ProMP (movement_primitives) conditioned on start, goal and via-point"

    def __init__(
        self, n_weights_per_dim: int = 20, noise: float = 1e-4, prior: float = 1e-2, seed: int = 0
    ) -> None:
        self.n_weights_per_dim = n_weights_per_dim
        self.noise = noise
        self.prior = prior
        self.rng = np.random.default_rng(seed)
        self.promps: dict[str, Any] = {}
        self.times = np.zeros(0)

    def fit(self, dataset: Dataset) -> ProMPBaseline:
        """Fit one ProMP per task.

        Raises
        ------
        ImportError
            Naming ``movement_primitives`` if it is not installed.
        """
        from movement_primitives.promp import ProMP

        self.times = np.linspace(0.0, 1.0, dataset.n_steps)
        self.promps = {}
        for name in dataset.task_names:
            demos = dataset.of_task(name)
            promp = ProMP(dataset.n_dims, self.n_weights_per_dim)
            promp.imitate(np.tile(self.times, (len(demos), 1)), demos)
            covariance = promp.weight_cov + self.prior * np.eye(promp.n_weights)
            self.promps[name] = promp.from_weight_distribution(promp.weight_mean, covariance)
        return self

    def _conditioned(self, task: str, points: np.ndarray, times: np.ndarray) -> Any:
        if not self.promps:
            raise _untrained(self.name)
        if task not in self.promps:
            raise UnknownTaskError(f"unknown task {task!r}; known tasks: {list(self.promps)}")
        promp = self.promps[task]
        covariance = self.noise**2 * np.eye(points.shape[1])
        for point, t in zip(points, times, strict=True):
            promp = promp.condition_position(point, covariance, t=t)
        return promp

    def _output(self, promp: Any, sample: bool) -> np.ndarray:
        if sample:
            return promp.sample_trajectories(self.times, 1, self.rng)[0]
        return promp.mean_trajectory(self.times)

    def generate(
        self, task: str, start: np.ndarray, goal: np.ndarray, sample: bool = False
    ) -> Trajectories:
        positions = np.stack(
            [
                self._output(
                    self._conditioned(task, np.stack((y0, g)), np.array([0.0, 1.0])), sample
                )
                for y0, g in zip(start, goal, strict=True)
            ]
        )
        return _no_latents(positions, task, start, goal)

    def finetune(self, initial: Trajectories, via: np.ndarray) -> np.ndarray:
        out = []
        for y, y0, g, points in zip(
            initial.positions, initial.start, initial.goal, via, strict=True
        ):
            nearest = np.linalg.norm(y[None] - points[:, None], axis=2).argmin(1)
            times = np.concatenate(([0.0, 1.0], self.times[nearest]))
            promp = self._conditioned(initial.tasks[0], np.concatenate(([y0, g], points)), times)
            out.append(promp.mean_trajectory(self.times))
        return np.stack(out)


# ---------------------------------------------------------------------- registry

#: Names of the baselines, in report order.
BASELINES: tuple[str, ...] = (
    PointsCVAEBaseline.name,
    SingleDemoDMP.name,
    ProMPBaseline.name,
)


def make_baselines(
    names: tuple[str, ...] = BASELINES,
    config: ModelConfig | None = None,
    dmp: DMPConfig | None = None,
) -> tuple[list[Baseline], list[str]]:
    """Unfitted baselines by name, with the settings of the CVAEDMP they are compared with.

    Parameters
    ----------
    names : tuple of str
        Among :data:`BASELINES`.
    config : ModelConfig, optional
    dmp : DMPConfig, optional

    Returns
    -------
    baselines : list of Baseline
    notes : list of str
        Why a requested baseline was left out (``"promp"`` without ``movement_primitives``).

    Raises
    ------
    ValueError
        For an unknown name.
    """
    unknown = sorted(set(names) - set(BASELINES))
    if unknown:
        raise ValueError(f"unknown baselines {unknown}; known: {list(BASELINES)}")
    baselines: list[Baseline] = []
    notes: list[str] = []
    for name in names:
        if name == PointsCVAEBaseline.name:
            baselines.append(PointsCVAEBaseline(config, dmp))
        elif name == SingleDemoDMP.name:
            baselines.append(SingleDemoDMP(dmp, config))
        elif promp_available():
            baselines.append(ProMPBaseline())
        else:
            notes.append("promp skipped: movement_primitives is not installed")
    return baselines, notes
