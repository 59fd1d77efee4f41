"""The configuration of the discrete dynamical system (see ``docs/dynamics.md``)."""

from __future__ import annotations

import operator
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Literal

import numpy as np

from cvae_dmp import _core
from cvae_dmp.errors import ArgumentTypeError, ConfigError, shown

Scaling = Literal["none", "paper", "similarity", "upright"]

SCALINGS: tuple[str, ...] = ("none", "paper", "similarity", "upright")


@dataclass(frozen=True)
class DMPConfig:
    """Parameters of the discrete DMP, validated at construction.

    Parameters
    ----------
    n_dims : int
        Dimensions ``d`` of a trajectory.
    n_basis : int
        Gaussian basis functions ``N`` (at least 2).
    n_steps : int
        Samples ``L`` of a trajectory (at least 2).
    alpha_z : float
        Spring gain of ``tau dz = alpha_z (beta_z (g - y) - z) + f``.
    beta_z : float, optional
        Damping factor; ``None`` gives ``alpha_z / 4`` (critically damped).
    alpha_x : float
        Decay of the phase ``x(t) = exp(-alpha_x t / tau)``; the default 4 leaves
        ``x(T) = 0.018`` so the forcing fades by the end of the run.
    tau : float
        Time constant.
    run_time : float
        Duration ``T`` of the ``L`` samples, ``dt = T / (L - 1)``.
    scaling : {"similarity", "upright", "paper", "none"}
        Frame of the forcing term for a start and a goal, acting on the spatial group (the
        first ``spatial_dims`` dimensions; the others, a gripper say, keep the identity).
        ``"similarity"`` (the default) rotates and scales the demonstration's start-to-goal
        vector onto the new one (in 3-D by the minimal rotation), so a new start and goal give
        the similarity transform of the learned shape, also where ``g == y0`` in one
        dimension; ``"upright"`` (3-D) does so in the horizontal plane only and keeps heights
        as they are, so "down, close, lift" stays vertical; ``"paper"`` is ``diag(g - y0)``;
        ``"none"`` the identity. See ``docs/dynamics.md``.
    spatial_dims : int, optional
        Size of the spatial group; by default ``min(n_dims, 3)`` for ``"similarity"`` and
        ``"upright"`` and ``n_dims`` for ``"paper"`` and ``"none"``.

    Raises
    ------
    ArgumentTypeError
        (a ``TypeError`` and a :class:`~cvae_dmp.CvaeDmpError`) for a field of the wrong
        type, naming it.
    ConfigError
        Naming the field that is out of its domain: sizes above their caps (``n_steps``
        <= 1,000,000, ``n_basis`` <= 2,000, ``n_steps * n_basis`` <= 10^7, ``n_dims`` <=
        1,000), a basis that is not finite (``alpha_x``), or an unstable system: the
        semi-implicit Euler step needs ``dt * alpha_z / tau < 4 / (1 + sqrt(1 + 4 beta_z /
        alpha_z))`` (1.657 when critically damped); the message names the smallest stable
        ``n_steps``.
    """

    n_dims: int = 2
    n_basis: int = 50
    n_steps: int = 100
    alpha_z: float = 25.0
    beta_z: float | None = None
    alpha_x: float = 4.0
    tau: float = 1.0
    run_time: float = 1.0
    scaling: Scaling = "similarity"
    spatial_dims: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.scaling, str):
            raise ArgumentTypeError(
                f"DMPConfig.scaling must be one of {SCALINGS}, got {shown(self.scaling)}"
            )
        if self.scaling not in SCALINGS:
            raise ConfigError(f"DMPConfig.scaling must be one of {SCALINGS}, got {self.scaling!r}")
        for name in ("n_dims", "n_basis", "n_steps", "spatial_dims"):
            value = getattr(self, name)
            if name == "spatial_dims" and value is None:
                geometric = self.scaling in ("similarity", "upright")
                value = min(self.n_dims, 3) if geometric else self.n_dims
            if isinstance(value, bool):
                raise ArgumentTypeError(f"DMPConfig.{name} must be an integer, got {value!r}")
            try:
                object.__setattr__(self, name, operator.index(value))
            except TypeError:
                raise ArgumentTypeError(
                    f"DMPConfig.{name} must be an integer, got {shown(value)}"
                ) from None
        for name in ("alpha_z", "beta_z", "alpha_x", "tau", "run_time"):
            value = getattr(self, name)
            if name == "beta_z" and value is None:
                object.__setattr__(self, name, self.alpha_z / 4.0)
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise ArgumentTypeError(
                    f"DMPConfig.{name} must be a real number, got {shown(value)}"
                )
            try:
                object.__setattr__(self, name, float(value))
            except OverflowError:
                raise ConfigError(f"DMPConfig.{name} must be finite, got {shown(value)}") from None
        core_config(self)

    @property
    def dt(self) -> float:
        """Sample interval ``run_time / (n_steps - 1)``."""
        return self.run_time / (self.n_steps - 1)

    @property
    def phase(self) -> np.ndarray:
        """The phase at the sample times, ``ndarray, shape (L,)``."""
        return _core.phase(core_config(self))

    @property
    def basis(self) -> np.ndarray:
        """Normalised basis ``psi_i(x_k) / sum_j psi_j(x_k)``, ``ndarray, shape (L, N)``."""
        return _core.basis(core_config(self))

    @property
    def centres(self) -> np.ndarray:
        """Basis centres in phase, ``ndarray, shape (N,)``."""
        return _core.basis_parameters(core_config(self))[0]

    @property
    def widths(self) -> np.ndarray:
        """Basis widths ``h_i``, ``ndarray, shape (N,)``."""
        return _core.basis_parameters(core_config(self))[1]

    def to_dict(self) -> dict[str, int | float | str]:
        """The fields as a plain dictionary (for saving)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@lru_cache(maxsize=64)
def core_config(config: DMPConfig) -> _core.Config:
    """The validated Rust-side configuration of ``config``."""
    try:
        return _core.Config(
            config.n_dims,
            config.n_basis,
            config.n_steps,
            config.alpha_z,
            config.beta_z,
            config.alpha_x,
            config.tau,
            config.run_time,
            config.scaling,
            config.spatial_dims,
        )
    except ConfigError as err:
        raise ConfigError(f"DMPConfig: {err}") from None
