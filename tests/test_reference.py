"""Self-consistency of the numpy reference itself (needs no cvae_dmp build).

If these fail, the reference (not the implementation) disagrees with docs/dynamics.md.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference as ref
import torch
from helpers import CONFIGS, assert_close, config_id, random_inputs, random_walk, smooth

configs = pytest.mark.parametrize("kw", CONFIGS, ids=config_id)


@configs
def test_basis_is_a_partition_of_unity(kw):
    p = ref.Params(**kw)
    phi = ref.basis(p)
    assert phi.shape == (p.n_steps, p.n_basis)
    assert np.all(phi >= 0)
    assert_close(phi.sum(axis=1), np.ones(p.n_steps), 1e-14)


def test_phase_and_centres_span_the_run():
    """x goes from 1 to exp(-alpha_x run_time / tau); the first and last centres sit there."""
    p = ref.Params(alpha_x=3.0, tau=1.5, run_time=2.0, n_steps=11, n_basis=6)
    end = np.exp(-3.0 * 2.0 / 1.5)
    assert_close(ref.phase(p)[[0, -1]], [1.0, end], 1e-15)
    assert_close(ref.centres(p)[[0, -1]], [1.0, end], 1e-15)
    assert_close(ref.widths(p)[:2], 1 / np.diff(ref.centres(p)[:3]) ** 2, 1e-15)


def test_similarity_frame_maps_e1_onto_the_displacement():
    rng = np.random.default_rng(1)
    y0, g = rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    s = ref.frame(y0, g, "similarity")
    assert_close(s[..., :, 0], g - y0, 1e-15)
    gram = np.einsum("bji,bjk->bik", s, s)  # S^T S = |v|^2 I
    assert_close(gram, np.sum((g - y0) ** 2, -1)[:, None, None] * np.eye(2), 1e-14)


@configs
@pytest.mark.parametrize("kind", ["random_walk", "smooth_closed"])
def test_rollout_inverts_inverse_dynamics(kw, kind):
    p = ref.Params(**kw)
    rng = np.random.default_rng(2)
    if kind == "random_walk":
        y = random_walk(rng, 4, p.n_steps, p.n_dims)
    else:
        y = smooth(rng, 4, p.n_steps, p.n_dims, closed_dims=[0])
    goal, z0 = rng.normal(size=(4, p.n_dims)), rng.normal(size=(4, p.n_dims))
    for kwargs in ({}, {"goal": goal, "z0": z0}):
        f = ref.inverse_dynamics(y, p, **kwargs)
        back, _ = ref.rollout(f, y[:, 0], kwargs.get("goal", y[:, -1]), p, kwargs.get("z0"))
        assert_close(back, y, 1e-12)
        assert_close(f[:, -1], f[:, -2], 0.0)


@configs
def test_adjoint_formula_matches_torch_autograd(kw):
    p = ref.Params(**kw)
    rng = np.random.default_rng(3)
    inputs = random_inputs(rng, p, 3)
    gy, gz = rng.normal(size=(2, 3, p.n_steps, p.n_dims))
    t = {k: torch.tensor(v, requires_grad=True) for k, v in inputs.items()}
    y, z = ref.rollout(t["force"], t["y0"], t["goal"], p, t["z0"], t["scale"])
    grads = torch.autograd.grad(
        (y * torch.tensor(gy) + z * torch.tensor(gz)).sum(), list(t.values())
    )
    ours = ref.rollout_vjp(inputs.pop("force"), p=p, gy=gy, gz=gz, **inputs)
    for name, g in zip(t, grads, strict=True):
        assert_close(ours[name], g, 1e-12)


def test_torch_reference_passes_gradcheck():
    p = ref.Params(n_steps=6, n_basis=4, n_dims=2, scaling="similarity")
    rng = np.random.default_rng(4)
    w, y0, g, y, pts = (
        torch.tensor(rng.normal(size=s), requires_grad=True)
        for s in [(2, 2, 4), (2, 2), (2, 2), (2, 6, 2), (3, 2)]
    )
    assert torch.autograd.gradcheck(lambda w, y0, g: ref.forcing(w, p, y0, g), (w, y0, g))
    assert torch.autograd.gradcheck(ref.via_point_distance, (y, pts))


def test_via_point_distance_against_dense_sampling():
    """The segment distance is the limit of distances to densely sampled polyline points."""
    rng = np.random.default_rng(5)
    y = random_walk(rng, 3, 12, 2, step=0.3)
    y[:, 5] = y[:, 4]  # a zero-length segment
    pts = rng.normal(size=(7, 2)) * 2
    t = np.linspace(0, 1, 2001)[:, None]
    dense = (y[:, :-1, None] + t * (y[:, 1:, None] - y[:, :-1, None])).reshape(3, -1, 2)
    brute = np.linalg.norm(dense[:, None] - pts[None, :, None], axis=-1).min(-1)
    exact = ref.via_point_distance(y, pts)
    assert np.all(exact <= brute + 1e-12)
    assert np.all(brute - exact < 2e-3)


def test_step_reproduces_rollout():
    p = ref.Params(n_steps=20, n_dims=2)
    rng = np.random.default_rng(6)
    inp = random_inputs(rng, p, 4)
    y, z = ref.rollout(inp["force"], inp["y0"], inp["goal"], p, inp["z0"], inp["scale"])
    k = np.array([0, 3, 10, 19])
    rows = np.arange(4)
    ys, zs, k_out = ref.step(
        y[rows, k], z[rows, k], k, inp["force"], inp["goal"], p, 0, inp["scale"]
    )
    assert_close(ys, y[rows, k], 0.0)
    ys, zs, k_out = ref.step(
        y[:, 0], z[:, 0], np.zeros(4, int), inp["force"], inp["goal"], p, 19, inp["scale"]
    )
    assert_close(ys, y[:, -1], 1e-13)
    assert_close(zs, z[:, -1], 1e-13)
    assert list(k_out) == [19] * 4


@pytest.mark.parametrize("scaling", ["similarity", "paper", "none"])
def test_fitted_forcing_approximates_the_demonstration(scaling):
    """Sanity of the ridge fit: a smooth demo is reproduced closely by its 50 weights."""
    p = ref.Params(scaling=scaling)
    y = smooth(np.random.default_rng(7), 5, p.n_steps, 2)
    f = ref.forcing(ref.fit_weights(y, p), p, y[:, 0], y[:, -1])
    assert_close(f, ref.inverse_dynamics(y, p), 0.03)
    assert_close(ref.rollout(f, y[:, 0], y[:, -1], p)[0], y, 1e-3, scale=1.0)
