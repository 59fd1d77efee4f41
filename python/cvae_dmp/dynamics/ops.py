"""The public functions of the dynamical system: batched, numpy or torch, f32 or f64.

Shapes use ``B`` trajectories, ``L = config.n_steps`` samples, ``d = config.n_dims``
dimensions and ``N = config.n_basis`` basis functions. Each function also takes a single
trajectory (no batch axis) and then returns results without the batch axis. Torch inputs
give torch outputs; ``rollout``, ``forcing``, ``via_point_distance`` and ``box_penetration``
are differentiable,
their backward passes being the exact adjoints computed in Rust.
"""

from __future__ import annotations

from functools import lru_cache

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
from cvae_dmp.dynamics._autograd import BoxPenetration, Forcing, Rollout, ViaPointDistance
from cvae_dmp.dynamics.config import DMPConfig, core_config
from cvae_dmp.errors import ShapeError

__all__ = [
    "box_penetration",
    "fit_weights",
    "forcing",
    "frame_matrices",
    "inverse_dynamics",
    "rollout",
    "step",
    "via_point_distance",
]


@lru_cache(maxsize=256)
def _row(config: DMPConfig, name: str) -> Spec:
    return Spec(name, (config.n_dims,))


@lru_cache(maxsize=256)
def _trajectory(config: DMPConfig, name: str) -> Spec:
    return Spec(name, (config.n_steps, config.n_dims))


def rollout(
    force: Array,
    y0: Array,
    goal: Array,
    config: DMPConfig,
    z0: Array | None = None,
    scale: Array | None = None,
    return_z: bool = False,
) -> Array | tuple[Array, Array]:
    """Integrates force sequences with the semi-implicit Euler scheme of the DMP.

    Parameters
    ----------
    force : array, shape (B, L, d) or (L, d)
        Force samples; the last one does not enter the rollout.
    y0, goal : array, shape (B, d) or (d,)
        Start positions and goals (attractors).
    config : DMPConfig
    z0 : array, shape (B, d) or (d,), optional
        Start scaled velocities ``tau dy/dt``; zero by default.
    scale : array, shape (B, d) or (d,), optional
        Per-dimension multipliers of the force (the paper's ``s``); one by default.
    return_z : bool
        Also return the scaled velocities.

    Returns
    -------
    y : array, shape (B, L, d) or (L, d)
        Positions, ``y[:, 0] == y0``.
    z : array, shape (B, L, d) or (L, d)
        Scaled velocities, with ``return_z`` only.
    """
    config = check_config(config)
    call = prepare(
        _trajectory(config, "force"),
        force,
        {
            _row(config, name): value
            for name, value in (("y0", y0), ("goal", goal), ("z0", z0), ("scale", scale))
        },
    )
    a = call.arrays
    args = (a["force"], a["y0"], a["goal"], a["z0"], a["scale"])
    if call.use_torch:
        out = Rollout.apply(*args, config, return_z)
    else:
        out = _core.rollout(core_config(config), *map(to_numpy, args), return_z)
    if return_z:
        return call.finish(out[0]), call.finish(out[1])
    return call.finish(out)


def inverse_dynamics(
    y: Array, config: DMPConfig, goal: Array | None = None, z0: Array | None = None
) -> Array:
    """The force that makes :func:`rollout` reproduce ``y`` exactly.

    Parameters
    ----------
    y : array, shape (B, L, d) or (L, d)
        Positions.
    config : DMPConfig
    goal : array, shape (B, d) or (d,), optional
        Goals; the last sample of each trajectory by default.
    z0 : array, shape (B, d) or (d,), optional
        Start scaled velocities; zero by default.

    Returns
    -------
    force : array, shape (B, L, d) or (L, d)
        ``rollout(force, y[:, 0], goal, config, z0)`` equals ``y`` to round-off; the last
        sample repeats the one before it. Not differentiable.
    """
    config = check_config(config)
    call = prepare(
        _trajectory(config, "y"), y, {_row(config, "goal"): goal, _row(config, "z0"): z0}
    )
    a = call.arrays
    force = _core.inverse_dynamics(
        core_config(config), *map(to_numpy, (a["y"], a["goal"], a["z0"]))
    )
    return call.finish(like(force, a["y"]))


def fit_weights(y: Array, config: DMPConfig, regularization: float = 1e-8) -> Array:
    """Ridge least-squares basis weights of demonstrations.

    Parameters
    ----------
    y : array, shape (B, L, d) or (L, d)
        Demonstrations; each one's goal is its last sample and it starts at rest.
    config : DMPConfig
        Its ``scaling`` sets the canonical frame of the weights.
    regularization : float
        Added to the diagonal of the ``N x N`` normal matrix.

    Returns
    -------
    weights : array, shape (B, d, N) or (d, N)
        Such that ``forcing(weights, config, y[:, 0], y[:, -1])`` approximates
        ``inverse_dynamics(y, config)``. Not differentiable.

    Raises
    ------
    SingularError
        When the scaling frame of a demonstration is singular (``"paper"`` scaling with
        ``g == y0`` in a dimension, ``"similarity"`` with ``g == y0``).
    NonFiniteResultError
        When the weights overflow (demonstrations far from order one, e.g. ``1e300`` or
        ``1e-170``, whose frame's squared norm leaves the float range).
    """
    config = check_config(config)
    call = prepare(_trajectory(config, "y"), y, {})
    regularization = real_number("regularization", regularization)
    weights = _core.fit_weights(core_config(config), to_numpy(call.arrays["y"]), regularization)
    return call.finish(like(weights, call.arrays["y"]))


def frame_matrices(y0: Array, goal: Array, config: DMPConfig, inverse: bool = False) -> Array:
    """The frames ``S(y0, g)`` of ``config.scaling`` as matrices (the kernels' definition).

    Parameters
    ----------
    y0, goal : array, shape (B, d) or (d,)
    config : DMPConfig
    inverse : bool
        Return ``S^{-1}`` instead.

    Returns
    -------
    array, shape (B, d, d) or (d, d)
        ``forcing`` maps a canonical force ``u`` to ``S u``. Not differentiable.

    Raises
    ------
    ValueError
        Naming the first trajectory whose frame is singular (see ``docs/dynamics.md``).
    """
    config = check_config(config)
    call = prepare(_row(config, "y0"), y0, {_row(config, "goal"): goal})
    a = call.arrays
    out = _core.frame_matrices(
        core_config(config), to_numpy(a["y0"]), to_numpy(a["goal"]), bool(inverse)
    )
    return call.finish(like(out, a["y0"]))


def forcing(weights: Array, config: DMPConfig, y0: Array, goal: Array) -> Array:
    """The forcing term ``f[k] = S(y0, g) (w Phi[k]) x_k`` of basis weights.

    Parameters
    ----------
    weights : array, shape (B, d, N) or (d, N)
    config : DMPConfig
        Its ``scaling`` sets the frame ``S(y0, g)``.
    y0, goal : array, shape (B, d) or (d,)

    Returns
    -------
    force : array, shape (B, L, d) or (L, d)
    """
    config = check_config(config)
    call = prepare(
        Spec("weights", (config.n_dims, config.n_basis)),
        weights,
        {_row(config, "y0"): y0, _row(config, "goal"): goal},
    )
    a = call.arrays
    args = (a["weights"], a["y0"], a["goal"])
    if call.use_torch:
        return call.finish(Forcing.apply(*args, config))
    return call.finish(_core.forcing(core_config(config), *map(to_numpy, args)))


def via_point_distance(y: Array, points: Array) -> Array:
    """Minimum distance from each point to each trajectory's polyline.

    Parameters
    ----------
    y : array, shape (B, L, d) or (L, d)
        Trajectories, ``L >= 2``.
    points : array, shape (M, d) or (B, M, d)
        Points shared by the batch, or one set per trajectory.

    Returns
    -------
    distance : array, shape (B, M) or (M,)
        Point-to-segment distances (not point-to-sample).
    """
    call = prepare(Spec("y", (None, None)), y, {Spec("points", (None, None)): points})
    trajectories, point_sets = call.arrays["y"], call.arrays["points"]
    length, dims = trajectories.shape[1:]
    if length < 2:
        raise ShapeError(f"y: needs at least 2 samples, got shape {tuple(trajectories.shape)}")
    if point_sets is None or point_sets.shape[1] == 0:
        raise ShapeError("points: expected at least one point")
    if point_sets.shape[2] != dims:
        shape = tuple(point_sets.shape)
        raise ShapeError(f"points: expected trailing shape (*, {dims}), got shape {shape}")
    if call.use_torch:
        return call.finish(ViaPointDistance.apply(trajectories, point_sets))
    return call.finish(_core.via_point_distance(to_numpy(trajectories), to_numpy(point_sets)))


def step(
    y: Array,
    z: Array,
    k: Array | int,
    force: Array,
    goal: Array,
    config: DMPConfig,
    n_steps: int = 1,
    scale: Array | None = None,
) -> tuple[Array, Array, Array]:
    """Advances states by ``n_steps`` of the recurrence, for closed-loop execution.

    Parameters
    ----------
    y, z : array, shape (B, d) or (d,)
        Current positions and scaled velocities ``tau dy/dt``.
    k : int or array of int, shape (B,)
        Index of the current sample of each trajectory.
    force : array, shape (B, L, d) or (L, d)
        Force sequences; zero force is used past sample ``L - 2``.
    goal : array, shape (B, d) or (d,)
        Goals, which may change from call to call.
    config : DMPConfig
    n_steps : int
        Steps to advance; at most ``10**9 / (B d)`` per call (a call cannot be
        interrupted), and ``k + n_steps`` at most ``2**63 - 1``.
    scale : array, shape (B, d) or (d,), optional
        Per-dimension multipliers of the force.

    Returns
    -------
    y, z : array, shape (B, d) or (d,)
        The new states.
    k : array of int64, shape (B,) or ()
        ``k + n_steps``.

    Raises
    ------
    OutOfRangeError
        For ``n_steps`` or ``k`` outside the bounds above, or a negative ``k``.
    """
    config = check_config(config)
    check_step_count(n_steps)
    call = prepare(
        _trajectory(config, "force"),
        force,
        {
            _row(config, name): value
            for name, value in (("y", y), ("z", z), ("goal", goal), ("scale", scale))
        },
    )
    a = call.arrays
    y_new, z_new, k_new = _core.step(
        core_config(config),
        *map(to_numpy, (a["y"], a["z"])),
        step_indices(k, call, ("y", "z", "goal")),
        *map(to_numpy, (a["force"], a["goal"], a["scale"])),
        int(n_steps),
    )
    k_new = k_new.astype(np.int64)
    return (
        call.finish(like(y_new, a["force"])),
        call.finish(like(z_new, a["force"])),
        call.finish(like(k_new, a["force"])),
    )


def box_penetration(y: Array, centres: Array, half_extents: Array) -> Array:
    """How deep each sample of each trajectory lies inside each axis-aligned box.

    A box acts on the first ``k`` dimensions (``k <= d``: the position of an
    ``(x, y, z, grip)`` trajectory). A sample's depth is its distance to the box's nearest
    face where it is inside, 0 outside or on the surface. Samples outside a box grown by a
    margin ``m`` keep the polyline out of the box itself where its segments are shorter
    than ``2 m``.

    Parameters
    ----------
    y : array, shape (B, L, d) or (L, d)
        Trajectories.
    centres, half_extents : array, shape (M, k) or (B, M, k)
        Boxes shared by the batch, or one set per trajectory; half extents ``>= 0``.

    Returns
    -------
    depth : array, shape (B, M, L) or (M, L)
        Differentiable in all three arguments (torch): a sample inside moves its depth along
        the normal of its nearest face.

    Raises
    ------
    ShapeError
        For boxes of another shape than each other, or wider than ``d``.
    DataError
        For values that are not finite, or a negative half extent.
    """
    shape = (None, None)
    boxes = {Spec("centres", shape): centres, Spec("half_extents", shape): half_extents}
    call = prepare(Spec("y", shape), y, boxes)
    trajectories, c, h = (call.arrays[k] for k in ("y", "centres", "half_extents"))
    dims = trajectories.shape[2]
    if c.shape != h.shape:
        raise ShapeError(
            f"half_extents: expected the shape of centres, {tuple(c.shape)}; got {tuple(h.shape)}"
        )
    if c.shape[1] == 0 or not 1 <= c.shape[2] <= dims:
        raise ShapeError(
            f"centres: expected shape (M, k) with M >= 1 and 1 <= k <= {dims}, got "
            f"{tuple(c.shape[1:])}"
        )
    if call.use_torch:
        return call.finish(BoxPenetration.apply(trajectories, c, h))
    return call.finish(_core.box_penetration(*map(to_numpy, (trajectories, c, h))))
