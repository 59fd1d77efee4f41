"""pytest-benchmark of the cvae_dmp core (float64, L = 100, d = 2, N = 50, B in 1, 100, 10000).

Skipped by default (pyproject's addopts has --benchmark-skip); run with

    python -m pytest benches/test_bench_core.py --benchmark-enable
"""

import pytest
import torch
from bench_inputs import N_BASIS, N_DIMS, N_STEPS, Inputs, make_inputs

cvae_dmp = pytest.importorskip("cvae_dmp")

CFG = cvae_dmp.DMPConfig(n_dims=N_DIMS, n_basis=N_BASIS, n_steps=N_STEPS)


@pytest.fixture(scope="module", params=[1, 100, 10_000], ids=lambda b: f"B={b}")
def inputs(request: pytest.FixtureRequest) -> Inputs:
    return make_inputs(request.param)


def test_rollout(benchmark, inputs: Inputs) -> None:
    benchmark(cvae_dmp.rollout, inputs.force, inputs.y0, inputs.goal, CFG)


def test_inverse_dynamics(benchmark, inputs: Inputs) -> None:
    benchmark(cvae_dmp.inverse_dynamics, inputs.demos, CFG)


def test_fit_weights(benchmark, inputs: Inputs) -> None:
    benchmark(cvae_dmp.fit_weights, inputs.demos, CFG)


def test_via_point_distance(benchmark, inputs: Inputs) -> None:
    benchmark(cvae_dmp.via_point_distance, inputs.demos, inputs.points)


def test_rollout_backward(benchmark, inputs: Inputs) -> None:
    """Rollout of a force that requires grad, loss y.sum(), backward through the Rust adjoint."""
    force = torch.from_numpy(inputs.force).requires_grad_()
    y0, goal = torch.from_numpy(inputs.y0), torch.from_numpy(inputs.goal)

    def forward_backward() -> None:
        force.grad = None
        cvae_dmp.rollout(force, y0, goal, CFG).sum().backward()

    benchmark(forward_backward)
