"""Unit-quaternion DMPs on the Rust core, in the log space of the goal (Koutras and
Doulgeri, CoRL 2019).

An orientation ``q`` (a unit quaternion ``(w, x, y, z)``) runs as its rotation vector from
the goal ``g``, ``y = 2 log(q ⊗ conj(g))`` (radians, ``|y| <= pi``), on which the position
system of :func:`cvae_dmp.rollout` runs towards ``y = 0``; ``q = exp(y / 2) ⊗ g`` maps it
back. Forces, scaled velocities and scales live in that tangent space, shape ``(..., 3)``;
the configuration is the position system's :class:`~cvae_dmp.DMPConfig` with
``n_dims = 3`` (its ``scaling`` acts on the tangent start ``y0`` and goal 0).

``q`` and ``-q`` are one orientation: ``q ⊗ conj(g)`` is taken with ``w >= 0``, the shorter
rotation, so a track must stay less than 180 degrees from its goal to be continuous in
``y``; at exactly 180 degrees the axis is that of the quaternion's vector part as given.
Quaternions must be within ``1e-3`` of unit norm (a ``DataError`` names the one at fault)
and are normalised before use.

Shapes use ``B`` trajectories and ``L = config.n_steps`` samples. Each function also takes
a single trajectory (no batch axis). Torch inputs give torch outputs; :func:`rollout`,
:func:`forcing`, :func:`log_map` and :func:`exp_map` are differentiable (in float64 and
float32), their backward passes the exact adjoints computed in Rust, with respect to the
quaternions as given.
"""

from __future__ import annotations

import warnings
from functools import lru_cache
from typing import Literal

import numpy as np

from cvae_dmp import _core
from cvae_dmp.dynamics._arrays import (
    Array,
    Spec,
    check_config,
    check_step_count,
    like,
    prepare,
    real_number,
    step_indices,
    to_numpy,
)
from cvae_dmp.dynamics._autograd import OrientationForcing, OrientationMap, OrientationRollout
from cvae_dmp.dynamics.config import DMPConfig, core_config
from cvae_dmp.errors import ArgumentTypeError, ConfigError

__all__ = [
    "exp_map",
    "fit_weights",
    "forcing",
    "inverse_dynamics",
    "log_map",
    "rollout",
    "step",
]

_QUATERNION = Spec("goal", (4,))

Formulation = Literal["log", "ude"]


def _check_config(config: object) -> DMPConfig:
    config = check_config(config)
    if config.n_dims != 3:
        raise ConfigError(
            f"config: n_dims must be 3 for orientations (the tangent space of the rotations), "
            f"got {config.n_dims}"
        )
    return config


@lru_cache(maxsize=256)
def _spec(name: str, *shape: int | None) -> Spec:
    return Spec(name, shape)


def log_map(q: Array, goal: Array) -> Array:
    """Rotation vectors of orientations seen from their goals, ``2 log(q ⊗ conj(g))``.

    Parameters
    ----------
    q : array, shape (B, M, 4) or (M, 4)
        Unit quaternions ``(w, x, y, z)``.
    goal : array, shape (B, 4) or (4,)

    Returns
    -------
    y : array, shape (B, M, 3) or (M, 3)
        Radians, ``|y| <= pi``: the same for ``q`` and ``-q``. Differentiable (torch) in
        ``q`` and ``goal``; the angle between two orientations is ``|y|``.
    """
    return _mapped(_spec("q", None, 4), q, goal, to_tangent=True)


def _mapped(spec: Spec, points: Array, goal: Array, to_tangent: bool) -> Array:
    call = prepare(spec, points, {_QUATERNION: goal})
    a = call.arrays
    if a["goal"] is None:
        raise ArgumentTypeError("goal: expected an array, got None")
    args = (a[spec.name], a["goal"])
    if call.use_torch:
        return call.finish(OrientationMap.apply(*args, to_tangent))
    forward = _core.orientation_log_map if to_tangent else _core.orientation_exp_map
    return call.finish(forward(*map(to_numpy, args)))


def exp_map(y: Array, goal: Array) -> Array:
    """Orientations ``exp(y / 2) ⊗ g`` of rotation vectors from their goals.

    Parameters
    ----------
    y : array, shape (B, M, 3) or (M, 3)
        Rotation vectors, radians.
    goal : array, shape (B, 4) or (4,)

    Returns
    -------
    q : array, shape (B, M, 4) or (M, 4)
        Unit quaternions; ``log_map(exp_map(y, g), g) == y`` where ``|y| < pi``.
        Differentiable (torch) in ``y`` and ``goal``.
    """
    return _mapped(_spec("y", None, 3), y, goal, to_tangent=False)


def rollout(
    force: Array,
    q0: Array,
    goal: Array,
    config: DMPConfig,
    z0: Array | None = None,
    scale: Array | None = None,
    return_z: bool = False,
    formulation: Formulation = "log",
) -> Array | tuple[Array, Array]:
    """Integrates tangent force sequences into orientation tracks.

    Parameters
    ----------
    force : array, shape (B, L, 3) or (L, 3)
        Force samples in the tangent space; the last one does not enter the rollout.
    q0, goal : array, shape (B, 4) or (4,)
        Start and goal orientations.
    config : DMPConfig
        With ``n_dims = 3``.
    z0 : array, shape (B, 3) or (3,), optional
        Start scaled velocities of the rotation vector; zero by default.
    scale : array, shape (B, 3) or (3,), optional
        Per-axis multipliers of the force; one by default.
    return_z : bool
        Also return the scaled velocities.
    formulation : {"log", "ude"}
        The log-space system (default), or Ude et al.'s (``tau deta = alpha_z (beta_z
        2 log(g ⊗ conj(q)) - eta) + f``, ``q`` turned by ``exp(dt eta / (2 tau))`` each
        step; ``z`` is then the scaled angular velocity ``eta``), for comparison.

    Returns
    -------
    q : array, shape (B, L, 4) or (L, 4)
        Unit quaternions, ``q[:, 0]`` the start (up to sign) and tending to the goal.
    z : array, shape (B, L, 3) or (L, 3)
        With ``return_z`` only.
    """
    config = _check_config(config)
    rows = {_spec(name, 3): value for name, value in (("z0", z0), ("scale", scale))}
    call = prepare(
        _spec("force", config.n_steps, 3),
        force,
        {_spec("q0", 4): q0, _QUATERNION: goal, **rows},
    )
    a = call.arrays
    for name in ("q0", "goal"):
        if a[name] is None:
            raise ArgumentTypeError(f"{name}: expected an array, got None")
    args = (a["force"], a["q0"], a["goal"], a["z0"], a["scale"])
    if call.use_torch:
        out = OrientationRollout.apply(*args, config, formulation, return_z)
    else:
        arrays = map(to_numpy, args)
        out = _core.orientation_rollout(core_config(config), formulation, *arrays, return_z)
    if return_z:
        return call.finish(out[0]), call.finish(out[1])
    return call.finish(out)


def inverse_dynamics(
    q: Array,
    config: DMPConfig,
    goal: Array | None = None,
    z0: Array | None = None,
    formulation: Formulation = "log",
) -> Array:
    """The tangent force that makes :func:`rollout` reproduce an orientation track exactly.

    Parameters
    ----------
    q : array, shape (B, L, 4) or (L, 4)
        Orientation tracks (each sample's sign is free: ``q`` and ``-q`` are one).
    config : DMPConfig
        With ``n_dims = 3``.
    goal : array, shape (B, 4) or (4,), optional
        Goals; the last sample of each track by default.
    z0 : array, shape (B, 3) or (3,), optional
        Start scaled velocities; zero by default.
    formulation : {"log", "ude"}
        As in :func:`rollout`.

    Returns
    -------
    force : array, shape (B, L, 3) or (L, 3)
        ``rollout(force, q[:, 0], goal, config, z0)`` gives ``q`` back to round-off (up to
        each sample's sign); the last sample repeats the one before it. Not differentiable.
    """
    config = _check_config(config)
    call = prepare(_spec("q", config.n_steps, 4), q, {_QUATERNION: goal, _spec("z0", 3): z0})
    a = call.arrays
    force = _core.orientation_inverse_dynamics(
        core_config(config), formulation, *map(to_numpy, (a["q"], a["goal"], a["z0"]))
    )
    return call.finish(like(force, a["q"]))


def fit_weights(
    q: Array, config: DMPConfig, regularization: float = 1e-8, formulation: Formulation = "log"
) -> Array:
    """Ridge least-squares basis weights of orientation tracks.

    Parameters
    ----------
    q : array, shape (B, L, 4) or (L, 4)
        Orientation tracks; each one's goal is its last sample and it starts at rest.
    config : DMPConfig
        With ``n_dims = 3``; its ``scaling`` sets the frame of the weights, on the tangent
        start and goal 0 (``"paper"`` and ``"similarity"`` are singular for a track that
        ends where it starts).
    regularization : float
        Added to the diagonal of the ``N x N`` normal matrix.
    formulation : {"log", "ude"}
        Whose force (:func:`inverse_dynamics`) is fitted. In the log space a track that
        crosses 180 degrees from its goal jumps in the rotation vector, which the fit
        smooths: a ``UserWarning`` names the first such track.

    Returns
    -------
    weights : array, shape (B, 3, N) or (3, N)
        Such that ``forcing(weights, config, q[:, 0], q[:, -1])`` approximates
        ``inverse_dynamics(q, config, formulation=formulation)``. Not differentiable.
    """
    config = _check_config(config)
    regularization = real_number("regularization", regularization)
    call = prepare(_spec("q", config.n_steps, 4), q, {})
    tracks = to_numpy(call.arrays["q"])
    weights = _core.orientation_fit_weights(
        core_config(config), formulation, tracks, regularization
    )
    if formulation == "log":
        _warn_of_half_turns(tracks)
    return call.finish(like(weights, call.arrays["q"]))


def _warn_of_half_turns(tracks: np.ndarray) -> None:
    """Warn where a track ``(B, L, 4)`` crosses 180 degrees from its last sample: its
    rotation vector jumps there, which weights fitted in the log space smooth away."""
    y = _core.orientation_log_map(tracks, np.ascontiguousarray(tracks[:, -1]))
    jumps = np.linalg.norm(np.diff(y, axis=1), axis=-1) > np.pi
    if jumps.any():
        crossing = np.flatnonzero(jumps.any(1))
        first = int(crossing[0])
        warnings.warn(
            f"q: {len(crossing)} track(s) cross 180 degrees from their goal (the first, track "
            f"{first}, between samples {int(np.argmax(jumps[first]))} and "
            f"{int(np.argmax(jumps[first])) + 1}): their log-space track jumps there and the "
            f"fitted weights smooth it; formulation='ude' follows such tracks",
            stacklevel=3,
        )


def forcing(weights: Array, config: DMPConfig, q0: Array, goal: Array) -> Array:
    """The tangent forcing term of basis weights for starts and goals.

    Parameters
    ----------
    weights : array, shape (B, 3, N) or (3, N)
    config : DMPConfig
        With ``n_dims = 3``.
    q0, goal : array, shape (B, 4) or (4,)

    Returns
    -------
    force : array, shape (B, L, 3) or (L, 3)
        The position forcing of the tangent start ``2 log(q0 ⊗ conj(g))`` and goal 0.
    """
    config = _check_config(config)
    call = prepare(
        _spec("weights", 3, config.n_basis), weights, {_spec("q0", 4): q0, _QUATERNION: goal}
    )
    a = call.arrays
    args = (a["weights"], a["q0"], a["goal"])
    if call.use_torch:
        return call.finish(OrientationForcing.apply(*args, config))
    return call.finish(_core.orientation_forcing(core_config(config), *map(to_numpy, args)))


def step(
    q: Array,
    z: Array,
    k: Array | int,
    force: Array,
    goal: Array,
    config: DMPConfig,
    n_steps: int = 1,
    scale: Array | None = None,
    formulation: Formulation = "log",
) -> tuple[Array, Array, Array]:
    """Advances orientation states by ``n_steps``, for closed-loop execution.

    The goal may change from call to call. In the log-space system the rotation vector is
    taken from this call's goal and the scaled velocity ``z`` is kept as it is across such
    a move.

    Parameters
    ----------
    q : array, shape (B, 4) or (4,)
        Current orientations.
    z : array, shape (B, 3) or (3,)
        Current scaled velocities of the rotation vector.
    k : int or array of int, shape (B,)
        Index of the current sample of each trajectory.
    force : array, shape (B, L, 3) or (L, 3)
        Tangent force sequences; zero force past sample ``L - 2``.
    goal : array, shape (B, 4) or (4,)
    config : DMPConfig
        With ``n_dims = 3``.
    n_steps : int
        As in :func:`cvae_dmp.step`.
    scale : array, shape (B, 3) or (3,), optional
    formulation : {"log", "ude"}
        As in :func:`rollout`.

    Returns
    -------
    q : array, shape (B, 4) or (4,)
    z : array, shape (B, 3) or (3,)
    k : array of int64, shape (B,) or ()
        ``k + n_steps``.
    """
    config = _check_config(config)
    check_step_count(n_steps)
    rows = {_spec(name, 3): value for name, value in (("z", z), ("scale", scale))}
    call = prepare(
        _spec("force", config.n_steps, 3), force, {_spec("q", 4): q, _QUATERNION: goal, **rows}
    )
    a = call.arrays
    q_new, z_new, k_new = _core.orientation_step(
        core_config(config),
        formulation,
        *map(to_numpy, (a["q"], a["z"])),
        step_indices(k, call, ("q", "z", "goal")),
        *map(to_numpy, (a["force"], a["goal"], a["scale"])),
        int(n_steps),
    )
    reference = a["force"]
    return tuple(call.finish(like(v, reference)) for v in (q_new, z_new, k_new.astype(np.int64)))
