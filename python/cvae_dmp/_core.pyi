"""Type stubs of the Rust extension ``cvae_dmp._core`` (``rust/dmp_core/src/python.rs``).

Every array is a C-contiguous numpy array of one float dtype per call (float32 or float64;
the step indices ``k`` are uint64); ``B`` trajectories, ``L`` steps, ``d`` dimensions, ``N``
basis functions, ``M`` points. Errors are the classes below, one per error variant of the
crate; a wrong dtype is a ``TypeError``.
"""

from typing import Literal, TypeVar, overload

import numpy as np
import numpy.typing as npt

_F = TypeVar("_F", np.float32, np.float64)
_Array = npt.NDArray[_F]

class CvaeDmpError(ValueError): ...
class ConfigError(CvaeDmpError): ...
class ShapeError(CvaeDmpError): ...
class DataError(CvaeDmpError): ...
class NonFiniteError(DataError): ...
class SingularError(DataError): ...
class OutOfRangeError(DataError): ...
class NonFiniteResultError(DataError): ...
class ModelFileError(CvaeDmpError): ...

class Config:
    """A validated configuration (``ConfigError`` naming the field otherwise)."""

    def __new__(
        cls,
        n_dims: int,
        n_basis: int,
        n_steps: int,
        alpha_z: float,
        beta_z: float,
        alpha_x: float,
        tau: float,
        run_time: float,
        scaling: str,
        spatial_dims: int,
    ) -> Config: ...

def phase(config: Config) -> npt.NDArray[np.float64]:
    """The phase at the sample times, shape (L,)."""

def basis(config: Config) -> npt.NDArray[np.float64]:
    """The normalised basis, shape (L, N)."""

def basis_parameters(
    config: Config,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Centres (N,) and widths (N,)."""

@overload
def rollout(
    config: Config,
    force: _Array[_F],
    y0: _Array[_F],
    goal: _Array[_F],
    z0: _Array[_F] | None = None,
    scale: _Array[_F] | None = None,
    with_z: Literal[False] = False,
) -> _Array[_F]:
    """Positions (B, L, d) of forces (B, L, d) from y0, goal (B, d)."""

@overload
def rollout(
    config: Config,
    force: _Array[_F],
    y0: _Array[_F],
    goal: _Array[_F],
    z0: _Array[_F] | None,
    scale: _Array[_F] | None,
    with_z: Literal[True],
) -> tuple[_Array[_F], _Array[_F]]:
    """Positions and scaled velocities (B, L, d) of forces (B, L, d)."""

def rollout_adjoint(
    config: Config,
    force: _Array[_F],
    scale: _Array[_F] | None,
    grad_y: _Array[_F],
    grad_z: _Array[_F] | None = None,
) -> tuple[_Array[_F], _Array[_F], _Array[_F], _Array[_F], _Array[_F]]:
    """Gradients (d force (B, L, d), d y0, d z0, d goal, d scale (B, d))."""

def inverse_dynamics(
    config: Config,
    y: _Array[_F],
    goal: _Array[_F] | None = None,
    z0: _Array[_F] | None = None,
) -> _Array[_F]:
    """The force (B, L, d) that reproduces positions y (B, L, d)."""

def step(
    config: Config,
    y: _Array[_F],
    z: _Array[_F],
    k: npt.NDArray[np.uint64],
    force: _Array[_F],
    goal: _Array[_F],
    scale: _Array[_F] | None = None,
    n_steps: int = 1,
) -> tuple[_Array[_F], _Array[_F], npt.NDArray[np.uint64]]:
    """States y, z (B, d) and indices k (B,) advanced by ``n_steps`` (``OutOfRangeError``
    above 10**9 / (B d) steps or past index 2**63 - 1)."""

def forcing(config: Config, weights: _Array[_F], y0: _Array[_F], goal: _Array[_F]) -> _Array[_F]:
    """The forcing (B, L, d) of weights (B, d, N) for y0, goal (B, d)."""

def forcing_vjp(
    config: Config,
    weights: _Array[_F],
    y0: _Array[_F],
    goal: _Array[_F],
    grad_force: _Array[_F],
) -> tuple[_Array[_F], _Array[_F], _Array[_F]]:
    """Gradients (d weights (B, d, N), d y0 (B, d), d goal (B, d))."""

def fit_weights(config: Config, y: _Array[_F], regularization: float) -> _Array[_F]:
    """Ridge weights (B, d, N) of demonstrations y (B, L, d)."""

def frame_matrices(config: Config, y0: _Array[_F], goal: _Array[_F], inverse: bool) -> _Array[_F]:
    """The frames S(y0, g), or their inverses, (B, d, d) of starts and goals (B, d)."""

def via_point_distance(y: _Array[_F], points: _Array[_F]) -> _Array[_F]:
    """Distances (B, M) from points (P, M, d), P = 1 or B, to trajectories (B, L, d)."""

def via_point_distance_vjp(
    y: _Array[_F], points: _Array[_F], grad: _Array[_F]
) -> tuple[_Array[_F], _Array[_F]]:
    """Gradients (d y (B, L, d), d points (B, M, d))."""

def box_penetration(y: _Array[_F], centres: _Array[_F], half_extents: _Array[_F]) -> _Array[_F]:
    """Depths (B, M, L) of the samples of y (B, L, d) inside boxes (P, M, k), P = 1 or B."""

def box_penetration_vjp(
    y: _Array[_F], centres: _Array[_F], half_extents: _Array[_F], grad: _Array[_F]
) -> tuple[_Array[_F], _Array[_F], _Array[_F]]:
    """Gradients (d y (B, L, d), d centres (B, M, k), d half_extents (B, M, k))."""

# Orientations: unit quaternions (w, x, y, z), tangent arrays (..., 3), config.n_dims == 3,
# formulation 'log' (the log-space system) or 'ude'.

def orientation_log_map(q: _Array[_F], goal: _Array[_F]) -> _Array[_F]:
    """Rotation vectors 2 log(q ⊗ conj(g)) (B, M, 3) of q (B, M, 4) from goals (B, 4)."""

def orientation_exp_map(y: _Array[_F], goal: _Array[_F]) -> _Array[_F]:
    """Unit quaternions exp(y / 2) ⊗ g (B, M, 4) of y (B, M, 3) from goals (B, 4)."""

def orientation_log_map_vjp(
    q: _Array[_F], goal: _Array[_F], grad: _Array[_F]
) -> tuple[_Array[_F], _Array[_F]]:
    """Gradients (d q (B, M, 4), d goal (B, 4)) through orientation_log_map."""

def orientation_exp_map_vjp(
    y: _Array[_F], goal: _Array[_F], grad: _Array[_F]
) -> tuple[_Array[_F], _Array[_F]]:
    """Gradients (d y (B, M, 3), d goal (B, 4)) through orientation_exp_map."""

@overload
def orientation_rollout(
    config: Config,
    formulation: str,
    force: _Array[_F],
    q0: _Array[_F],
    goal: _Array[_F],
    z0: _Array[_F] | None = None,
    scale: _Array[_F] | None = None,
    with_z: Literal[False] = False,
) -> _Array[_F]:
    """Orientations (B, L, 4) of tangent forces (B, L, 3) from q0, goal (B, 4)."""

@overload
def orientation_rollout(
    config: Config,
    formulation: str,
    force: _Array[_F],
    q0: _Array[_F],
    goal: _Array[_F],
    z0: _Array[_F] | None,
    scale: _Array[_F] | None,
    with_z: Literal[True],
) -> tuple[_Array[_F], _Array[_F]]:
    """Orientations (B, L, 4) and tangent scaled velocities (B, L, 3)."""

def orientation_rollout_adjoint(
    config: Config,
    formulation: str,
    force: _Array[_F],
    q0: _Array[_F],
    goal: _Array[_F],
    z0: _Array[_F] | None,
    scale: _Array[_F] | None,
    grad_q: _Array[_F],
    grad_z: _Array[_F] | None = None,
) -> tuple[_Array[_F], _Array[_F], _Array[_F], _Array[_F], _Array[_F]]:
    """Gradients (d force (B, L, 3), d q0 (B, 4), d z0 (B, 3), d goal (B, 4), d scale (B, 3))."""

def orientation_inverse_dynamics(
    config: Config,
    formulation: str,
    q: _Array[_F],
    goal: _Array[_F] | None = None,
    z0: _Array[_F] | None = None,
) -> _Array[_F]:
    """The tangent force (B, L, 3) that reproduces orientations q (B, L, 4) exactly."""

def orientation_step(
    config: Config,
    formulation: str,
    q: _Array[_F],
    z: _Array[_F],
    k: npt.NDArray[np.uint64],
    force: _Array[_F],
    goal: _Array[_F],
    scale: _Array[_F] | None = None,
    n_steps: int = 1,
) -> tuple[_Array[_F], _Array[_F], npt.NDArray[np.uint64]]:
    """Orientations q (B, 4), scaled velocities z (B, 3) and indices k (B,) advanced."""

def orientation_forcing(
    config: Config, weights: _Array[_F], q0: _Array[_F], goal: _Array[_F]
) -> _Array[_F]:
    """The tangent forcing (B, L, 3) of weights (B, 3, N) for q0, goal (B, 4)."""

def orientation_forcing_vjp(
    config: Config, weights: _Array[_F], q0: _Array[_F], goal: _Array[_F], grad_force: _Array[_F]
) -> tuple[_Array[_F], _Array[_F], _Array[_F]]:
    """Gradients (d weights (B, 3, N), d q0 (B, 4), d goal (B, 4))."""

def orientation_fit_weights(
    config: Config, formulation: str, q: _Array[_F], regularization: float
) -> _Array[_F]:
    """Ridge least-squares weights (B, 3, N) of orientation tracks (B, L, 4)."""
