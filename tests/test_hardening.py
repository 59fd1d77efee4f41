"""Regression tests of issue 10: every bad input found there ends in a clear CvaeDmpError
(naming the argument) or a correct result; no abort, hang or silent NaN."""

from __future__ import annotations

import os
import socket
import stat
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import torch
from cvae_dmp import (
    CVAEDMP,
    ArgumentTypeError,
    ConfigError,
    CvaeDmpError,
    DataError,
    Dataset,
    DMPConfig,
    ModelFileError,
    NonFiniteResultError,
    OutOfRangeError,
    ShapeError,
    SingularError,
    UnknownTaskError,
    fit_weights,
    forcing,
    rollout,
    step,
    via_point_distance,
)
from cvae_dmp._files import write_atomically
from cvae_dmp.model import ModelConfig, Trajectories
from cvae_dmp.model.io import load_model, save_model
from helpers import smooth

TINY = ModelConfig(epochs=2, batch_size=64, augment_per_demo=2)


@pytest.fixture(scope="module")
def model() -> CVAEDMP:
    return CVAEDMP(TINY).fit(Dataset.builtin(digits=("1", "2"), n_per_task=3), progress=False)


# --- the hierarchy --------------------------------------------------------------------------


def test_every_class_is_a_value_error_under_cvae_dmp_error() -> None:
    classes = (ConfigError, ShapeError, DataError, ModelFileError, OutOfRangeError)
    for cls in (*classes, NonFiniteResultError, SingularError, UnknownTaskError):
        assert issubclass(cls, CvaeDmpError) and issubclass(cls, ValueError)
    assert issubclass(ArgumentTypeError, TypeError) and issubclass(UnknownTaskError, KeyError)
    assert CvaeDmpError.__module__ == "cvae_dmp"


def test_each_core_error_variant_has_its_own_class() -> None:
    cfg = DMPConfig()
    y = smooth(np.random.default_rng(0), 2, cfg.n_steps, 2)
    with pytest.raises(ShapeError, match=r"\bforce\b"):
        rollout(np.zeros((3, cfg.n_steps + 1, 2)), y[:, 0], y[:, -1], cfg)
    with pytest.raises(DataError, match=r"\bforce\b.*NaN"):
        rollout(np.full((cfg.n_steps, 2), np.nan), [0.0, 0.0], [1.0, 1.0], cfg)
    closed = y.copy()
    closed[:, -1] = closed[:, 0]
    with pytest.raises(SingularError, match=r"^y: .*singular"):
        fit_weights(closed, cfg)


# --- limits and stability ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("fields", "name"),
    [
        ({"n_steps": 10**9}, "n_steps"),
        ({"n_steps": 10**7}, "n_steps"),
        ({"n_basis": 10**5}, "n_basis"),
        ({"n_steps": 2**70}, "n_steps"),
        ({"n_dims": 10**6, "scaling": "none"}, "n_dims"),
        ({"alpha_x": 1000.0}, "alpha_x"),
        ({"alpha_z": 1e400}, "alpha_z"),
    ],
)
def test_sizes_and_basis_are_checked_before_allocating(fields, name) -> None:
    with pytest.raises(ConfigError, match=rf"\b{name}\b"):
        DMPConfig(**fields)


@pytest.mark.parametrize("n_steps", [2, 5, 8, 10, 12, 15, 16])
def test_unstable_step_counts_name_the_smallest_stable_one(n_steps) -> None:
    with pytest.raises(ConfigError, match=r"unstable.*n_steps >= 17"):
        DMPConfig(n_steps=n_steps)
    y = rollout(np.zeros((10, 2)), [0, 0], [1, 1], DMPConfig(n_steps=10, run_time=0.2))
    assert np.abs(y).max() <= 1.0 + 1e-9  # stable: no overshoot beyond the goal


@pytest.mark.parametrize(("alpha_z", "smallest"), [(200.0, 122), (1e4, 6037)])
def test_stiff_gains_are_rejected(alpha_z, smallest) -> None:
    with pytest.raises(ConfigError, match=rf"n_steps >= {smallest}\b"):
        DMPConfig(alpha_z=alpha_z)
    cfg = DMPConfig(alpha_z=alpha_z, n_steps=smallest)
    y = rollout(np.zeros((smallest, 2)), [0.0, 0.0], [1.0, 1.0], cfg)
    assert np.abs(y).max() < 3.0  # bounded (the n_steps = 100 gave 1e21 and inf)


def test_step_counts_and_indices_are_bounded() -> None:
    cfg = DMPConfig()
    state = (np.zeros(2), np.zeros(2))
    force, goal = np.zeros((cfg.n_steps, 2)), np.ones(2)
    with pytest.raises(OutOfRangeError, match=r"\bn_steps\b"):
        step(*state, 0, force, goal, cfg, n_steps=10**13)
    with pytest.raises(OutOfRangeError, match=r"\bn_steps\b"):
        step(*state, 0, force, goal, cfg, n_steps=2**64)
    with pytest.raises(OutOfRangeError, match=r"\bk\b"):
        step(*state, np.array(2**63, dtype=np.uint64), force, goal, cfg)
    with pytest.raises(OutOfRangeError, match=r"\bk\b"):
        step(*state, np.array(2**63 - 2, dtype=np.int64), force, goal, cfg, n_steps=5)
    _, _, k = step(*state, np.array(2**63 - 6, dtype=np.uint64), force, goal, cfg, n_steps=5)
    assert int(k) == 2**63 - 1


@pytest.mark.parametrize("factor", [1e300, 1e-170])
def test_fit_weights_of_scaled_demos_are_the_same_or_an_error(factor) -> None:
    """The frames are evaluated on v / max|v_j|: a tiny demo has the weights of the unit one
    (its canonical force is the same); a huge one overflows its force, which is an error."""
    cfg = DMPConfig()
    y = smooth(np.random.default_rng(1), 2, cfg.n_steps, 2)
    unit = fit_weights(y, cfg)
    assert np.isfinite(unit).all()
    try:
        scaled = fit_weights(y * factor, cfg)
    except NonFiniteResultError as err:
        assert factor > 1 and "weights" in str(err)
    else:
        np.testing.assert_allclose(scaled, unit, rtol=1e-9, atol=1e-9)


def test_via_point_distance_does_not_saturate() -> None:
    y = np.array([[0.0, 0.0], [1.0, 0.0]])
    assert via_point_distance(y, [[1e150, 0.0]])[0] == pytest.approx(1e150)
    with pytest.raises(NonFiniteResultError, match="distance"):
        via_point_distance(y, [[1e300, 1e300]])


def test_forcing_that_overflows_raises() -> None:
    cfg = DMPConfig()
    weights = np.full((2, cfg.n_basis), 1e300)
    with pytest.raises(NonFiniteResultError, match=r"\bforce\b"):
        forcing(weights, cfg, [0.0, 0.0], [1e300, 1e300])


# --- devices and dtypes -----------------------------------------------------------------------


def test_tensors_on_two_devices_are_an_error_naming_the_argument() -> None:
    cfg = DMPConfig()
    force = torch.zeros(cfg.n_steps, 2)
    with pytest.raises(ArgumentTypeError, match=r"\by0\b.*meta"):
        rollout(force, torch.zeros(2, device="meta"), torch.ones(2), cfg)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_results_keep_the_dtype_and_device(dtype) -> None:
    device = "cuda" if torch.cuda.is_available() else "cpu"
    cfg = DMPConfig()
    force = torch.zeros(3, cfg.n_steps, 2, dtype=dtype, device=device, requires_grad=True)
    y = rollout(force, [0.0, 0.0], [1.0, 1.0], cfg)  # lists follow the tensor's device
    assert (y.dtype, y.device.type) == (dtype, device)
    y.sum().backward()
    assert (force.grad.dtype, force.grad.device.type) == (dtype, device)
    distance = via_point_distance(y.detach(), torch.tensor([[0.5, 0.5]], device=device))
    assert (distance.dtype, distance.device.type) == (dtype, device)


# --- the model -------------------------------------------------------------------------------


def test_a_single_sample_is_refused_at_training_time() -> None:
    one = Dataset.builtin(digits=("1",), n_per_task=1)
    with pytest.raises(DataError, match="augment_per_demo"):
        CVAEDMP(ModelConfig(epochs=1, augment_per_demo=0)).fit(one, progress=False)


def test_a_model_that_is_not_finite_is_not_saved(model, tmp_path) -> None:
    broken = model.with_config()
    broken.force_std = torch.full_like(model.force_std, float("nan"))
    with pytest.raises(DataError, match="force_std"):
        broken.save(tmp_path / "nan.pt")
    assert not (tmp_path / "nan.pt").exists()


def _tampered(model: CVAEDMP, tmp_path, **changes) -> str:
    path = tmp_path / "model.pt"
    model.save(path)
    content = load_model(path)
    for key, value in changes.items():
        content[key] = value(content[key]) if callable(value) else value
    save_model(path, {k: v for k, v in content.items() if k not in ("format", "version")})
    return str(path)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"force_std": lambda t: t * float("nan")}, "force_std"),
        ({"force_mean": lambda t: t[:-1]}, "force_mean"),
        ({"task_scale": "1.0"}, "task_scale"),
        ({"task_names": ["1", "1"]}, "task_names"),
        ({"task_names": ["1", b"2"]}, "task_names"),
        ({"dmp_config": lambda c: {**c, "n_steps": 10**9}}, "n_steps"),
        ({"dmp_config": lambda c: {**c, "n_steps": 10}}, "unstable"),
        ({"model_config": lambda c: {**c, "latent_dim": 10**9}}, "latent_dim"),
        ({"model_config": lambda c: {**c, "latent_dim": 3}}, "state_dict"),
        ({"state_dict": lambda s: {k: v * float("inf") for k, v in s.items()}}, "network"),
    ],
    ids=lambda v: v if isinstance(v, str) else "-".join(v),
)
def test_load_validates_everything(model, tmp_path, changes, match) -> None:
    path = _tampered(model, tmp_path, **changes)
    with pytest.raises(ModelFileError, match=match):
        CVAEDMP.load(path)


def test_model_arguments_are_named(model) -> None:
    with pytest.raises(ArgumentTypeError, match=r"\bn\b"):
        model.generate("1", [0, 1], [1, 0], n=2.5)
    with pytest.raises(OutOfRangeError, match=r"\bn\b"):
        model.generate("1", [0, 1], [1, 0], n=10**9)
    with pytest.raises(DataError, match=r"\bstart\b"):
        model.generate("1", [[0, 1], [1]], [1, 0])
    with pytest.raises(DataError, match=r"\bgoal\b"):
        model.generate("1", [0, 1], [1 + 1j, 0])
    untuned = model.generate("1", [0, 1], [1, 0])
    unknown = Trajectories(untuned.positions, untuned.latents, ("9",), untuned.start, untuned.goal)
    with pytest.raises(UnknownTaskError, match="'9'"):
        model.finetune(unknown, via_points=[[0.5, 0.5]])
    wrong = Trajectories(
        untuned.positions, untuned.latents[:, :3], ("1",), untuned.start, untuned.goal
    )
    with pytest.raises(ShapeError, match="latents"):
        model.finetune(wrong, via_points=[[0.5, 0.5]])
    with pytest.raises(SingularError, match="start, goal"):
        model.generate("1", [0.5, 0.5], [0.5, 0.5])
    with pytest.raises(OutOfRangeError, match=r"\bsteps\b"):
        model.finetune(untuned, via_points=[[0.5, 0.5]], steps=10**7)


@pytest.mark.parametrize(
    ("fields", "error", "name"),
    [
        ({"epochs": 1.5}, ArgumentTypeError, "epochs"),
        ({"seed": -1}, ConfigError, "seed"),
        ({"max_via_distance": float("nan")}, ConfigError, "max_via_distance"),
        ({"learning_rate": 0.0}, ConfigError, "learning_rate"),
        ({"channels": (8, 0)}, ConfigError, "channels"),
        ({"task_scale": "yes"}, ArgumentTypeError, "task_scale"),
        ({"finetune_weights": (0.6, float("nan"), 0.2)}, ConfigError, "finetune_weights"),
    ],
)
def test_model_config_fields_are_checked(fields, error, name) -> None:
    with pytest.raises(error, match=rf"\b{name}\b"):
        ModelConfig(**fields)


# --- saves -----------------------------------------------------------------------------------


def test_saves_keep_the_umask_mode_and_write_through_links(model, tmp_path) -> None:
    previous = os.umask(0o027)
    try:
        model.save(tmp_path / "a.pt")
    finally:
        os.umask(previous)
    assert stat.S_IMODE((tmp_path / "a.pt").stat().st_mode) == 0o640
    (tmp_path / "link.pt").symlink_to(tmp_path / "a.pt")
    model.save(tmp_path / "link.pt")
    assert (tmp_path / "link.pt").is_symlink()
    assert CVAEDMP.load(tmp_path / "link.pt").task_names == model.task_names


def test_failed_saves_leave_no_temporary_file(model, tmp_path, monkeypatch) -> None:
    model.save(tmp_path / "m.pt")
    before = (tmp_path / "m.pt").read_bytes()
    # A temporary file of a process of this host that no longer runs (a kill -9).
    dead = max(int(p) for p in os.listdir("/proc") if p.isdigit()) + 10**6
    stale = tmp_path / f".m.pt.{socket.gethostname()}.{dead}.abcd.tmp"
    stale.write_bytes(b"partial")

    def broken(*args, **kwargs):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(torch, "save", broken)
    with pytest.raises(RuntimeError, match="disk on fire"):
        model.save(tmp_path / "m.pt")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.pt"]
    assert (tmp_path / "m.pt").read_bytes() == before


def test_the_temporary_file_of_a_killed_save_is_removed_by_the_next(tmp_path) -> None:
    target = tmp_path / "out.bin"
    writer = textwrap.dedent(
        f"""
        import time
        from cvae_dmp._files import write_atomically

        def stall(stream):
            stream.write(b"partial")
            stream.flush()
            time.sleep(600)

        write_atomically({str(target)!r}, stall)
        """
    )
    child = subprocess.Popen([sys.executable, "-c", writer])
    try:
        for _ in range(600):  # until the temporary file shows (at most a minute)
            if list(tmp_path.glob(".out.bin.*.tmp")) or child.poll() is not None:
                break
            time.sleep(0.1)
    finally:
        child.kill()  # SIGKILL: no cleanup runs in the child
        child.wait()
    assert len(list(tmp_path.glob(".out.bin.*.tmp"))) == 1
    write_atomically(target, lambda stream: stream.write(b"whole"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]
    assert target.read_bytes() == b"whole"


def test_a_missing_folder_is_named_by_the_users_path(model, tmp_path) -> None:
    target = tmp_path / "no" / "such" / "model.pt"
    with pytest.raises(FileNotFoundError, match=str(target)):
        model.save(target)


# --- data ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("trajectories", "labels", "names", "match"),
    [
        (np.zeros((2, 5, 2), dtype=complex), [0, 0], ("a",), "complex"),
        (np.ma.masked_array(np.zeros((2, 5, 2)), mask=True), [0, 0], ("a",), "masked"),
        (np.zeros((2, 5, 2)).astype(object), [0, 0], ("a",), "object"),
        ([np.zeros((5, 2)), np.zeros((4, 2))], [0, 0], ("a",), "ragged"),
        (np.zeros((2, 5, 2)), [0, 0], (b"a",), "task_names"),
        (np.zeros((2, 5, 2)), [0, 0], np.array("a"), "task_names"),
        (np.zeros((2, 5, 2)), np.ma.masked_array([0, 0], mask=[0, 1]), ("a",), "masked"),
    ],
)
def test_dataset_converts_nothing_silently(trajectories, labels, names, match) -> None:
    with pytest.raises(DataError, match=match):
        Dataset(trajectories, labels, names)


def _npz(path, **arrays):
    with open(path, "wb") as stream:
        np.savez(stream, **arrays)
    return path


@pytest.mark.parametrize(
    ("arrays", "match"),
    [
        ({"trajectories": np.zeros((2, 5, 2)), "labels": np.array([0, 10**9])}, "labels"),
        ({"trajectories": np.zeros((2, 5, 2)), "labels": np.array([0, -1])}, "labels"),
        (
            {"trajectories": np.zeros((1, 5, 2)), "labels": [0], "task_names": np.array("a")},
            "task_names",
        ),
        (
            {"trajectories": np.zeros((1, 5, 2)), "labels": [0], "task_names": np.array([b"a"])},
            "bytes",
        ),
        ({"trajectories": np.zeros((1, 5, 2)), "labels": np.array([b"a"])}, "labels"),
        ({"trajectories": np.zeros((1, 5, 2), dtype=complex), "labels": [0]}, "complex"),
        ({"trajectories": np.array(1.0), "labels": [0]}, "trajectories"),
    ],
)
def test_npz_contents_are_validated(tmp_path, arrays, match) -> None:
    with pytest.raises(DataError, match=match):
        Dataset.from_npz(_npz(tmp_path / "d.npz", **arrays))


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 not really a zip", b"\x93NUMPY"])
def test_unreadable_npz_files_are_data_errors(tmp_path, content) -> None:
    path = tmp_path / "bad.npz"
    path.write_bytes(content)
    with pytest.raises(DataError, match=r"bad\.npz"):
        Dataset.from_npz(path)


def _smnist(tmp_path, offsets: list[int]) -> str:
    points = np.arange(40, dtype=np.int16).reshape(10, 4)
    offsets = np.array(offsets, dtype=np.uint64)  # unsigned: a decrease must not wrap
    return _npz(tmp_path / "s.npz", points=points, offsets=offsets, labels=[1, 2])


@pytest.mark.parametrize("offsets", [[0, 5, 30], [0, 5, 3], [0, 5, 6]], ids=str)
def test_short_smnist_files_are_data_errors(tmp_path, offsets) -> None:
    with pytest.raises(DataError, match="offsets"):
        Dataset.from_smnist(_smnist(tmp_path, offsets))


def test_consistent_smnist_offsets_are_read(tmp_path) -> None:
    data = Dataset.from_smnist(_smnist(tmp_path, [3, 5, 9]), n_steps=20)
    assert data.trajectories.shape == (2, 20, 2) and data.task_names == ("1", "2")


def test_empty_mat_files_are_data_errors(tmp_path) -> None:
    (tmp_path / "Empty.mat").write_bytes(b"")
    with pytest.raises(DataError, match=r"Empty\.mat"):
        Dataset.from_lasa(tmp_path / "Empty.mat")


@pytest.mark.parametrize(("time", "match"), [("nan", "finite"), ("0.0", "same time")])
def test_csv_times_must_be_finite_and_distinct(tmp_path, time, match) -> None:
    path = tmp_path / "d.csv"
    path.write_text(f"trajectory,task,t,x\n0,a,0.0,1.0\n0,a,{time},2.0\n0,a,0.5,3.0\n")
    with pytest.raises(DataError, match=match):
        Dataset.from_csv(path)


@pytest.mark.parametrize(
    ("fields", "error", "match"),
    [
        ({"n_per_task": 10**9}, OutOfRangeError, "n_per_task"),
        ({"n_steps": 10**9}, OutOfRangeError, "n_steps"),
        ({"digits": ("x",)}, UnknownTaskError, "unknown digits"),
    ],
)
def test_builtin_data_sizes_are_bounded(fields, error, match) -> None:
    with pytest.raises(error, match=match):
        Dataset.builtin(**fields)
