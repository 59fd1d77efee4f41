"""The Rust core against the numpy reference: rollout, inverse dynamics, weights, step,
via-points, boxes.

float64 results must agree to 1e-12 and float32 results to 1e-5, both relative to the scale of
the values compared (``helpers.assert_close``).
"""

from __future__ import annotations

import numpy as np
import pytest
import reference as ref
from cvae_dmp import (
    DMPConfig,
    box_penetration,
    fit_weights,
    forcing,
    inverse_dynamics,
    rollout,
    step,
    via_point_distance,
)
from cvae_dmp.dynamics import frame_matrices
from helpers import (
    BATCHES,
    CONFIGS,
    assert_close,
    config_id,
    random_inputs,
    random_walk,
    smooth,
    to_numpy,
)
from hypothesis import assume, given, settings
from hypothesis import strategies as st

configs = pytest.mark.parametrize("kw", CONFIGS, ids=config_id)
batches = pytest.mark.parametrize("b", BATCHES)
# (dtype, tolerance); the reference always runs in float64 on the (rounded) inputs.
dtypes = pytest.mark.parametrize(
    ("dtype", "tol"), [(np.float64, 1e-12), (np.float32, 1e-5)], ids=["f64", "f32"]
)


def setup(kw: dict) -> tuple[DMPConfig, ref.Params]:
    """The configuration under test and its reference twin."""
    return DMPConfig(**kw), ref.Params(**kw)


def cast(arrays: dict, dtype) -> tuple[dict, dict]:
    """``arrays`` cast to ``dtype``, and the same rounded values in float64."""
    low = {k: v.astype(dtype) for k, v in arrays.items()}
    return low, {k: v.astype(np.float64) for k, v in low.items()}


def check_dtype(out, dtype) -> None:
    assert isinstance(out, np.ndarray) and out.dtype == dtype, (type(out), out.dtype)


# --- rollout and inverse dynamics ---------------------------------------------------------------


@configs
@batches
@dtypes
def test_rollout_matches_reference(kw, b, dtype, tol):
    cfg, p = setup(kw)
    inp, exact = cast(random_inputs(np.random.default_rng(b), p, b), dtype)
    y, z = rollout(**inp, config=cfg, return_z=True)
    y_ref, z_ref = ref.rollout(p=p, **exact)
    for out, want in [(y, y_ref), (z, z_ref)]:
        check_dtype(out, dtype)
        assert_close(out, want, tol)
    # defaults: z0 = 0, scale = 1
    y = rollout(inp["force"], inp["y0"], inp["goal"], cfg)
    assert_close(y, ref.rollout(exact["force"], exact["y0"], exact["goal"], p)[0], tol)


@configs
def test_rollout_broadcasts_unbatched_parameters(kw):
    """y0, goal, z0, scale of shape (d,) act like the same row repeated over the batch."""
    cfg, p = setup(kw)
    inp = random_inputs(np.random.default_rng(0), p, 4)
    shared = {k: v[0] for k, v in inp.items() if k != "force"}
    y, z = rollout(inp["force"], config=cfg, return_z=True, **shared)
    y_ref, z_ref = ref.rollout(inp["force"], p=p, **shared)
    assert_close(y, y_ref, 1e-12)
    assert_close(z, z_ref, 1e-12)


@configs
@batches
@dtypes
def test_inverse_dynamics_matches_reference(kw, b, dtype, tol):
    cfg, p = setup(kw)
    rng = np.random.default_rng(b)
    arrays = {
        "y": random_walk(rng, b, p.n_steps, p.n_dims),
        "goal": rng.normal(size=(b, p.n_dims)),
        "z0": rng.normal(size=(b, p.n_dims)),
    }
    inp, exact = cast(arrays, dtype)
    for keys in [("y",), ("y", "goal"), ("y", "z0"), ("y", "goal", "z0")]:
        f = inverse_dynamics(config=cfg, **{k: inp[k] for k in keys})
        check_dtype(f, dtype)
        assert_close(f, ref.inverse_dynamics(p=p, **{k: exact[k] for k in keys}), tol)


def demonstrations(rng, p: ref.Params, b: int) -> list[np.ndarray]:
    """Trajectory batches (B, L, d): random walks, smooth reaches, closed in one or all dims."""
    return [
        random_walk(rng, b, p.n_steps, p.n_dims),
        smooth(rng, b, p.n_steps, p.n_dims),
        smooth(rng, b, p.n_steps, p.n_dims, closed_dims=[0]),
        smooth(rng, b, p.n_steps, p.n_dims, closed_dims=range(p.n_dims)),
    ]


@configs
@batches
def test_rollout_of_inverse_dynamics_is_the_identity(kw, b):
    cfg, p = setup(kw)
    rng = np.random.default_rng(b)
    for y in demonstrations(rng, p, b):
        back = rollout(inverse_dynamics(y, cfg), y[:, 0], y[:, -1], cfg)
        assert_close(back, y, 1e-12)
        goal, z0 = rng.normal(size=(2, b, p.n_dims))
        f = inverse_dynamics(y, cfg, goal=goal, z0=z0)
        assert_close(rollout(f, y[:, 0], goal, cfg, z0=z0), y, 1e-12)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    n_steps=st.integers(2, 300),
    n_dims=st.integers(1, 3),
    alpha_z=st.floats(1.0, 60.0),
    tau=st.floats(0.2, 3.0),
    run_time=st.floats(0.2, 3.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_identity_over_random_configurations(n_steps, n_dims, alpha_z, tau, run_time, seed):
    # A well damped recurrence (inside the stability bound): round-off is not amplified.
    assume(run_time / (n_steps - 1) / tau * alpha_z < 1.0)
    cfg = DMPConfig(
        n_dims=n_dims, n_steps=n_steps, alpha_z=alpha_z, tau=tau, run_time=run_time, scaling="none"
    )
    y = random_walk(np.random.default_rng(seed), 3, n_steps, n_dims)
    assert_close(rollout(inverse_dynamics(y, cfg), y[:, 0], y[:, -1], cfg), y, 1e-12)


# --- weights ------------------------------------------------------------------------------------


def fit_tolerance(p: ref.Params, regularization: float) -> float:
    """1e-12, or round-off amplified by the condition number of the normal matrix if larger."""
    cond = np.linalg.cond(ref.normal_matrix(p, regularization))
    return max(1e-12, 100 * np.finfo(float).eps * cond)


def assert_normal_equations_hold(w, want, p: ref.Params, regularization: float, rtol: float):
    """M w = M w_ref = A^T S^-1 f to the backward error of a stable solve, rtol ||M|| |w|."""
    normal = ref.normal_matrix(p, regularization)
    residual = (to_numpy(w) - want) @ normal
    scale = np.linalg.norm(normal, 2) * np.abs(want).max() + np.abs(want @ normal).max()
    assert_close(residual, np.zeros_like(residual), rtol, scale=scale)


@configs
@batches
@pytest.mark.parametrize("regularization", [1e-8, 1e-3])
def test_fit_weights_matches_reference(kw, b, regularization):
    """Weights to conditioning-scaled round-off; the normal equations to 1e-12."""
    cfg, p = setup(kw)
    y = random_walk(np.random.default_rng(b), b, p.n_steps, p.n_dims)
    w = fit_weights(y, cfg, regularization=regularization)
    check_dtype(w, np.float64)
    want = ref.fit_weights(y, p, regularization)
    assert_close(w, want, fit_tolerance(p, regularization))
    assert_normal_equations_hold(w, want, p, regularization, 1e-12)


def test_fit_weights_float32_solves_the_normal_equations():
    cfg, p = setup({})
    y = random_walk(np.random.default_rng(0), 8, p.n_steps, p.n_dims)
    w = fit_weights(y.astype(np.float32), cfg)
    check_dtype(w, np.float32)
    want = ref.fit_weights(y.astype(np.float32).astype(np.float64), p)
    assert_normal_equations_hold(w, want, p, 1e-8, 1e-5)


def test_fit_weights_default_regularization():
    cfg, p = setup({})
    y = random_walk(np.random.default_rng(1), 2, p.n_steps, p.n_dims)
    assert_close(fit_weights(y, cfg), fit_weights(y, cfg, regularization=1e-8), 1e-14)


@pytest.mark.parametrize("scaling", ["similarity", "none"])
def test_fit_weights_with_start_equal_to_end_in_one_dimension(scaling):
    """Only "paper" is singular there; the others fit it like any demonstration."""
    cfg, p = setup({"scaling": scaling})
    y = smooth(np.random.default_rng(2), 3, p.n_steps, 2, closed_dims=[1])
    assert_close(fit_weights(y, cfg), ref.fit_weights(y, p), fit_tolerance(p, 1e-8))


@pytest.mark.parametrize("scaling", ["similarity", "paper", "none"])
def test_fitted_forcing_approximates_inverse_dynamics(scaling):
    """Sanity: 50 weights reproduce a smooth demonstration's force and path closely."""
    cfg = DMPConfig(scaling=scaling)
    y = smooth(np.random.default_rng(3), 5, cfg.n_steps, 2)
    f = forcing(fit_weights(y, cfg), cfg, y[:, 0], y[:, -1])
    assert_close(f, inverse_dynamics(y, cfg), 0.03)
    assert_close(rollout(f, y[:, 0], y[:, -1], cfg), y, 1e-3, scale=1.0)


@configs
@batches
@dtypes
def test_forcing_matches_reference(kw, b, dtype, tol):
    cfg, p = setup(kw)
    rng = np.random.default_rng(b)
    arrays = {
        "weights": rng.normal(0.0, 100.0, (b, p.n_dims, p.n_basis)),
        "y0": rng.uniform(-1.0, 1.0, (b, p.n_dims)),
        "goal": rng.uniform(-1.0, 1.0, (b, p.n_dims)),
    }
    inp, exact = cast(arrays, dtype)
    f = forcing(config=cfg, **inp)
    check_dtype(f, dtype)
    assert_close(f, ref.forcing(p=p, **exact), tol)
    shared = {"y0": exact["y0"][0], "goal": exact["goal"][0]}  # (d,) broadcasts
    assert_close(
        forcing(exact["weights"], cfg, **shared), ref.forcing(exact["weights"], p, **shared), 1e-12
    )


# --- step ---------------------------------------------------------------------------------------


def rolled(kw: dict, b: int, seed: int = 0):
    """Configurations, random inputs and their reference rollout (y, z each (B, L, d))."""
    cfg, p = setup(kw)
    inp = random_inputs(np.random.default_rng(seed), p, b)
    return cfg, p, inp, ref.rollout(p=p, **inp)


@configs
def test_single_steps_reproduce_rollout(kw):
    cfg, p, inp, (y_ref, z_ref) = rolled(kw, 5)
    y, z, k = inp["y0"], inp["z0"], np.zeros(5, dtype=np.int64)
    for i in range(1, p.n_steps):
        y, z, k = step(y, z, k, inp["force"], inp["goal"], cfg, scale=inp["scale"])
        assert_close(y, y_ref[:, i], 1e-12, scale=np.abs(y_ref).max())
        assert_close(z, z_ref[:, i], 1e-12, scale=np.abs(z_ref).max())
        np.testing.assert_array_equal(to_numpy(k), i)


@configs
def test_multi_step_from_mixed_indices_reproduces_rollout(kw):
    cfg, p, inp, (y_ref, z_ref) = rolled(kw, 6)
    rng = np.random.default_rng(1)
    n = max(1, (p.n_steps - 1) // 2)
    k = rng.integers(0, p.n_steps - n, size=6)
    rows = np.arange(6)
    y, z, k_out = step(
        y_ref[rows, k],
        z_ref[rows, k],
        k,
        inp["force"],
        inp["goal"],
        cfg,
        n_steps=n,
        scale=inp["scale"],
    )
    assert_close(y, y_ref[rows, k + n], 1e-12, scale=np.abs(y_ref).max())
    assert_close(z, z_ref[rows, k + n], 1e-12, scale=np.abs(z_ref).max())
    np.testing.assert_array_equal(to_numpy(k_out), k + n)


def test_step_scalar_index_broadcasts():
    cfg, _, inp, (y_ref, z_ref) = rolled({}, 4)
    state = (y_ref[:, 10], z_ref[:, 10])
    y, z, k = step(*state, 10, inp["force"], inp["goal"], cfg, n_steps=5, scale=inp["scale"])
    assert_close(y, y_ref[:, 15], 1e-12, scale=np.abs(y_ref).max())
    assert_close(z, z_ref[:, 15], 1e-12, scale=np.abs(z_ref).max())
    np.testing.assert_array_equal(to_numpy(k), 15)


@pytest.mark.parametrize("n", [1, 7, 300])
def test_step_past_the_end_uses_zero_force(n):
    """From anywhere near the end, steps beyond L-2 ignore the force (reference with f = 0)."""
    kw = {"n_steps": 40}
    cfg, p, inp, (y_ref, z_ref) = rolled(kw, 4)
    k = np.array([30, 38, 39, 45])
    rows, idx = np.arange(4), np.minimum(k, p.n_steps - 1)
    state = (y_ref[rows, idx], z_ref[rows, idx])
    y, z, k_out = step(*state, k, inp["force"], inp["goal"], cfg, n_steps=n)
    y_want, z_want, _ = ref.step(*state, k, inp["force"], inp["goal"], p, n)
    assert_close(y, y_want, 1e-12, scale=np.abs(y_ref).max())
    assert_close(z, z_want, 1e-12, scale=np.abs(z_ref).max())
    np.testing.assert_array_equal(to_numpy(k_out), k + n)
    # an enormous force after the end changes nothing
    big = inp["force"].copy()
    big[:, -1] = 1e6
    assert_close(
        step(*state, np.full(4, 39), big, inp["goal"], cfg, n_steps=n)[0],
        step(*state, np.full(4, 39), inp["force"], inp["goal"], cfg, n_steps=n)[0],
        0.0,
    )


def test_step_settles_on_a_changed_goal():
    cfg, p, inp, (y_ref, z_ref) = rolled({"n_steps": 50}, 3)
    new_goal = inp["goal"] + np.array([0.5, -0.3])
    state = (y_ref[:, 20], z_ref[:, 20], np.full(3, 20))
    y, z, _ = step(*state, inp["force"], new_goal, cfg, n_steps=5)
    y_want, z_want, _ = ref.step(*state, inp["force"], new_goal, p, 5)
    assert_close(y, y_want, 1e-12, scale=np.abs(y_ref).max())
    assert_close(z, z_want, 1e-12, scale=np.abs(z_ref).max())
    y_old, _, _ = step(*state, inp["force"], inp["goal"], cfg, n_steps=5)
    assert np.abs(to_numpy(y) - to_numpy(y_old)).min() > 1e-6
    y, z, _ = step(y, z, np.full(3, 25), inp["force"], new_goal, cfg, n_steps=3000)
    assert_close(y, new_goal, 1e-9, scale=1.0)
    assert_close(z, np.zeros_like(z), 1e-9, scale=1.0)


def test_step_float32():
    cfg, p, inp, _ = rolled({}, 3)
    low, exact = cast(inp, np.float32)
    k = np.array([0, 50, 99])

    def advance(fn, a, config):
        return fn(a["y0"], a["z0"], k, a["force"], a["goal"], config, n_steps=10, scale=a["scale"])

    y, z, _ = advance(step, low, cfg)
    y_want, z_want, _ = advance(ref.step, exact, p)
    for out, want in [(y, y_want), (z, z_want)]:
        check_dtype(out, np.float32)
        assert_close(out, want, 1e-5)


# --- via-point distance -------------------------------------------------------------------------


def via_points(rng, y: np.ndarray, m: int) -> np.ndarray:
    """(M, d) points: generic, beyond both ends, on samples and on a segment's interior."""
    first, last = y[0, 0], y[0, -1]
    special = [
        first - 0.7 * (y[0, 1] - first),  # beyond the start, along the first segment
        last + 1.3 * (last - y[0, -2]),  # beyond the end, along the last segment
        y[0, y.shape[1] // 2],  # on a sample
        0.25 * first + 0.75 * y[0, 1],  # inside the first segment
    ]
    return np.concatenate([np.stack(special), rng.normal(size=(m, y.shape[-1]))])


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("n", [2, 5, 100])
@batches
@dtypes
def test_via_point_distance_matches_reference(d, n, b, dtype, tol):
    rng = np.random.default_rng(n * d)
    y = random_walk(rng, b, n, d, step=0.3)
    if n > 3:
        y[:, 3] = y[:, 2]  # a zero-length segment
    arrays = {"y": y, "points": via_points(rng, y, 6)}
    arrays["batched"] = arrays["points"] + rng.normal(0.0, 0.1, (b, *arrays["points"].shape))
    inp, exact = cast(arrays, dtype)
    for pts in ["points", "batched"]:
        dist = via_point_distance(inp["y"], inp[pts])
        check_dtype(dist, dtype)
        assert_close(dist, ref.via_point_distance(exact["y"], exact[pts]), tol)
    on_path = via_point_distance(y, arrays["points"])[0, 2:4]
    assert_close(on_path, np.zeros(2), 1e-12, scale=np.abs(y).max())


# --- box penetration ------------------------------------------------------------------------


@pytest.mark.parametrize(("d", "k"), [(1, 1), (2, 2), (3, 2), (4, 3)])
@batches
@dtypes
def test_box_penetration_matches_reference(d, k, b, dtype, tol):
    rng = np.random.default_rng(10 * d + k)
    y = random_walk(rng, b, 40, d, step=0.2)
    centres = rng.normal(size=(5, k))
    centres[0] = y[0, 20, :k]  # a box about a sample: some samples inside
    half = rng.uniform(0.2, 1.0, size=(5, k))
    half[1] = 0.0  # a flat box: nothing lies inside it
    arrays = {"y": y, "centres": centres, "half": half}
    arrays["batched_centres"] = centres + rng.normal(0.0, 0.1, (b, 5, k))
    arrays["batched_half"] = np.broadcast_to(half, (b, 5, k)).copy()
    inp, exact = cast(arrays, dtype)
    for c, h in [("centres", "half"), ("batched_centres", "batched_half")]:
        depth = box_penetration(inp["y"], inp[c], inp[h])
        check_dtype(depth, dtype)
        assert depth.shape == (b, 5, 40)
        assert_close(depth, ref.box_penetration(exact["y"], exact[c], exact[h]), tol)
    depth = box_penetration(y, centres, half)
    assert depth[0, 0, 20] == pytest.approx(half[0].min(), abs=1e-15)
    assert (depth[:, 1] == 0).all()


def test_box_penetration_is_zero_on_the_surface_and_outside():
    """A sample on a face, an edge, a corner or outside lies at depth 0 exactly."""
    y = np.array([[1.0, 0.0], [1.0, 0.5], [-1.0, -0.5], [1.5, 0.0], [0.5, 0.25], [0.0, 0.0]])
    depth = box_penetration(y, [[0.0, 0.0]], [[1.0, 0.5]])
    np.testing.assert_array_equal(depth, [[0.0, 0.0, 0.0, 0.0, 0.25, 0.5]])


@pytest.mark.parametrize(
    ("scaling", "keeps_vertical"), [("similarity", False), ("upright", True)], ids=str
)
def test_a_3d_frame_maps_the_learned_shape_onto_a_new_start_and_goal(scaling, keeps_vertical):
    """(x, y, z, gripper): the weights of a demo, played for a new start and goal, give the
    demo's path moved by ``M = S_new S_demo^-1`` (a similarity of the spatial group; for
    "upright" a planar one with heights kept) plus, in the dimensions that ``M`` leaves
    alone, the plain attractor's response to the change of goal."""
    cfg = DMPConfig(n_dims=4, scaling=scaling)
    t = np.linspace(0.0, 1.0, cfg.n_steps)[:, None]
    demo = np.hstack([t, 0.4 * t**2, 0.3 * np.sin(np.pi * t), (t > 0.5) * 1.0])
    weights = fit_weights(demo, cfg)
    y0, goal = np.array([0.2, -0.1, 0.5, 0.0]), np.array([-0.4, 0.6, 0.9, 1.0])
    played = rollout(forcing(weights, cfg, y0, goal), y0, goal, cfg)
    refit = rollout(forcing(weights, cfg, demo[0], demo[-1]), demo[0], demo[-1], cfg)
    move = frame_matrices(y0, goal, cfg) @ frame_matrices(demo[0], demo[-1], cfg, inverse=True)
    shift = (goal - y0) - move @ (demo[-1] - demo[0])
    attractor = rollout(np.zeros_like(demo), np.zeros(4), shift, cfg)
    np.testing.assert_allclose(played, y0 + (refit - demo[0]) @ move.T + attractor, atol=1e-12)
    spatial = move[:3, :3]
    gain = np.linalg.norm(goal[:2] - y0[:2]) / np.linalg.norm(demo[-1, :2] - demo[0, :2])
    if keeps_vertical:
        np.testing.assert_allclose(move[2], [0.0, 0.0, 1.0, 0.0], atol=1e-15)
        np.testing.assert_allclose(
            spatial[:2, :2] @ spatial[:2, :2].T, gain**2 * np.eye(2), atol=1e-12
        )
    else:
        gain = np.linalg.norm(goal[:3] - y0[:3]) / np.linalg.norm(demo[-1, :3] - demo[0, :3])
        np.testing.assert_allclose(spatial @ spatial.T, gain**2 * np.eye(3), atol=1e-12)
        assert np.linalg.det(spatial) > 0
        np.testing.assert_allclose(shift[:3], 0.0, atol=1e-12)
    np.testing.assert_allclose(move[3], [0.0, 0.0, 0.0, 1.0], atol=0)


@pytest.mark.parametrize(
    ("scaling", "goal"),
    [("similarity", [-1.0, 0.0, 0.0, 3.0]), ("upright", [0.0, 0.0, 1.0, 0.0])],
)
def test_an_undefined_3d_frame_is_an_error_naming_the_trajectory(scaling, goal):
    cfg = DMPConfig(n_dims=4, scaling=scaling)
    y0 = np.zeros((2, 4))
    goals = np.array([[1.0, 0.5, 0.0, 0.0], goal])
    with pytest.raises(ValueError, match="trajectory 1"):
        frame_matrices(y0, goals, cfg)
    with pytest.raises(ValueError, match="trajectory 1"):
        fit_weights(np.linspace(y0, goals, cfg.n_steps, axis=1), cfg)
