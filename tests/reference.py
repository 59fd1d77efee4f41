"""Independent reference of the DMP core, written from docs/dynamics.md; never imports cvae_dmp.

Plain numpy, loops over steps, vectorised over the batch. ``frame``, ``forcing``, ``rollout``
and ``via_point_distance`` are written once for both numpy arrays and torch tensors: called
with tensors they are unrolled torch programs, so torch autograd gives reference gradients.

Shapes: B trajectories, L steps, d dimensions, N basis functions, M via-points. Leading batch
dimensions are optional everywhere ((L, d) is one trajectory, (d,) broadcasts over the batch).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch


@dataclasses.dataclass(frozen=True)
class Params:
    """The DMP parameters, with the same fields and defaults as ``cvae_dmp.DMPConfig``."""

    n_dims: int = 2
    n_basis: int = 50
    n_steps: int = 100
    alpha_z: float = 25.0
    beta_z: float | None = None
    alpha_x: float = 4.0
    tau: float = 1.0
    run_time: float = 1.0
    scaling: str = "similarity"
    spatial_dims: int | None = None

    def __post_init__(self):
        if self.beta_z is None:
            object.__setattr__(self, "beta_z", self.alpha_z / 4)
        if self.spatial_dims is None:
            geometric = self.scaling in ("similarity", "upright")
            object.__setattr__(
                self, "spatial_dims", min(self.n_dims, 3) if geometric else self.n_dims
            )

    @property
    def dt(self) -> float:
        return self.run_time / (self.n_steps - 1)

    @property
    def a(self) -> float:
        """The step of the recurrence, ``dt / tau``."""
        return self.dt / self.tau


def _ns(a):
    """The array namespace of ``a``: torch for tensors, numpy otherwise."""
    return torch if isinstance(a, torch.Tensor) else np


def _like(values: np.ndarray, ref):
    """``values`` as an array of the kind and dtype of ``ref``."""
    if isinstance(ref, torch.Tensor):
        return torch.as_tensor(values, dtype=ref.dtype)
    return np.asarray(values, dtype=ref.dtype)


# --- canonical system and basis ---------------------------------------------------------------


def phase(p: Params) -> np.ndarray:
    """x[k] = exp(-alpha_x t_k / tau), t_k = k dt; shape (L,)."""
    t = np.arange(p.n_steps) * p.dt
    return np.exp(-p.alpha_x * t / p.tau)


def centres(p: Params) -> np.ndarray:
    """c_i = exp(-alpha_x (i / (N - 1)) run_time / tau); shape (N,)."""
    i = np.arange(p.n_basis)
    return np.exp(-p.alpha_x * (i / (p.n_basis - 1)) * p.run_time / p.tau)


def widths(p: Params) -> np.ndarray:
    """h_i = 1 / (c_{i+1} - c_i)^2, h_{N-1} = h_{N-2}; shape (N,)."""
    h = 1.0 / np.diff(centres(p)) ** 2
    return np.append(h, h[-1])


def basis(p: Params) -> np.ndarray:
    """Phi[k, i] = psi_i(x_k) / sum_j psi_j(x_k); shape (L, N)."""
    psi = np.exp(-widths(p) * (phase(p)[:, None] - centres(p)) ** 2)
    return psi / psi.sum(axis=1, keepdims=True)


def _planar(v, xp):
    """[[v_x, -v_y], [v_y, v_x]]; (..., 2) -> (..., 2, 2)."""
    vx, vy = v[..., 0], v[..., 1]
    return xp.stack([xp.stack([vx, -vy], -1), xp.stack([vy, vx], -1)], -2)


def _minimal_rotation(v, xp):
    """|v| R with R the rotation of e1 onto v / |v| about their common normal (axis-angle
    form, Rodrigues); (..., 3) -> (..., 3, 3). Undefined for v along -e1."""
    n = (v * v).sum(-1) ** 0.5
    u = v / n[..., None]
    zero = u[..., 0] * 0
    axis = xp.stack([zero, -u[..., 2], u[..., 1]], -1)  # e1 x u
    sin = (axis * axis).sum(-1) ** 0.5
    cos = u[..., 0]
    k = axis / sin[..., None]
    skew = xp.stack(
        [
            xp.stack([zero, -k[..., 2], k[..., 1]], -1),
            xp.stack([k[..., 2], zero, -k[..., 0]], -1),
            xp.stack([-k[..., 1], k[..., 0], zero], -1),
        ],
        -2,
    )
    eye = xp.eye(3, dtype=v.dtype)
    rotation = eye + sin[..., None, None] * skew + (1 - cos)[..., None, None] * (skew @ skew)
    return n[..., None, None] * rotation


def frame(y0, goal, scaling: str, spatial: int | None = None):
    """The frame S(y0, g) of the forcing term; (..., d) -> (..., d, d).

    It acts on the first ``spatial`` dimensions (all by default) and is the identity on the
    others.
    """
    xp = _ns(y0)
    v = goal - y0
    d = v.shape[-1]
    k = d if spatial is None else spatial
    eye = xp.eye(d, dtype=v.dtype)
    if scaling == "none":
        return xp.zeros_like(v)[..., None] + eye
    if scaling == "paper" or (scaling == "similarity" and k == 1):
        scale = xp.concatenate([v[..., :k], xp.ones_like(v[..., k:])], -1)
        return scale[..., :, None] * eye
    if scaling == "similarity" and k in (2, 3):
        block = _planar(v, xp) if k == 2 else _minimal_rotation(v[..., :3], xp)
        group = 2 if k == 2 else 3
    elif scaling == "upright" and k == 3:
        block, group = _planar(v, xp), 2
    else:
        raise ValueError(f"no frame for scaling={scaling!r} with spatial={k}")
    top = xp.concatenate([block, xp.zeros_like(v[..., :group, None] * v[..., None, group:])], -1)
    rest = xp.zeros_like(v)[..., group:, None] + eye[group:]
    return xp.concatenate([top, rest], -2)


def forcing(weights, p: Params, y0, goal):
    """f[k] = S(y0, g) @ (w @ Phi[k]) * x[k]; weights (B, d, N) -> force (B, L, d)."""
    phi, x = _like(basis(p), weights), _like(phase(p), weights)
    u = (weights @ phi.T).swapaxes(-1, -2) * x[:, None]
    return u @ frame(y0, goal, p.scaling, p.spatial_dims).swapaxes(-1, -2)


# --- forward, inverse, step ---------------------------------------------------------------------


def rollout(force, y0, goal, p: Params, z0=None, scale=None):
    """Semi-implicit Euler; force (B, L, d) -> (y, z), each (B, L, d)."""
    xp = _ns(force)
    y = y0 + xp.zeros_like(force[..., 0, :])
    z = xp.zeros_like(y) if z0 is None else z0 + xp.zeros_like(y)
    s = 1.0 if scale is None else scale
    ys, zs = [y], [z]
    for k in range(force.shape[-2] - 1):
        z = z + p.a * (p.alpha_z * (p.beta_z * (goal - y) - z) + s * force[..., k, :])
        y = y + p.a * z
        ys.append(y)
        zs.append(z)
    return xp.stack(ys, -2), xp.stack(zs, -2)


def inverse_dynamics(y: np.ndarray, p: Params, goal=None, z0=None) -> np.ndarray:
    """The exact inverse of ``rollout``; y (B, L, d) -> force (B, L, d)."""
    goal = y[..., -1, :] if goal is None else goal
    z_first = np.zeros_like(y[..., :1, :]) if z0 is None else z0[..., None, :] + 0 * y[..., :1, :]
    z = np.concatenate([z_first, np.diff(y, axis=-2) / p.a], axis=-2)
    y_k, z_k = y[..., :-1, :], z[..., :-1, :]
    f = (z[..., 1:, :] - z_k) / p.a - p.alpha_z * (p.beta_z * (goal[..., None, :] - y_k) - z_k)
    return np.concatenate([f, f[..., -1:, :]], axis=-2)


def step(y, z, k, force, goal, p: Params, n_steps=1, scale=None):
    """Advance states y, z (B, d) at steps k (B,) by n_steps; force[k] for k <= L-2, else 0."""
    s = 1.0 if scale is None else scale
    last = force.shape[-2] - 2
    rows = np.arange(force.shape[0])
    k = np.asarray(k).copy()
    for _ in range(n_steps):
        f = np.where((k <= last)[:, None], force[rows, np.minimum(k, last)], 0.0)
        z = z + p.a * (p.alpha_z * (p.beta_z * (goal - y) - z) + s * f)
        y = y + p.a * z
        k = k + 1
    return y, z, k


# --- weights ------------------------------------------------------------------------------------


def normal_matrix(p: Params, regularization: float) -> np.ndarray:
    """A^T A + lambda I with the design matrix A = diag(x) Phi; shape (N, N)."""
    design = basis(p) * phase(p)[:, None]
    return design.T @ design + regularization * np.eye(p.n_basis)


def fit_weights(y: np.ndarray, p: Params, regularization: float = 1e-8) -> np.ndarray:
    """Ridge fit of the demonstrations' force; y (B, L, d) -> weights (B, d, N)."""
    f = inverse_dynamics(y, p)
    s = frame(y[..., 0, :], y[..., -1, :], p.scaling, p.spatial_dims)
    if np.any(np.abs(np.linalg.det(s)) == 0):
        raise ValueError("singular frame")
    target = np.linalg.solve(s[..., None, :, :], f[..., None])[..., 0]  # S^{-1} f, (B, L, d)
    design = basis(p) * phase(p)[:, None]
    rhs = np.einsum("ln,bld->bdn", design, target)
    return np.linalg.solve(normal_matrix(p, regularization), rhs[..., None])[..., 0]


# --- via-points ---------------------------------------------------------------------------------


def via_point_distance(y, points):
    """Min point-to-segment distance; y (B, L, d), points (M, d) or (B, M, d) -> (B, M)."""
    xp = _ns(y)
    start = y[..., None, :-1, :]  # (B, 1, L-1, d)
    seg = y[..., None, 1:, :] - start
    rel = points[..., :, None, :] - start  # (B, M, L-1, d)
    length2 = (seg**2).sum(-1)
    t = (rel * seg).sum(-1) / xp.where(length2 > 0, length2, xp.ones_like(length2))
    t = xp.clip(t, 0.0, 1.0)
    dist2 = ((rel - t[..., None] * seg) ** 2).sum(-1)
    return xp.amin(dist2, -1) ** 0.5


def box_penetration(y, centres, half_extents):
    """Depth in axis-aligned boxes; y (B, L, d), boxes (M, k) or (B, M, k) -> (B, M, L)."""
    xp = _ns(y)
    k = centres.shape[-1]
    room = half_extents[..., :, None, :] - xp.abs(y[..., None, :, :k] - centres[..., :, None, :])
    nearest = xp.amin(room, -1)  # (B, M, L)
    return xp.where(nearest > 0, nearest, 0.0 * nearest)


# --- the adjoint of docs/dynamics.md ------------------------------------------------------------


def rollout_vjp(force, y0, goal, p: Params, gy, gz, z0=None, scale=None) -> dict:
    """The discrete adjoint of ``rollout`` for incoming gradients gy, gz (B, L, d).

    Returns the gradients of force (B, L, d) and of y0, goal, z0, scale (B, d).
    """
    del y0, goal, z0  # the system is linear: the sweep needs no states
    a, ab = p.a, p.alpha_z * p.beta_z
    s = np.ones_like(force[..., 0, :]) if scale is None else scale + 0 * force[..., 0, :]
    n = force.shape[-2]
    lam_y = gy[..., -1, :]
    lam_z = gz[..., -1, :] + a * lam_y
    d_force = np.zeros_like(force)
    d_goal = np.zeros_like(lam_y)
    d_scale = np.zeros_like(lam_y)
    for k in range(n - 2, -1, -1):
        lam_z_next = lam_z
        lam_y = gy[..., k, :] + lam_y - a * ab * lam_z_next
        lam_z = gz[..., k, :] + (1 - a * p.alpha_z) * lam_z_next + (a * lam_y if k > 0 else 0)
        d_force[..., k, :] = a * s * lam_z_next
        d_goal += a * ab * lam_z_next
        d_scale += a * force[..., k, :] * lam_z_next
    return {"force": d_force, "y0": lam_y, "goal": d_goal, "z0": lam_z, "scale": d_scale}
