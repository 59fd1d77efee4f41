"""Torch autograd functions whose backward passes are the Rust adjoints."""

from __future__ import annotations

from typing import Any

import torch
from torch.autograd.function import once_differentiable

from cvae_dmp import _core
from cvae_dmp.dynamics._arrays import to_numpy, to_tensor
from cvae_dmp.dynamics.config import DMPConfig, core_config


class Rollout(torch.autograd.Function):
    """``rollout`` of force ``(B, L, d)`` from y0, goal, z0, scale ``(B, d)``."""

    @staticmethod
    def forward(
        ctx: Any,
        force: torch.Tensor,
        y0: torch.Tensor,
        goal: torch.Tensor,
        z0: torch.Tensor | None,
        scale: torch.Tensor | None,
        config: DMPConfig,
        with_z: bool,
    ) -> Any:
        ctx.config = config
        ctx.has = (z0 is not None, scale is not None)
        ctx.save_for_backward(force, scale)
        out = _core.rollout(
            core_config(config),
            to_numpy(force),
            to_numpy(y0),
            to_numpy(goal),
            to_numpy(z0),
            to_numpy(scale),
            with_z,
        )
        if with_z:
            return to_tensor(out[0], force), to_tensor(out[1], force)
        return to_tensor(out, force)

    @staticmethod
    @once_differentiable
    def backward(ctx: Any, grad_y: torch.Tensor, grad_z: torch.Tensor | None = None) -> Any:
        force, scale = ctx.saved_tensors
        grads = _core.rollout_adjoint(
            core_config(ctx.config),
            to_numpy(force),
            to_numpy(scale),
            to_numpy(grad_y),
            to_numpy(grad_z),
        )
        d_force, d_y0, d_z0, d_goal, d_scale = (to_tensor(g, force) for g in grads)
        has_z0, has_scale = ctx.has
        return (
            d_force,
            d_y0,
            d_goal,
            d_z0 if has_z0 else None,
            d_scale if has_scale else None,
            None,
            None,
        )


class Forcing(torch.autograd.Function):
    """``forcing`` of weights ``(B, d, N)`` for y0 and goal ``(B, d)``."""

    @staticmethod
    def forward(
        ctx: Any, weights: torch.Tensor, y0: torch.Tensor, goal: torch.Tensor, config: DMPConfig
    ) -> torch.Tensor:
        ctx.config = config
        ctx.save_for_backward(weights, y0, goal)
        force = _core.forcing(core_config(config), *map(to_numpy, (weights, y0, goal)))
        return to_tensor(force, weights)

    @staticmethod
    @once_differentiable
    def backward(ctx: Any, grad_force: torch.Tensor) -> Any:
        weights, y0, goal = ctx.saved_tensors
        grads = _core.forcing_vjp(
            core_config(ctx.config), *map(to_numpy, (weights, y0, goal, grad_force))
        )
        d_weights, d_y0, d_goal = (to_tensor(g, weights) for g in grads)
        return d_weights, d_y0, d_goal, None


class ViaPointDistance(torch.autograd.Function):
    """Distances ``(B, M)`` from points ``(B, M, d)`` to trajectories ``y`` ``(B, L, d)``."""

    @staticmethod
    def forward(ctx: Any, y: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        ctx.save_for_backward(y, points)
        return to_tensor(_core.via_point_distance(to_numpy(y), to_numpy(points)), y)

    @staticmethod
    @once_differentiable
    def backward(ctx: Any, grad: torch.Tensor) -> Any:
        y, points = ctx.saved_tensors
        d_y, d_points = _core.via_point_distance_vjp(*map(to_numpy, (y, points, grad)))
        return to_tensor(d_y, y), to_tensor(d_points, y)


class BoxPenetration(torch.autograd.Function):
    """Depths ``(B, M, L)`` of the samples of ``y`` ``(B, L, d)`` inside boxes (centres and
    half extents ``(B, M, k)``)."""

    @staticmethod
    def forward(
        ctx: Any, y: torch.Tensor, centres: torch.Tensor, half_extents: torch.Tensor
    ) -> torch.Tensor:
        ctx.save_for_backward(y, centres, half_extents)
        return to_tensor(_core.box_penetration(*map(to_numpy, (y, centres, half_extents))), y)

    @staticmethod
    @once_differentiable
    def backward(ctx: Any, grad: torch.Tensor) -> Any:
        y, centres, half_extents = ctx.saved_tensors
        grads = _core.box_penetration_vjp(*map(to_numpy, (y, centres, half_extents, grad)))
        return tuple(to_tensor(g, y) for g in grads)


class OrientationRollout(torch.autograd.Function):
    """``orientation.rollout`` of tangent force ``(B, L, 3)`` from q0, goal ``(B, 4)`` and
    z0, scale ``(B, 3)``, in either formulation."""

    @staticmethod
    def forward(
        ctx: Any,
        force: torch.Tensor,
        q0: torch.Tensor,
        goal: torch.Tensor,
        z0: torch.Tensor | None,
        scale: torch.Tensor | None,
        config: DMPConfig,
        formulation: str,
        with_z: bool,
    ) -> Any:
        ctx.config, ctx.formulation = config, formulation
        ctx.has = (z0 is not None, scale is not None)
        ctx.save_for_backward(force, q0, goal, z0, scale)
        arrays = map(to_numpy, (force, q0, goal, z0, scale))
        out = _core.orientation_rollout(core_config(config), formulation, *arrays, with_z)
        if with_z:
            return to_tensor(out[0], force), to_tensor(out[1], force)
        return to_tensor(out, force)

    @staticmethod
    @once_differentiable
    def backward(ctx: Any, grad_q: torch.Tensor, grad_z: torch.Tensor | None = None) -> Any:
        inputs = map(to_numpy, ctx.saved_tensors)
        grads = _core.orientation_rollout_adjoint(
            core_config(ctx.config), ctx.formulation, *inputs, to_numpy(grad_q), to_numpy(grad_z)
        )
        d_force, d_q0, d_z0, d_goal, d_scale = (to_tensor(g, grad_q) for g in grads)
        has_z0, has_scale = ctx.has
        return (
            d_force,
            d_q0,
            d_goal,
            d_z0 if has_z0 else None,
            d_scale if has_scale else None,
            None,
            None,
            None,
        )


class OrientationForcing(torch.autograd.Function):
    """``orientation.forcing`` of weights ``(B, 3, N)`` for q0 and goal ``(B, 4)``."""

    @staticmethod
    def forward(
        ctx: Any, weights: torch.Tensor, q0: torch.Tensor, goal: torch.Tensor, config: DMPConfig
    ) -> torch.Tensor:
        ctx.config = config
        ctx.save_for_backward(weights, q0, goal)
        arrays = map(to_numpy, (weights, q0, goal))
        return to_tensor(_core.orientation_forcing(core_config(config), *arrays), weights)

    @staticmethod
    @once_differentiable
    def backward(ctx: Any, grad_force: torch.Tensor) -> Any:
        arrays = map(to_numpy, (*ctx.saved_tensors, grad_force))
        grads = _core.orientation_forcing_vjp(core_config(ctx.config), *arrays)
        d_weights, d_q0, d_goal = (to_tensor(g, grad_force) for g in grads)
        return d_weights, d_q0, d_goal, None


class OrientationMap(torch.autograd.Function):
    """``orientation.log_map`` (q ``(B, M, 4)``) or ``exp_map`` (y ``(B, M, 3)``) from
    goals ``(B, 4)``."""

    @staticmethod
    def forward(ctx: Any, points: torch.Tensor, goal: torch.Tensor, to_tangent: bool) -> Any:
        ctx.to_tangent = to_tangent
        ctx.save_for_backward(points, goal)
        forward = _core.orientation_log_map if to_tangent else _core.orientation_exp_map
        return to_tensor(forward(to_numpy(points), to_numpy(goal)), points)

    @staticmethod
    @once_differentiable
    def backward(ctx: Any, grad: torch.Tensor) -> Any:
        vjp = _core.orientation_log_map_vjp if ctx.to_tangent else _core.orientation_exp_map_vjp
        arrays = map(to_numpy, (*ctx.saved_tensors, grad))
        d_points, d_goal = (to_tensor(g, grad) for g in vjp(*arrays))
        return d_points, d_goal, None
