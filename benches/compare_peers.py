"""Time the cvae_dmp core against its peers on this machine; write peers.md and peers.json.

    python benches/compare_peers.py [--quick] [--out benches/results]

Before any timing, every implementation of the exact recurrence of docs/dynamics.md (ours, a
batched torch loop, a plain C loop) must agree with the others to 1e-9 on one input, gradients
included, or the script stops; so must the orientation systems of docs/orientation.md (ours
and torch loops of both formulations, and movement_primitives' CartesianDMP, Ude's, fed the
same forcing samples). Each row is then timed with time.perf_counter: a warm-up, calls
grouped so that one sample lasts at least `min_sample_s`, the median of `repeat` samples. Peers
that take one trajectory per call are timed on at most PER_TRAJECTORY_SAMPLE trajectories and
scaled linearly to the batch (the table says so). The "ours, 1 thread" rows come from a
subprocess run with RAYON_NUM_THREADS=1 and one torch thread. A peer that cannot be imported or
run is listed with the reason instead of a time.
"""

from __future__ import annotations

import argparse
import ctypes
import importlib
import importlib.metadata
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path

import numpy as np
import torch
from bench_inputs import (
    N_BASIS,
    N_DIMS,
    N_STEPS,
    Inputs,
    OrientationInputs,
    make_inputs,
    make_orientation_inputs,
)

try:
    import cvae_dmp
except ImportError as error:
    cvae_dmp = None
    OURS_MISSING = f"cvae_dmp not importable ({error})"

ALPHA_Z = 25.0
BETA_Z = ALPHA_Z / 4
ALPHA_X = 4.0
TAU = 1.0
RUN_TIME = 1.0
DT = RUN_TIME / (N_STEPS - 1)
A = DT / TAU
REGULARIZATION = 1e-8
TOLERANCE = 1e-9
PER_TRAJECTORY_SAMPLE = 20
C_SOURCE = Path(__file__).parent / "c_reference" / "rollout.c"
ONE_THREAD_ENV = {"RAYON_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
OURS, OURS_1T = "ours", "ours, 1 thread"
MP_RK4 = "movement_primitives (open_loop defaults: rk4-cython)"
MP_EULER = "movement_primitives (euler-cython, int_dt = dt)"
TORCH_LOOP, TORCH_AUTOGRAD, C_LOOP = "torch loop", "torch loop, autograd", "C loop"
OURS_UDE, TORCH_LOOP_UDE = "ours, Ude's formulation", "torch loop, Ude's formulation"
MP_CARTESIAN = "movement_primitives CartesianDMP (cython, int_dt = dt)"
MP_CARTESIAN_DEFAULT = "movement_primitives CartesianDMP (open_loop defaults: int_dt = 1 ms)"

# case -> (batch sizes, what one call computes)
CASES = {
    "rollout": ((1, 100, 10_000), "force (B, L, d) -> y"),
    "rollout + backward": ((100,), "force -> y, loss y.sum(), backward to the force"),
    "generate": ((1, 100, 10_000), "weights (B, d, N) -> forcing -> y"),
    "generate + backward": ((100,), "weights -> y, loss y.sum(), backward to the weights"),
    "imitate": ((1, 100), "demonstration y (B, L, d) -> weights"),
    "orientation rollout": ((1, 100, 10_000), "tangent force (B, L, 3) -> quaternions (B, L, 4)"),
    "orientation rollout + backward": ((100,), "force -> q, loss q.sum(), backward to the force"),
    "orientation generate": ((1, 100), "weights (B, 3, N) -> forcing -> quaternions"),
}
ORIENTATION_CASES = {case for case in CASES if case.startswith("orientation")}

# (target, case, batch, peer, reference, minimum of peer time / reference time); the batch is
# appended to the target's text
TARGETS = [
    ("rollout >= 50x faster than the torch loop", "rollout", 1, TORCH_LOOP, OURS, 50),
    ("rollout >= 5x faster than the torch loop", "rollout", 10_000, TORCH_LOOP, OURS, 5),
    *(
        (f">= 1000x faster per trajectory than {MP_EULER}", "generate", b, MP_EULER, OURS, 1000)
        for b in CASES["generate"][0]
    ),
    (
        "rollout + adjoint >= 10x faster than torch autograd through the loop",
        "rollout + backward",
        100,
        TORCH_AUTOGRAD,
        OURS,
        10,
    ),
    *(
        ("per core within 2x of the C loop (C / ours 1 thread)", "rollout", b, C_LOOP, OURS_1T, 0.5)
        for b in (100, 10_000)
    ),
    (
        f"orientations >= 100x faster per trajectory than {MP_CARTESIAN}",
        "orientation generate",
        100,
        MP_CARTESIAN,
        OURS,
        100,
    ),
    (
        "orientation rollout >= 5x faster than the torch loop",
        "orientation rollout",
        10_000,
        TORCH_LOOP,
        OURS,
        5,
    ),
]


class UnavailableError(Exception):
    """An implementation that cannot run here; its message goes into the table."""


@dataclass
class Bench:
    """A call to time; the batch takes `scale` times one call (per-trajectory peers)."""

    fn: Callable[[], object]
    scale: float = 1.0
    note: str = ""


@dataclass(frozen=True)
class Impl:
    case: str
    name: str
    make: Callable[[Inputs], Bench]


@dataclass
class Row:
    case: str
    batch: int
    impl: str
    seconds: float | None  # one call on the whole batch; None when unavailable
    note: str = ""
    dims: int = N_DIMS  # 3 for orientations (the tangent space)

    @property
    def ns_per_element(self) -> float | None:
        """Nanoseconds per trajectory x step x dimension."""
        if self.seconds is None:
            return None
        return self.seconds * 1e9 / (self.batch * N_STEPS * self.dims)


# --- the recurrence, in torch and in C ---------------------------------------------------------


def torch_loop(force: torch.Tensor, y0: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """The rollout of docs/dynamics.md as a plain batched torch loop (z0 = 0, scale 1)."""
    y, z = y0, torch.zeros_like(y0)
    ys = [y]
    for k in range(force.shape[1] - 1):
        z = z + A * (ALPHA_Z * (BETA_Z * (goal - y) - z) + force[:, k])
        y = y + A * z
        ys.append(y)
    return torch.stack(ys, dim=1)


def quaternion_product(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton products of (..., 4) quaternions (w, x, y, z)."""
    aw, av, bw, bv = a[..., :1], a[..., 1:], b[..., :1], b[..., 1:]
    vector = aw * bv + bw * av + torch.linalg.cross(av, bv, dim=-1)
    return torch.cat((aw * bw - (av * bv).sum(-1, keepdim=True), vector), -1)


def conjugate(q: torch.Tensor) -> torch.Tensor:
    return q * torch.tensor([1.0, -1.0, -1.0, -1.0], dtype=q.dtype)


def rotation_vector(p: torch.Tensor) -> torch.Tensor:
    """2 log(p) of (..., 4) unit quaternions, taken with w >= 0 (no rotation exactly zero)."""
    p = torch.where(p[..., :1] < 0, -p, p)
    n = p[..., 1:].norm(dim=-1, keepdim=True)
    return 2 * torch.atan2(n, p[..., :1]) / n * p[..., 1:]


def quaternion_of(y: torch.Tensor) -> torch.Tensor:
    """exp(y / 2) of (..., 3) rotation vectors (none exactly zero)."""
    theta = y.norm(dim=-1, keepdim=True)
    return torch.cat((torch.cos(theta / 2), torch.sin(theta / 2) / theta * y), -1)


def torch_orientation_loop(
    force: torch.Tensor, q0: torch.Tensor, goal: torch.Tensor, formulation: str
) -> torch.Tensor:
    """The orientation rollouts of docs/orientation.md as plain batched torch loops (z0 = 0,
    scale 1): the position loop on the rotation vector from the goal ("log"), or Ude's."""
    if formulation == "log":
        y0 = rotation_vector(quaternion_product(q0, conjugate(goal)))
        y = torch_loop(force, y0, torch.zeros_like(y0))
        return quaternion_product(quaternion_of(y), goal[:, None])
    q, eta = q0, torch.zeros_like(q0[:, 1:])
    qs = [q]
    for k in range(force.shape[1] - 1):
        error = rotation_vector(quaternion_product(goal, conjugate(q)))
        eta = eta + A * (ALPHA_Z * (BETA_Z * error - eta) + force[:, k])
        q = quaternion_product(quaternion_of(A * eta), q)
        qs.append(q)
    return torch.stack(qs, dim=1)


class CLoop:
    """benches/c_reference/rollout.c, built with cc -O3 -march=native and called via ctypes."""

    def __init__(self, build_dir: Path):
        library = build_dir / "rollout.so"
        command = ["cc", "-O3", "-march=native", "-shared", "-fPIC", "-o", str(library)]
        try:
            subprocess.run([*command, str(C_SOURCE)], check=True, capture_output=True, text=True)
        except (OSError, subprocess.CalledProcessError) as err:
            raise UnavailableError(f"cc failed: {getattr(err, 'stderr', '') or err}") from err
        self._rollout = ctypes.CDLL(str(library)).rollout
        self._rollout.restype = ctypes.c_int
        self._rollout.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_size_t] * 3
        self._rollout.argtypes += [ctypes.c_double] * 3

    def __call__(self, force: np.ndarray, y0: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The rollout of C-contiguous float64 arrays (unchecked: the inputs are ours)."""
        y = np.empty_like(force)
        pointers = (array.ctypes.data for array in (force, y0, goal, y))
        if self._rollout(*pointers, *force.shape, A, ALPHA_Z, BETA_Z) != 0:
            raise ValueError(f"the C loop takes at most 16 dimensions, not {force.shape[2]}")
        return y


# --- implementations: each builds a Bench from the inputs, or raises UnavailableError ------------


def tensors(*arrays: np.ndarray) -> list[torch.Tensor]:
    return [torch.from_numpy(array) for array in arrays]


def forward_backward(
    leaf: torch.Tensor, forward: Callable[[torch.Tensor], torch.Tensor]
) -> Callable[[], None]:
    """A call that runs forward(leaf), sums it and back-propagates to the leaf."""
    leaf.requires_grad_()

    def run() -> None:
        leaf.grad = None
        forward(leaf).sum().backward()

    return run


def ours_config(n_dims: int = N_DIMS):
    """Our configuration, with the constants the torch and C loops use (the orientations':
    ``n_dims = 3`` and no scaling, as movement_primitives' CartesianDMP)."""
    if cvae_dmp is None:
        raise UnavailableError(OURS_MISSING)
    extra = {"scaling": "none"} if n_dims == 3 else {}
    return cvae_dmp.DMPConfig(
        **extra,
        n_dims=n_dims,
        n_basis=N_BASIS,
        n_steps=N_STEPS,
        alpha_z=ALPHA_Z,
        beta_z=BETA_Z,
        alpha_x=ALPHA_X,
        tau=TAU,
        run_time=RUN_TIME,
    )


def ours_rollout(x: Inputs) -> Bench:
    cfg = ours_config()
    return Bench(lambda: cvae_dmp.rollout(x.force, x.y0, x.goal, cfg), note="numpy in and out")


def ours_rollout_backward(x: Inputs) -> Bench:
    cfg = ours_config()
    force, y0, goal = tensors(x.force, x.y0, x.goal)
    return Bench(
        forward_backward(force, lambda f: cvae_dmp.rollout(f, y0, goal, cfg)),
        note="torch in and out, Rust adjoint",
    )


def ours_generate(x: Inputs) -> Bench:
    cfg = ours_config()

    def run() -> np.ndarray:
        return cvae_dmp.rollout(cvae_dmp.forcing(x.weights, cfg, x.y0, x.goal), x.y0, x.goal, cfg)

    return Bench(run, note="forcing + rollout, numpy")


def ours_generate_backward(x: Inputs) -> Bench:
    cfg = ours_config()
    weights, y0, goal = tensors(x.weights, x.y0, x.goal)

    def forward(w: torch.Tensor) -> torch.Tensor:
        return cvae_dmp.rollout(cvae_dmp.forcing(w, cfg, y0, goal), y0, goal, cfg)

    return Bench(forward_backward(weights, forward), note="forcing + rollout, Rust adjoints")


def ours_imitate(x: Inputs) -> Bench:
    cfg = ours_config()
    return Bench(lambda: cvae_dmp.fit_weights(x.demos, cfg, regularization=REGULARIZATION))


def torch_rollout(x: Inputs) -> Bench:
    force, y0, goal = tensors(x.force, x.y0, x.goal)
    return Bench(lambda: torch_loop(force, y0, goal), note=f"{torch.get_num_threads()} threads")


def torch_rollout_backward(x: Inputs) -> Bench:
    force, y0, goal = tensors(x.force, x.y0, x.goal)
    return Bench(
        forward_backward(force, lambda f: torch_loop(f, y0, goal)),
        note=f"autograd through the unrolled loop, {torch.get_num_threads()} threads",
    )


def c_rollout(c_loop: CLoop | UnavailableError, x: Inputs) -> Bench:
    if isinstance(c_loop, UnavailableError):
        raise c_loop
    return Bench(lambda: c_loop(x.force, x.y0, x.goal), note="one ctypes call, one thread")


def ours_orientation_rollout(formulation: str, x: OrientationInputs) -> Bench:
    cfg, rollout = ours_config(3), cvae_dmp.orientation.rollout
    return Bench(
        lambda: rollout(x.force, x.q0, x.goal, cfg, formulation=formulation),
        note="numpy in and out",
    )


def ours_orientation_rollout_backward(x: OrientationInputs) -> Bench:
    cfg, rollout = ours_config(3), cvae_dmp.orientation.rollout
    force, q0, goal = tensors(x.force, x.q0, x.goal)
    return Bench(
        forward_backward(force, lambda f: rollout(f, q0, goal, cfg)),
        note="torch in and out, Rust adjoint",
    )


def ours_orientation_generate(formulation: str, x: OrientationInputs) -> Bench:
    cfg, orientation = ours_config(3), cvae_dmp.orientation

    def run() -> np.ndarray:
        force = orientation.forcing(x.weights, cfg, x.q0, x.goal)
        return orientation.rollout(force, x.q0, x.goal, cfg, formulation=formulation)

    return Bench(run, note="forcing + rollout, numpy")


def torch_orientation_rollout(formulation: str, x: OrientationInputs) -> Bench:
    force, q0, goal = tensors(x.force, x.q0, x.goal)
    return Bench(
        lambda: torch_orientation_loop(force, q0, goal, formulation),
        note=f"{torch.get_num_threads()} threads",
    )


def torch_orientation_rollout_backward(x: OrientationInputs) -> Bench:
    force, q0, goal = tensors(x.force, x.q0, x.goal)
    return Bench(
        forward_backward(force, lambda f: torch_orientation_loop(f, q0, goal, "log")),
        note=f"autograd through the unrolled loop, {torch.get_num_threads()} threads",
    )


def movement_primitives_cartesian(int_dt: float):
    """movement_primitives' CartesianDMP with our constants (Ude's orientation system)."""
    return import_peer("movement_primitives.dmp").CartesianDMP(
        execution_time=RUN_TIME,
        dt=DT,
        n_weights_per_dim=N_BASIS,
        int_dt=int_dt,
        alpha_y=ALPHA_Z,
        beta_y=BETA_Z,
    )


def movement_primitives_cartesian_generate(int_dt: float, x: OrientationInputs) -> Bench:
    dmp = movement_primitives_cartesian(int_dt)

    def run_one(i: int) -> None:
        dmp.forcing_term_rot.weights_[:] = x.weights[i]
        dmp.configure(start_y=np.r_[0.0, 0.0, 0.0, x.q0[i]], goal_y=np.r_[1.0, 1.0, 1.0, x.goal[i]])
        dmp.open_loop(quaternion_step_function="cython")

    bench = per_trajectory(x, run_one)
    bench.note += "; its position (3 dims) is integrated too"
    return bench


def import_peer(module: str):
    try:
        return importlib.import_module(module)
    except Exception as err:
        raise UnavailableError(f"`{module}` not importable ({type(err).__name__}: {err})") from err


def per_trajectory(x: Inputs, run_one: Callable[[int], object]) -> Bench:
    """Time run_one over the first trajectories (at most PER_TRAJECTORY_SAMPLE), scaled to B."""
    n = min(x.batch, PER_TRAJECTORY_SAMPLE)

    def run() -> None:
        for i in range(n):
            run_one(i)

    note = "one trajectory per call"
    if n < x.batch:
        note += f"; {n} timed, x{x.batch // n} extrapolated"
    return Bench(run, scale=x.batch / n, note=note)


def movement_primitives_dmp():
    dmp = import_peer("movement_primitives.dmp").DMP(
        n_dims=N_DIMS,
        execution_time=RUN_TIME,
        dt=DT,
        n_weights_per_dim=N_BASIS,
        alpha_y=ALPHA_Z,
        beta_y=BETA_Z,
    )
    dmp.configure(start_y=np.zeros(N_DIMS), goal_y=np.ones(N_DIMS))
    return dmp


def movement_primitives_generate(step_function: str, int_dt: float | None, x: Inputs) -> Bench:
    dmp = movement_primitives_dmp()
    if int_dt is not None:
        dmp.int_dt = int_dt
    if dmp.open_loop(step_function=step_function)[1].shape != (N_STEPS, N_DIMS):
        raise UnavailableError(f"open_loop does not give {N_STEPS} samples for dt = {DT}")

    def run_one(i: int) -> None:
        dmp.forcing_term.weights_[:] = x.weights[i]
        dmp.configure(start_y=x.y0[i], goal_y=x.goal[i])
        dmp.open_loop(step_function=step_function)

    return per_trajectory(x, run_one)


def movement_primitives_imitate(x: Inputs) -> Bench:
    dmp = movement_primitives_dmp()
    times = np.linspace(0.0, RUN_TIME, N_STEPS)
    return per_trajectory(
        x, lambda i: dmp.imitate(times, x.demos[i], regularization_coefficient=REGULARIZATION)
    )


def pydmps_dmp():
    dmp = import_peer("pydmps").DMPs_discrete(
        n_dmps=N_DIMS,
        n_bfs=N_BASIS,
        dt=RUN_TIME / N_STEPS,
        ay=np.full(N_DIMS, ALPHA_Z),
        by=np.full(N_DIMS, BETA_Z),
    )
    if dmp.timesteps != N_STEPS:
        raise UnavailableError(f"pydmps gives {dmp.timesteps} samples, not {N_STEPS}")
    return dmp


def pydmps_generate(x: Inputs) -> Bench:
    dmp = pydmps_dmp()

    def run_one(i: int) -> None:
        dmp.w, dmp.y0, dmp.goal = x.weights[i], x.y0[i].copy(), x.goal[i].copy()
        dmp.rollout()

    return per_trajectory(x, run_one)


def pydmps_imitate(x: Inputs) -> Bench:
    dmp = pydmps_dmp()
    return per_trajectory(x, lambda i: dmp.imitate_path(x.demos[i].T))


def mp_pytorch_dmp(x: Inputs):
    """mp_pytorch's DMP for the batch, and a forward from its params (weights and goal) to y."""
    factory = import_peer("mp_pytorch.mp").MPFactory
    mp_args = {
        "num_basis": N_BASIS,
        "basis_bandwidth_factor": 2,
        "num_basis_outside": 0,
        "alpha": ALPHA_Z,
        "alpha_phase": ALPHA_X,
    }
    mp = factory.init_mp(
        mp_type="dmp", mp_args=mp_args, num_dof=N_DIMS, tau=TAU, dtype=torch.float64
    )
    times = torch.linspace(0.0, RUN_TIME, N_STEPS, dtype=torch.float64).repeat(x.batch, 1)
    y0 = torch.from_numpy(x.y0)
    zeros = torch.zeros_like(y0)

    def forward(params: torch.Tensor) -> torch.Tensor:
        mp.update_inputs(
            times=times, params=params, init_time=times[:, 0], init_pos=y0, init_vel=zeros
        )
        return mp.get_traj_pos()

    return mp, times, forward


def mp_pytorch_params(x: Inputs) -> torch.Tensor:
    """Per degree of freedom, the N weights then the goal: mp_pytorch's DMP parameter layout."""
    params = np.concatenate([x.weights, x.goal[:, :, None]], axis=2)
    return torch.from_numpy(params.reshape(x.batch, -1))


def mp_pytorch_generate(x: Inputs) -> Bench:
    _, _, forward = mp_pytorch_dmp(x)
    params = mp_pytorch_params(x)
    return Bench(lambda: forward(params), note="batched torch loop, forcing included")


def mp_pytorch_generate_backward(x: Inputs) -> Bench:
    _, _, forward = mp_pytorch_dmp(x)
    return Bench(forward_backward(mp_pytorch_params(x), forward), note="autograd")


def mp_pytorch_imitate(x: Inputs) -> Bench:
    mp, times, _ = mp_pytorch_dmp(x)
    try:
        mp.learn_mp_params_from_trajs(times, torch.from_numpy(x.demos))
    except NotImplementedError as err:
        raise UnavailableError("DMP.learn_mp_params_from_trajs raises NotImplementedError") from err
    return Bench(lambda: mp.learn_mp_params_from_trajs(times, torch.from_numpy(x.demos)))


def implementations(c_loop: CLoop | UnavailableError) -> list[Impl]:
    return [
        Impl("rollout", OURS, ours_rollout),
        Impl("rollout", TORCH_LOOP, torch_rollout),
        Impl("rollout", C_LOOP, partial(c_rollout, c_loop)),
        Impl("rollout + backward", OURS, ours_rollout_backward),
        Impl("rollout + backward", TORCH_AUTOGRAD, torch_rollout_backward),
        Impl("generate", OURS, ours_generate),
        Impl("generate", MP_RK4, partial(movement_primitives_generate, "rk4-cython", None)),
        Impl("generate", MP_EULER, partial(movement_primitives_generate, "euler-cython", DT)),
        Impl("generate", "pydmps", pydmps_generate),
        Impl("generate", "mp_pytorch", mp_pytorch_generate),
        Impl("generate + backward", OURS, ours_generate_backward),
        Impl("generate + backward", "mp_pytorch, autograd", mp_pytorch_generate_backward),
        Impl("imitate", OURS, ours_imitate),
        Impl("imitate", "movement_primitives", movement_primitives_imitate),
        Impl("imitate", "pydmps", pydmps_imitate),
        Impl("imitate", "mp_pytorch", mp_pytorch_imitate),
        Impl("orientation rollout", OURS, partial(ours_orientation_rollout, "log")),
        Impl("orientation rollout", OURS_UDE, partial(ours_orientation_rollout, "ude")),
        Impl("orientation rollout", TORCH_LOOP, partial(torch_orientation_rollout, "log")),
        Impl("orientation rollout", TORCH_LOOP_UDE, partial(torch_orientation_rollout, "ude")),
        Impl("orientation rollout + backward", OURS, ours_orientation_rollout_backward),
        Impl("orientation rollout + backward", TORCH_AUTOGRAD, torch_orientation_rollout_backward),
        Impl("orientation generate", OURS, partial(ours_orientation_generate, "log")),
        Impl("orientation generate", OURS_UDE, partial(ours_orientation_generate, "ude")),
        Impl(
            "orientation generate",
            MP_CARTESIAN,
            partial(movement_primitives_cartesian_generate, DT),
        ),
        Impl(
            "orientation generate",
            MP_CARTESIAN_DEFAULT,
            partial(movement_primitives_cartesian_generate, 0.001),
        ),
    ]


# --- the cross-check ---------------------------------------------------------------------------


def check_agreement(c_loop: CLoop | UnavailableError) -> dict[str, float]:
    """Largest relative differences to the torch loop (and its autograd); exits if over 1e-9."""
    x = make_inputs(16, seed=1)
    force, y0, goal = tensors(x.force, x.y0, x.goal)
    force.requires_grad_()
    y_ref = torch_loop(force, y0, goal)
    y_ref.sum().backward()
    references = {"y": y_ref.detach().numpy(), "grad": force.grad.numpy()}
    candidates = []  # (what, compared with, value)
    if not isinstance(c_loop, UnavailableError):
        candidates.append(("C loop y", "y", c_loop(x.force, x.y0, x.goal)))
    if cvae_dmp is not None:
        cfg = ours_config()
        ours_force = torch.from_numpy(x.force).requires_grad_()
        y_ours = cvae_dmp.rollout(ours_force, y0, goal, cfg)
        y_ours.sum().backward()
        candidates += [
            ("ours y (numpy)", "y", cvae_dmp.rollout(x.force, x.y0, x.goal, cfg)),
            ("ours y (torch)", "y", y_ours.detach().numpy()),
            ("ours adjoint vs autograd", "grad", ours_force.grad.numpy()),
        ]
    if cvae_dmp is not None:
        candidates += orientation_candidates(references)
    errors = {}
    for what, key, value in candidates:
        reference = references[key]
        scale = max(1.0, float(np.abs(reference).max()))
        errors[what] = float(np.abs(np.asarray(value) - reference).max()) / scale
    bad = {what: error for what, error in errors.items() if not error <= TOLERANCE}
    if bad:
        raise SystemExit(f"implementations of the recurrence disagree beyond {TOLERANCE}: {bad}")
    return errors


def orientation_candidates(references: dict[str, np.ndarray]) -> list[tuple[str, str, object]]:
    """Our orientation rollouts against the torch loops (values and the log-space system's
    gradient) and Ude's against movement_primitives' CartesianDMP; adds the references."""
    x = make_orientation_inputs(16, seed=1)
    cfg, rollout = ours_config(3), cvae_dmp.orientation.rollout
    force, q0, goal = tensors(x.force, x.q0, x.goal)
    force.requires_grad_()
    q_ref = torch_orientation_loop(force, q0, goal, "log")
    q_ref.sum().backward()
    references["q (log)"] = q_ref.detach().numpy()
    references["grad q (log)"] = force.grad.numpy()
    references["q (Ude)"] = torch_orientation_loop(force, q0, goal, "ude").detach().numpy()
    ours_force = torch.from_numpy(x.force).requires_grad_()
    rollout(ours_force, q0, goal, cfg).sum().backward()
    candidates = [
        ("ours q (log)", "q (log)", rollout(x.force, x.q0, x.goal, cfg)),
        ("ours orientation adjoint vs autograd", "grad q (log)", ours_force.grad.numpy()),
        ("ours q (Ude)", "q (Ude)", rollout(x.force, x.q0, x.goal, cfg, formulation="ude")),
    ]
    try:
        dmp = movement_primitives_cartesian(DT)
    except UnavailableError:
        return candidates
    # its step k -> k + 1 takes the forcing at t[k + 1]: the same samples, given to ours
    weights, their_q, our_force = x.weights[0], [], np.zeros((N_STEPS, 3))
    dmp.forcing_term_rot.weights_[:] = weights
    dmp.configure(start_y=np.r_[0.0, 0.0, 0.0, x.q0[0]], goal_y=np.r_[1.0, 1.0, 1.0, x.goal[0]])
    times, poses = dmp.open_loop(quaternion_step_function="cython")
    term = dmp.forcing_term_rot
    our_force[:-1] = [term.forcing_term(term.phase(t)).squeeze() for t in times[1:]]
    their_q = poses[:, 3:]
    references["q (CartesianDMP)"] = their_q
    ours = rollout(our_force, x.q0[0], x.goal[0], cfg, formulation="ude")
    candidates.append(("ours q (Ude) vs CartesianDMP", "q (CartesianDMP)", ours))
    return candidates


# --- timing ------------------------------------------------------------------------------------


def seconds_per_call(fn: Callable[[], object], repeat: int, min_sample_s: float) -> float:
    """Median over `repeat` samples of one call's time, calls grouped to last min_sample_s."""

    def sample(calls: int) -> float:
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        return time.perf_counter() - start

    fn()
    calls = 1
    while (elapsed := sample(calls)) < min_sample_s:
        calls = max(2 * calls, math.ceil(1.2 * calls * min_sample_s / max(elapsed, 1e-9)))
    return statistics.median(sample(calls) / calls for _ in range(repeat))


def time_rows(impls: list[Impl], repeat: int, min_sample_s: float) -> list[Row]:
    rows = []
    for case, (batches, _) in CASES.items():
        orientations = case in ORIENTATION_CASES
        for batch in batches:
            inputs = make_orientation_inputs(batch) if orientations else make_inputs(batch)
            dims = inputs.force.shape[2]
            for impl in (impl for impl in impls if impl.case == case):
                try:
                    bench = impl.make(inputs)
                    seconds = bench.scale * seconds_per_call(bench.fn, repeat, min_sample_s)
                    rows.append(Row(case, batch, impl.name, seconds, bench.note, dims))
                except UnavailableError as why:
                    rows.append(Row(case, batch, impl.name, None, f"skipped: {why}", dims))
                print(f"{case:20} B={batch:<6} {impl.name}", file=sys.stderr)
    return rows


def time_ours_one_thread(quick: bool) -> list[Row]:
    """Our rows again, from a subprocess with one rayon thread and one torch thread."""
    command = [sys.executable, __file__, "--ours-one-thread", *(["--quick"] if quick else [])]
    env = {**os.environ, **ONE_THREAD_ENV}
    done = subprocess.run(command, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"the one-thread run failed:\n{done.stderr}")
    return [Row(**{**row, "impl": OURS_1T}) for row in json.loads(done.stdout)]


# --- the report --------------------------------------------------------------------------------


def machine() -> dict[str, object]:
    cpu = platform.processor()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        models = [
            line for line in cpuinfo.read_text().splitlines() if line.startswith("model name")
        ]
        cpu = models[0].split(":", 1)[1].strip() if models else cpu
    try:
        cc = subprocess.run(["cc", "--version"], capture_output=True, text=True).stdout
    except OSError:
        cc = "not found"
    versions = {}
    for package in ["cvae_dmp", "numpy", "torch", "movement_primitives", "pydmps", "mp_pytorch"]:
        try:
            versions[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return {
        "cpu": cpu,
        "logical_cpus": os.cpu_count(),
        "usable_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "torch_threads": torch.get_num_threads(),
        "rayon_threads": os.environ.get("RAYON_NUM_THREADS", "unset (rayon default: one per CPU)"),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cc": cc.splitlines()[0] if cc else "not found",
        "versions": versions,
    }


def find(rows: list[Row], case: str, batch: int, impl: str) -> Row | None:
    return next((r for r in rows if (r.case, r.batch, r.impl) == (case, batch, impl)), None)


def ratio(row: Row | None, reference: Row | None) -> float | None:
    if row is None or reference is None or row.seconds is None or reference.seconds is None:
        return None
    return row.seconds / reference.seconds


def targets(rows: list[Row]) -> list[dict[str, object]]:
    results = []
    for text, case, batch, peer, reference, minimum in TARGETS:
        value = ratio(find(rows, case, batch, peer), find(rows, case, batch, reference))
        met = None if value is None else value >= minimum
        target = f"{text}, B = {batch}"
        results.append({"target": target, "ratio": value, "minimum": minimum, "met": met})
    return results


def fmt(value: float | None, suffix: str = "") -> str:
    """Three significant digits, no exponent: 0.0123, 4.56, 789, 12,345."""
    if value is None:
        return "n/a"
    return (f"{value:,.0f}" if abs(value) >= 1000 else f"{value:.3g}") + suffix


def markdown(info: dict, settings: dict, checks: dict, rows: list[Row], goals: list[dict]) -> str:
    versions = ", ".join(f"{name} {version}" for name, version in info["versions"].items())
    load = info["load_average_1min"]
    checked = ", ".join(f"{what} {error:.1e}" for what, error in checks.items())
    lines = [
        "# cvae_dmp core vs peers",
        "",
        f"- Machine: {info['cpu']}, {info['logical_cpus']} logical CPUs "
        f"({info['usable_cpus']} usable), {info['platform']}, Python {info['python']}.",
        f"- Threads: torch {info['torch_threads']}; rayon {info['rayon_threads']}; "
        f'the "{OURS_1T}" rows ran with RAYON_NUM_THREADS=1 and one torch thread.',
        f"- Load average (1 min) before / after the run: {load['before']:.2f} / "
        f"{load['after']:.2f} (other processes on the machine skew the timings).",
        f"- Versions: {versions}; {info['cc']}.",
        f"- Setting: L = {N_STEPS}, d = {N_DIMS} (orientations: quaternions, d = 3 in the "
        f"tangent space), N = {N_BASIS}, float64; median of "
        f"{settings['repeat']} samples of at least {settings['min_sample_s'] * 1e3:g} ms each, "
        "after a warm-up.",
        f"- Cross-check before timing (largest difference to the torch loop / autograd, "
        f"relative, tolerance {TOLERANCE:g}): {checked or 'nothing to compare'}.",
        "- Ratios are peer time / our time: above 1, ours is faster.",
        "- Cases: " + "; ".join(f"**{case}**: {what}" for case, (_, what) in CASES.items()) + ".",
        "",
        "## Targets (reported, not asserted)",
        "",
        "| target | measured ratio | wanted | met |",
        "|---|---|---|---|",
    ]
    for goal in goals:
        met = {True: "yes", False: "no", None: "n/a"}[goal["met"]]
        lines.append(
            f"| {goal['target']} | {fmt(goal['ratio'], 'x')} | >= {goal['minimum']}x | {met} |"
        )
    lines += [
        "",
        "## Timings",
        "",
        "| case | B | implementation | ms per batch | ns / (traj x step x dim) "
        "| / ours | / ours 1 thread | note |",
        "|---|---|---|---|---|---|---|---|",
    ]
    order = {OURS: 0, OURS_1T: 1}
    for case, (batches, _) in CASES.items():
        for batch in batches:
            ours, ours_1t = find(rows, case, batch, OURS), find(rows, case, batch, OURS_1T)
            group = [r for r in rows if (r.case, r.batch) == (case, batch)]
            for row in sorted(group, key=lambda r: order.get(r.impl, 2)):
                seconds = None if row.seconds is None else row.seconds * 1e3
                lines.append(
                    f"| {case} | {batch} | {row.impl} | {fmt(seconds)} "
                    f"| {fmt(row.ns_per_element)} | {fmt(ratio(row, ours), 'x')} "
                    f"| {fmt(ratio(row, ours_1t), 'x')} | {row.note} |"
                )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="few short samples: a smoke test")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    parser.add_argument("--ours-one-thread", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    settings = {"repeat": 3, "min_sample_s": 0.005} if args.quick else {}
    settings = {"repeat": 15, "min_sample_s": 0.05, **settings}

    if args.ours_one_thread:  # the child of time_ours_one_thread: our rows as JSON on stdout
        torch.set_num_threads(1)
        no_c_loop = UnavailableError("the C loop is not timed in this run")
        ours = [impl for impl in implementations(no_c_loop) if impl.name == OURS]
        print(json.dumps([asdict(row) for row in time_rows(ours, **settings)]))
        return

    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as build_dir:
        try:
            c_loop: CLoop | UnavailableError = CLoop(Path(build_dir))
        except UnavailableError as why:
            c_loop = why
        checks = check_agreement(c_loop)
        rows = time_rows(implementations(c_loop), **settings)
    if cvae_dmp is not None:
        rows += time_ours_one_thread(args.quick)
    info, goals = machine(), targets(rows)
    info["load_average_1min"] = {"before": load_before, "after": os.getloadavg()[0]}
    report = markdown(info, settings, checks, rows, goals)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "peers.md").write_text(report)
    results = {
        "machine": info,
        "settings": {**settings, "n_steps": N_STEPS, "n_dims": N_DIMS, "n_basis": N_BASIS},
        "cross_check": checks,
        "targets": goals,
        "rows": [{**asdict(row), "ns_per_element": row.ns_per_element} for row in rows],
    }
    (args.out / "peers.json").write_text(json.dumps(results, indent=2) + "\n")
    print(report)


if __name__ == "__main__":
    main()
