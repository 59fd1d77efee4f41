"""cvae_dmp.orientation: unit-quaternion DMPs in the log space of the goal, against scipy's
rotations and a plain numpy loop of the recurrence."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from cvae_dmp import DMPConfig, fit_weights, forcing, orientation
from cvae_dmp.errors import ArgumentTypeError, ConfigError, DataError, ShapeError
from scipy.spatial.transform import Rotation

CONFIG = DMPConfig(n_dims=3, n_steps=60, scaling="none")


def _xyzw(q: np.ndarray) -> np.ndarray:
    return q[..., [1, 2, 3, 0]]


def _wxyz(q: np.ndarray) -> np.ndarray:
    return q[..., [3, 0, 1, 2]]


def _reference_log(q: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """scipy's rotation vector of ``q ⊗ conj(goal)``, q (M, 4), goal (4,)."""
    return (Rotation.from_quat(_xyzw(q)) * Rotation.from_quat(_xyzw(goal)).inv()).as_rotvec()


def _reference_exp(y: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """scipy's ``exp(y / 2) ⊗ goal`` as (w, x, y, z) with the sign of ``w`` free."""
    return _wxyz((Rotation.from_rotvec(y) * Rotation.from_quat(_xyzw(goal))).as_quat())


def _reference_rollout(force, q0, goal, config, z0, scale) -> np.ndarray:
    """The recurrence of docs/dynamics.md on the rotation vector, goal 0, one loop."""
    a = config.dt / config.tau
    y = _reference_log(q0[None], goal)[0]
    z = z0.copy()
    track = [y.copy()]
    for k in range(config.n_steps - 1):
        z = z + a * (config.alpha_z * (config.beta_z * (0 - y) - z) + scale * force[k])
        y = y + a * z
        track.append(y.copy())
    return _reference_exp(np.array(track), goal)


def _reference_ude(force, q0, goal, config, z0, scale) -> np.ndarray:
    """Ude et al.'s recurrence (semi-implicit Euler on the angular velocity), one loop."""
    a = config.dt / config.tau
    q, eta = Rotation.from_quat(_xyzw(q0)), z0.copy()
    track = [q]
    for k in range(config.n_steps - 1):
        error = (Rotation.from_quat(_xyzw(goal)) * q.inv()).as_rotvec()
        eta = eta + a * (config.alpha_z * (config.beta_z * error - eta) + scale * force[k])
        q = Rotation.from_rotvec(a * eta) * q
        track.append(q)
    return _wxyz(np.array([r.as_quat() for r in track]))


REFERENCES = {"log": _reference_rollout, "ude": _reference_ude}


def _same_orientations(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation angle between unit quaternions, radians, shape of the leading axes:
    ``4 atan2(|a - s b|, |a + s b|)`` with ``s`` the sign of ``a . b`` (exact near 0, where
    ``2 acos |a . b|`` is not)."""
    s = np.where((a * b).sum(-1, keepdims=True) < 0, -1.0, 1.0)
    return 4 * np.arctan2(np.linalg.norm(a - s * b, axis=-1), np.linalg.norm(a + s * b, axis=-1))


def _random_quaternions(rng: np.random.Generator, *shape: int) -> np.ndarray:
    q = rng.normal(size=(*shape, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def test_the_maps_are_scipys_rotation_vectors_and_ignore_the_sign() -> None:
    rng = np.random.default_rng(0)
    q, goal = _random_quaternions(rng, 3, 40), _random_quaternions(rng, 3)
    y = orientation.log_map(q, goal)
    for b in range(3):
        np.testing.assert_allclose(y[b], _reference_log(q[b], goal[b]), atol=1e-13)
    np.testing.assert_array_equal(orientation.log_map(-q, goal), y)
    np.testing.assert_array_equal(orientation.log_map(q, -goal), y)
    back = orientation.exp_map(y, goal)
    assert _same_orientations(back, q).max() < 1e-14
    np.testing.assert_allclose(np.linalg.norm(back, axis=-1), 1.0, atol=1e-15)
    assert np.linalg.norm(y, axis=-1).max() <= np.pi
    # rotation vectors whose squares overflow still map to unit quaternions (hypothesis found it)
    huge = orientation.exp_map(np.full((1, 2, 3), 1e154), goal[:1])
    np.testing.assert_allclose(np.linalg.norm(huge, axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize("formulation", ["log", "ude"])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_rollout_is_its_recurrence(dtype: type, formulation: str) -> None:
    rng = np.random.default_rng(1)
    force = rng.normal(scale=20.0, size=(4, CONFIG.n_steps, 3))
    q0, goal = _random_quaternions(rng, 4), _random_quaternions(rng, 4)
    z0, scale = rng.normal(size=(4, 3)), rng.uniform(0.5, 1.5, size=(4, 3))
    q, z = orientation.rollout(
        *(v.astype(dtype) for v in (force, q0, goal)),
        CONFIG,
        z0=z0.astype(dtype),
        scale=scale.astype(dtype),
        return_z=True,
        formulation=formulation,
    )
    assert q.dtype == dtype and q.shape == (4, CONFIG.n_steps, 4) and z.shape == force.shape
    tolerance = 1e-12 if dtype == np.float64 else 1e-4
    for b in range(4):
        wanted = REFERENCES[formulation](force[b], q0[b], goal[b], CONFIG, z0[b], scale[b])
        assert _same_orientations(q[b].astype(np.float64), wanted).max() < tolerance
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=10 * np.finfo(dtype).eps)


def _track(rng: np.random.Generator, degrees: float, n: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Smooth tracks (n, L, 4) from ``degrees`` away to a random goal, with their goals."""
    s = np.linspace(0, 1, CONFIG.n_steps)[:, None]
    axes = rng.normal(size=(n, 1, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    wobble = 0.2 * (1 - np.cos(2 * np.pi * s)) * rng.normal(size=(n, 1, 3))  # at rest at both ends
    y = axes * np.radians(degrees) * (1 - s**2 * (3 - 2 * s)) + wobble
    goal = _random_quaternions(rng, n)
    return np.stack([_reference_exp(y[b], goal[b]) for b in range(n)]), goal


@pytest.mark.parametrize("formulation", ["log", "ude"])
@pytest.mark.parametrize("degrees", [1e-6, 30.0, 120.0, 179.0])
def test_inverse_dynamics_reproduces_a_track_whatever_its_signs(
    degrees: float, formulation: str
) -> None:
    rng = np.random.default_rng(2)
    q, goal = _track(rng, degrees)
    signs = rng.choice([-1.0, 1.0], size=(*q.shape[:2], 1))
    force = orientation.inverse_dynamics(q * signs, CONFIG, formulation=formulation)
    back = orientation.rollout(force, q[:, 0], goal, CONFIG, formulation=formulation)
    assert _same_orientations(back, q).max() <= 1e-12
    unsigned = orientation.inverse_dynamics(q, CONFIG, formulation=formulation)
    np.testing.assert_array_equal(force, unsigned)
    # the goal given is the last sample, to round-off
    given = orientation.inverse_dynamics(q, CONFIG, goal=goal, formulation=formulation)
    np.testing.assert_allclose(given, force, rtol=0, atol=1e-10 * np.abs(force).max())


def test_the_goal_is_reached_from_half_a_turn_away() -> None:
    config = DMPConfig(n_dims=3, n_steps=400, run_time=4.0, scaling="none")
    goal = np.array([0.5, 0.5, -0.5, 0.5])
    q0 = orientation.exp_map(np.array([[0.0, 0.0, np.pi]]), goal)[0]  # 180 degrees
    for start in (q0, -q0):
        q = orientation.rollout(np.zeros((config.n_steps, 3)), start, goal, config)
        assert _same_orientations(q[0], start) < 1e-15
        assert _same_orientations(q[-1], goal) < 1e-9
        np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-15)


@pytest.mark.parametrize("formulation", ["log", "ude"])
def test_stepping_gives_the_rollout_and_follows_a_moving_goal(formulation: str) -> None:
    rng = np.random.default_rng(3)
    force = rng.normal(scale=10.0, size=(2, CONFIG.n_steps, 3))
    q0, goal = _random_quaternions(rng, 2), _random_quaternions(rng, 2)
    q_all = orientation.rollout(force, q0, goal, CONFIG, formulation=formulation)
    q, z, k = q0, np.zeros((2, 3)), 0
    for i in range(1, CONFIG.n_steps):
        q, z, k = orientation.step(q, z, k, force, goal, CONFIG, formulation=formulation)
        assert _same_orientations(q, q_all[:, i]).max() < 1e-12
    np.testing.assert_array_equal(k, [CONFIG.n_steps - 1] * 2)
    moved = _random_quaternions(rng, 2)
    q, _, _ = orientation.step(q, z, k, force, moved, CONFIG, 2000, formulation=formulation)
    assert _same_orientations(q, moved).max() < 1e-9


def test_fitted_weights_give_the_track_back() -> None:
    rng = np.random.default_rng(4)
    q, goal = _track(rng, 90.0)
    weights = orientation.fit_weights(q, CONFIG)
    assert weights.shape == (5, 3, CONFIG.n_basis)
    tangent = orientation.log_map(q, q[:, -1])
    np.testing.assert_allclose(weights, fit_weights(tangent, CONFIG), rtol=1e-12, atol=1e-9)
    force = orientation.forcing(weights, CONFIG, q[:, 0], q[:, -1])
    np.testing.assert_allclose(
        force, forcing(weights, CONFIG, tangent[:, 0], np.zeros((5, 3))), rtol=1e-12, atol=1e-9
    )
    back = orientation.rollout(force, q[:, 0], goal, CONFIG)
    assert _same_orientations(back, q).max() < 0.01


def test_a_track_across_half_a_turn_from_its_goal_is_warned_of_in_the_log_space() -> None:
    """A turn of 270 degrees about one axis to the goal: 180 degrees from it two thirds of
    the way back, where the log-space track jumps."""
    s = np.linspace(0, 1, CONFIG.n_steps)[:, None]
    y = np.radians(270) * (1 - s**2 * (3 - 2 * s)) * np.array([[0.0, 0.0, 1.0]])
    goal = np.array([1.0, 0.0, 0.0, 0.0])
    track = orientation.exp_map(y, goal)
    with pytest.warns(UserWarning, match=r"1 track\(s\) cross 180 degrees .* formulation='ude'"):
        orientation.fit_weights(track, CONFIG)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        orientation.fit_weights(track, CONFIG, formulation="ude")
        orientation.fit_weights(_track(np.random.default_rng(8), 170.0)[0], CONFIG)


def _random_inputs(dtype: torch.dtype, steps: int = 20) -> tuple[DMPConfig, list[torch.Tensor]]:
    config = DMPConfig(n_dims=3, n_steps=steps, scaling="none")
    rng = np.random.default_rng(5)
    arrays = [
        rng.normal(scale=10.0, size=(2, steps, 3)),
        _random_quaternions(rng, 2),
        _random_quaternions(rng, 2),
        rng.normal(size=(2, 3)),
        rng.uniform(0.5, 1.5, size=(2, 3)),
    ]
    return config, [torch.tensor(a, dtype=dtype, requires_grad=True) for a in arrays]


@pytest.mark.parametrize("formulation", ["log", "ude"])
def test_rollout_passes_gradcheck(formulation: str) -> None:
    config, (force, q0, goal, z0, scale) = _random_inputs(torch.float64)

    def rolled(*args: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return orientation.rollout(
            *args[:3], config, z0=args[3], scale=args[4], return_z=True, formulation=formulation
        )

    assert torch.autograd.gradcheck(rolled, (force, q0, goal, z0, scale))


def test_the_maps_pass_gradcheck() -> None:
    rng = np.random.default_rng(7)
    q = torch.tensor(_random_quaternions(rng, 2, 5), requires_grad=True)
    y = torch.tensor(rng.normal(size=(2, 5, 3)), requires_grad=True)
    goal = torch.tensor(_random_quaternions(rng, 2), requires_grad=True)
    assert torch.autograd.gradcheck(orientation.log_map, (q, goal))
    assert torch.autograd.gradcheck(orientation.exp_map, (y, goal))
    np.testing.assert_array_equal(
        orientation.log_map(q, goal).detach().numpy(),
        orientation.log_map(q.detach().numpy(), goal.detach().numpy()),
    )


def test_forcing_passes_gradcheck() -> None:
    config = DMPConfig(n_dims=3, n_steps=20, n_basis=6, scaling="paper")
    rng = np.random.default_rng(6)
    weights = torch.tensor(rng.normal(size=(2, 3, 6)), requires_grad=True)
    q0, goal = (torch.tensor(_random_quaternions(rng, 2), requires_grad=True) for _ in range(2))
    assert torch.autograd.gradcheck(
        lambda *args: orientation.forcing(args[0], config, *args[1:]), (weights, q0, goal)
    )


def test_torch_gives_the_numpy_values_and_float32_gradients() -> None:
    config, inputs = _random_inputs(torch.float32)
    q = orientation.rollout(*inputs[:3], config, z0=inputs[3], scale=inputs[4])
    arrays = [t.detach().numpy() for t in inputs]
    np.testing.assert_array_equal(
        q.detach().numpy(),
        orientation.rollout(*arrays[:3], config, z0=arrays[3], scale=arrays[4]),
    )
    q[:, -5:].sum().backward()
    assert all(t.grad is not None and t.grad.dtype == torch.float32 for t in inputs)
    assert torch.isfinite(inputs[0].grad).all()


def test_bad_input_is_named() -> None:
    force, goal = np.zeros((CONFIG.n_steps, 3)), np.array([1.0, 0.0, 0.0, 0.0])
    with pytest.raises(DataError, match=r"q0: quaternion 0 is zero; expected unit quaternions"):
        orientation.rollout(force, np.zeros(4), goal, CONFIG)
    with pytest.raises(DataError, match=r"goal: quaternion 1 has norm 2"):
        orientation.rollout(np.stack([force] * 2), goal, np.stack([goal, 2 * goal]), CONFIG)
    track = np.tile(goal, (CONFIG.n_steps, 1))
    track[7] = [1.0, 0.1, 0.0, 0.0]
    with pytest.raises(DataError, match=r"q: trajectory 0, sample 7 has norm 1.00499"):
        orientation.inverse_dynamics(track, CONFIG)
    track[7, 0] = np.nan
    with pytest.raises(DataError, match="q contains NaN"):
        orientation.inverse_dynamics(track, CONFIG)
    with pytest.raises(ConfigError, match="n_dims must be 3"):
        orientation.rollout(force, goal, goal, DMPConfig(n_dims=2))
    with pytest.raises(ShapeError, match="q0"):
        orientation.rollout(force, goal[:3], goal, CONFIG)
    with pytest.raises(ArgumentTypeError, match="goal: expected an array, got None"):
        orientation.rollout(force, goal, None, CONFIG)
    with pytest.raises(ConfigError, match="formulation must be one of 'log', 'ude'"):
        orientation.rollout(force, goal, goal, CONFIG, formulation="cayley")


def test_the_example_of_the_docs_runs() -> None:
    """docs/orientation.md's first code block, as written."""
    text = (Path(__file__).parent.parent / "docs" / "orientation.md").read_text()
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    namespace: dict[str, object] = {}
    exec(compile(code, "docs/orientation.md", "exec"), namespace)
    assert namespace["new"].shape == (100, 4)
