"""Gradients: gradcheck in float64, and the Rust adjoint against torch autograd through the
unrolled torch reference (to 1e-10 in float64)."""

from __future__ import annotations

import numpy as np
import pytest
import reference as ref
import torch
from cvae_dmp import DMPConfig, box_penetration, forcing, rollout, via_point_distance
from helpers import CONFIGS, assert_close, config_id, random_inputs, random_walk


def leaves(arrays: dict, dtype=torch.float64) -> dict:
    """Fresh leaf tensors that require grad, one per array."""
    return {k: torch.tensor(v, dtype=dtype, requires_grad=True) for k, v in arrays.items()}


def grads(loss, inputs: dict) -> dict:
    """d loss / d inputs, zeros for inputs the loss does not depend on."""
    gs = torch.autograd.grad(loss, list(inputs.values()), allow_unused=True)
    return {
        k: torch.zeros_like(x) if g is None else g
        for (k, x), g in zip(inputs.items(), gs, strict=True)
    }


def assert_grads_close(actual: dict, desired: dict, rtol: float) -> None:
    for name in desired:
        assert actual[name].dtype == desired[name].dtype, name
        assert_close(actual[name], desired[name], rtol)


def small(kw: dict | None = None) -> tuple[DMPConfig, ref.Params]:
    """A small configuration for gradcheck (finite differences on every input entry)."""
    kw = {"n_dims": 2, "n_steps": 9, "n_basis": 4, "run_time": 0.3} | (kw or {})
    return DMPConfig(**kw), ref.Params(**kw)


# --- gradcheck ----------------------------------------------------------------------------------


@pytest.mark.parametrize("return_z", [False, True])
@pytest.mark.parametrize("shared", [False, True], ids=["batched", "shared_params"])
def test_rollout_gradcheck(return_z, shared):
    cfg, p = small()
    inp = random_inputs(np.random.default_rng(0), p, 3)
    if shared:
        inp = {k: v if k == "force" else v[0] for k, v in inp.items()}
    t = leaves(inp)

    def fn(*args):
        return rollout(config=cfg, return_z=return_z, **dict(zip(t, args, strict=True)))

    assert torch.autograd.gradcheck(fn, tuple(t.values()))


@pytest.mark.parametrize(
    "kw",
    [
        {"scaling": "similarity"},
        {"scaling": "similarity", "n_dims": 1},
        {"scaling": "paper", "n_dims": 3},
        {"scaling": "none"},
        {"scaling": "similarity", "n_dims": 4},
        {"scaling": "upright", "n_dims": 4},
        {"scaling": "similarity", "n_dims": 3, "spatial_dims": 2},
    ],
    ids=config_id,
)
def test_forcing_gradcheck(kw):
    cfg, p = small(kw)
    rng = np.random.default_rng(1)
    t = leaves(
        {
            "weights": rng.normal(size=(3, p.n_dims, p.n_basis)),
            "y0": rng.normal(size=(3, p.n_dims)),
            "goal": rng.normal(size=(3, p.n_dims)),
        }
    )
    assert torch.autograd.gradcheck(lambda w, y0, g: forcing(w, cfg, y0, g), tuple(t.values()))


@pytest.mark.parametrize("points_shape", [(4, 2), (3, 4, 2)], ids=["shared", "per_trajectory"])
@pytest.mark.parametrize("single", [False, True], ids=["batch", "single"])
def test_via_point_distance_gradcheck(points_shape, single):
    """Points in generic position: a unique closest segment, at a positive distance."""
    rng = np.random.default_rng(2)
    y = random_walk(rng, 3, 7, 2, step=0.5)
    if single:
        y, points_shape = y[0], points_shape[-2:]
    t = leaves({"y": y, "points": rng.normal(size=points_shape)})
    assert torch.autograd.gradcheck(via_point_distance, (t["y"], t["points"]))


@pytest.mark.parametrize("shared", [True, False], ids=["shared", "per_trajectory"])
def test_box_penetration_gradcheck(shared):
    """Samples in generic position: inside (a unique nearest face) or outside, none on a face."""
    rng = np.random.default_rng(3)
    y = random_walk(rng, 3, 9, 3, step=0.3)
    shape = (2, 2) if shared else (3, 2, 2)
    about = y[:, [2, 6], :2]  # (3, 2, 2): boxes about samples 2 and 6
    centres = (about[0] if shared else about) + rng.normal(0.0, 0.05, shape)
    t = leaves({"y": y, "centres": centres, "half": rng.uniform(0.3, 0.6, shape)})
    depth = box_penetration(t["y"], t["centres"], t["half"])
    assert (depth > 1e-3).sum() >= 6  # enough samples inside to check
    assert torch.autograd.gradcheck(box_penetration, (t["y"], t["centres"], t["half"]))


def test_box_penetration_adjoint_matches_torch_autograd_of_the_reference():
    rng = np.random.default_rng(4)
    y = random_walk(rng, 4, 30, 4, step=0.2)
    t = leaves({"y": y, "centres": y[:, 15, :3] + 0.01, "half": rng.uniform(0.2, 0.5, (4, 3))})
    c, h = t["centres"][:, None], t["half"][:, None]
    grad = torch.from_numpy(rng.uniform(0.5, 1.5, (4, 1, 30)))
    ours = torch.autograd.grad((box_penetration(t["y"], c, h) * grad).sum(), list(t.values()))
    theirs = torch.autograd.grad((ref.box_penetration(t["y"], c, h) * grad).sum(), list(t.values()))
    for a, b in zip(ours, theirs, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-12)


# --- the adjoint against the unrolled torch reference -------------------------------------------


@pytest.mark.parametrize("kw", CONFIGS, ids=config_id)
@pytest.mark.parametrize("return_z", [False, True])
def test_rollout_adjoint_matches_unrolled_torch(kw, return_z):
    cfg, p = DMPConfig(**kw), ref.Params(**kw)
    rng = np.random.default_rng(3)
    inp = random_inputs(rng, p, 5)
    gy, gz = (torch.tensor(g) for g in rng.normal(size=(2, 5, p.n_steps, p.n_dims)))
    if not return_z:  # the loss sees y only
        gz = torch.zeros_like(gz)
    ours, theirs = leaves(inp), leaves(inp)
    out = rollout(config=cfg, return_z=return_z, **ours)
    y, z = out if return_z else (out, 0.0)
    y_ref, z_ref = ref.rollout(p=p, **theirs)
    got = grads((y * gy + z * gz).sum(), ours)
    want = grads((y_ref * gy + z_ref * gz).sum(), theirs)
    assert_grads_close(got, want, 1e-10)
    assert_close(got["force"][:, -1], np.zeros((5, p.n_dims)), 0.0)  # f[L-1] never enters


def test_rollout_adjoint_matches_the_documented_sweep():
    """The doc's adjoint formula (numpy) and the Rust backward pass agree."""
    cfg, p = DMPConfig(), ref.Params()
    rng = np.random.default_rng(4)
    inp = random_inputs(rng, p, 4)
    gy, gz = rng.normal(size=(2, 4, p.n_steps, p.n_dims))
    t = leaves(inp)
    y, z = rollout(config=cfg, return_z=True, **t)
    got = grads((y * torch.tensor(gy) + z * torch.tensor(gz)).sum(), t)
    want = ref.rollout_vjp(inp.pop("force"), p=p, gy=gy, gz=gz, **inp)
    for name, g in want.items():
        assert_close(got[name], g, 1e-10)


@pytest.mark.parametrize("scaling", ["similarity", "paper", "none"])
def test_forcing_rollout_via_chain_matches_unrolled_torch(scaling):
    """A fine-tune-like loss: via distance plus end error through forcing and rollout."""
    cfg, p = DMPConfig(scaling=scaling), ref.Params(scaling=scaling)
    rng = np.random.default_rng(5)
    arrays = {
        "weights": rng.normal(0.0, 50.0, (4, 2, p.n_basis)),
        "y0": rng.uniform(0.0, 0.3, (4, 2)),
        "goal": rng.uniform(0.7, 1.0, (4, 2)),
        "scale": rng.uniform(0.5, 2.0, (4, 2)),
        "points": rng.uniform(0.0, 1.0, (4, 3, 2)),
    }

    def loss(t, forcing_fn, rollout_fn, via_fn):
        f = forcing_fn(t["weights"], t["y0"], t["goal"])
        y = rollout_fn(f, t["y0"], t["goal"], t["scale"])
        return via_fn(y, t["points"]).sum() + ((y[:, -1] - t["goal"]) ** 2).sum()

    ours, theirs = leaves(arrays), leaves(arrays)
    got = grads(
        loss(
            ours,
            lambda w, y0, g: forcing(w, cfg, y0, g),
            lambda f, y0, g, s: rollout(f, y0, g, cfg, scale=s),
            via_point_distance,
        ),
        ours,
    )
    want = grads(
        loss(
            theirs,
            lambda w, y0, g: ref.forcing(w, p, y0, g),
            lambda f, y0, g, s: ref.rollout(f, y0, g, p, scale=s)[0],
            ref.via_point_distance,
        ),
        theirs,
    )
    assert_grads_close(got, want, 1e-10)


@pytest.mark.parametrize("points_shape", [(5, 3), (4, 5, 3)], ids=["shared", "per_trajectory"])
def test_via_point_gradient_matches_torch(points_shape):
    rng = np.random.default_rng(6)
    arrays = {"y": random_walk(rng, 4, 50, 3, step=0.2), "points": rng.normal(size=points_shape)}
    ours, theirs = leaves(arrays), leaves(arrays)
    weights = torch.tensor(rng.normal(size=(4, 5)))
    got = grads((via_point_distance(ours["y"], ours["points"]) * weights).sum(), ours)
    want = grads((ref.via_point_distance(theirs["y"], theirs["points"]) * weights).sum(), theirs)
    assert_grads_close(got, want, 1e-10)


def test_via_point_gradient_is_zero_at_distance_zero():
    rng = np.random.default_rng(7)
    y = random_walk(rng, 2, 10, 2)
    on_path = y[:, [0, 4]]  # samples: the distance is exactly 0 there, (B, 2, d)
    t = leaves({"y": y, "points": on_path})
    dist = via_point_distance(t["y"], t["points"])
    g = grads(dist.sum(), t)
    np.testing.assert_array_equal(dist.detach().numpy(), 0.0)
    for name in t:
        np.testing.assert_array_equal(g[name].numpy(), 0.0, err_msg=name)


# --- float32, partial and non-contiguous leaves -------------------------------------------------


def test_float32_gradients():
    """float32 in, float32 gradients out, close to the float64 reference."""
    cfg, p = DMPConfig(), ref.Params()
    inp = random_inputs(np.random.default_rng(8), p, 3)
    inp = {k: v.astype(np.float32).astype(np.float64) for k, v in inp.items()}
    ours, theirs = leaves(inp, torch.float32), leaves(inp)
    got = grads(rollout(config=cfg, **ours)[:, ::7].sum(), ours)
    want = grads(ref.rollout(p=p, **theirs)[0][:, ::7].sum(), theirs)
    for name in want:
        assert got[name].dtype == torch.float32, name
        assert_close(got[name], want[name], 1e-5)


def test_only_some_inputs_require_grad():
    cfg, p = DMPConfig(), ref.Params()
    inp = random_inputs(np.random.default_rng(9), p, 2)
    plain = {k: torch.tensor(v) for k, v in inp.items()}
    assert not rollout(config=cfg, **plain).requires_grad
    force = plain["force"].clone().requires_grad_(True)
    y = rollout(config=cfg, **(plain | {"force": force}))
    assert y.requires_grad
    (g,) = torch.autograd.grad(y.sum(), [force])
    all_leaves = leaves(inp)
    want = grads(ref.rollout(p=p, **all_leaves)[0].sum(), all_leaves)["force"]
    assert_close(g, want, 1e-10)


def test_gradient_reaches_non_contiguous_leaves():
    """A transposed and a strided view as inputs: gradients land on the underlying leaves."""
    cfg, p = DMPConfig(), ref.Params()
    rng = np.random.default_rng(10)
    inp = random_inputs(rng, p, 3)
    raw = {
        "force": torch.tensor(inp["force"].transpose(0, 2, 1).copy(), requires_grad=True),
        "y0": torch.tensor(np.repeat(inp["y0"], 2, axis=1), requires_grad=True),
    }
    force, y0 = raw["force"].transpose(1, 2), raw["y0"][:, ::2]
    assert not force.is_contiguous() and not y0.is_contiguous()
    got = grads(rollout(force, y0, torch.tensor(inp["goal"]), cfg).pow(2).sum(), raw)
    want_leaves = leaves({"force": inp["force"], "y0": inp["y0"]})
    y_ref = ref.rollout(want_leaves["force"], want_leaves["y0"], torch.tensor(inp["goal"]), p)[0]
    want = grads(y_ref.pow(2).sum(), want_leaves)
    assert_close(got["force"].transpose(1, 2), want["force"], 1e-10)
    assert_close(got["y0"][:, ::2], want["y0"], 1e-10)
    assert_close(got["y0"][:, 1::2], np.zeros_like(inp["y0"]), 0.0)
