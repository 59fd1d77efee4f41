"""Fuzzing the public functions, the configuration, the loaders and ``generate``
(hypothesis): every call ends in a CvaeDmpError or a finite, correct result; nothing else
(no other exception, no NaN, no abort)."""

from __future__ import annotations

import argparse
import contextlib
import csv
import functools
import io
import os
import re
import stat
import tempfile
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from api_cases import ARGS, B, D, L, M, N, call, outputs
from cvae_dmp import CVAEDMP, CvaeDmpError, DataError, Dataset, DMPConfig, orientation, rollout
from cvae_dmp._options import MAX_SEED, Parser
from cvae_dmp.cli import build_parser, main
from cvae_dmp.model import ModelConfig
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

SETTINGS = settings(
    max_examples=120,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

#: Values that stress the core: ordinary, huge, tiny, zero, NaN and infinities.
VALUES = st.one_of(
    st.floats(-10.0, 10.0),
    st.sampled_from([0.0, 1e-170, -1e-300, 1e154, -1e200, 1e300, np.nan, np.inf, -np.inf]),
)
SIZES = {"B": B, "L": L, "d": D, "N": N, "M": M, "3": 3, "4": 4}


@st.composite
def argument(draw, axes: str) -> np.ndarray:
    """An array for an argument with ``axes``, mostly of the right shape, of any values."""
    shape = [SIZES[a] for a in axes]
    if draw(st.integers(0, 9)) == 0:  # a wrong size in one axis, or a wrong rank
        if draw(st.booleans()) and shape:
            shape[draw(st.integers(0, len(shape) - 1))] += draw(st.sampled_from([-1, 1, 5]))
        else:
            shape = shape[1:] if draw(st.booleans()) else [1, *shape]
    shape = [max(size, 0) for size in shape]
    clean = draw(st.integers(0, 3)) > 0  # mostly ordinary values, so that calls succeed too
    fill = draw(st.lists(st.floats(-2.0, 2.0) if clean else VALUES, min_size=1, max_size=4))
    values = np.resize(np.array(fill), int(np.prod(shape)))
    noise = draw(st.floats(0.0, 1.0))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return (values + noise * rng.standard_normal(values.shape)).reshape(shape)


@st.composite
def call_arguments(draw) -> tuple[str, dict]:
    name = draw(st.sampled_from(sorted(ARGS)))
    arrays = {arg: draw(argument(axes)) for arg, axes in ARGS[name].items()}
    if name == "step":
        arrays["k"] = np.asarray(
            draw(st.lists(st.sampled_from([0, 3, L, 2**62, 2**63 - 1]), min_size=B, max_size=B)),
            dtype=np.uint64,
        )
    return name, arrays


def _finite_or_error(label: str, run, arrays: dict, use_torch: bool):
    """``run(arrays)`` (as tensors with ``use_torch``): None where it raised a CvaeDmpError
    with a message, else its result, checked to be finite."""
    if use_torch:
        arrays = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in arrays.items()}
    try:
        result = run(arrays)
    except CvaeDmpError as err:
        event(f"{label}: {type(err).__name__}")
        assert str(err)
        return None
    event(f"{label}: a result")
    _check_finite(result)
    return result


def _check_finite(result) -> None:
    for out in outputs(result):
        values = out.detach().numpy() if isinstance(out, torch.Tensor) else np.asarray(out)
        assert np.isfinite(values.astype(np.float64)).all()


@settings(SETTINGS, max_examples=300)
@given(case=call_arguments(), use_torch=st.booleans())
def test_public_functions(case, use_torch) -> None:
    name, arrays = case
    result = _finite_or_error(name, lambda a: call(name, a), arrays, use_torch)
    if result is None:
        return
    if name == "rollout":  # correct: the rollout starts at y0
        y0 = np.asarray(arrays["y0"], dtype=np.float64)
        np.testing.assert_array_equal(np.asarray(result)[:, 0], np.broadcast_to(y0, (B, D)))


#: The orientation functions' array arguments (quaternions ``...4``, tangent arrays ``...3``).
ORIENTATION_ARGS = {
    "rollout": {"force": "BL3", "q0": "B4", "goal": "B4", "z0": "B3", "scale": "B3"},
    "inverse_dynamics": {"q": "BL4", "goal": "B4", "z0": "B3"},
    "fit_weights": {"q": "BL4"},
    "forcing": {"weights": "B3N", "q0": "B4", "goal": "B4"},
    "log_map": {"q": "BM4", "goal": "B4"},
    "exp_map": {"y": "BM3", "goal": "B4"},
    "step": {"q": "B4", "z": "B3", "force": "BL3", "goal": "B4", "scale": "B3"},
}
ORIENTATION_CFG = DMPConfig(n_dims=3, n_basis=N, n_steps=L, run_time=0.5, scaling="none")


def _orientation_call(name: str, a: dict, formulation: str):
    """Run ``cvae_dmp.orientation.<name>`` on the arrays ``a`` (keyed as in ORIENTATION_ARGS)."""
    cfg, kind = ORIENTATION_CFG, {"formulation": formulation}
    if name == "rollout":
        return orientation.rollout(
            a["force"], a["q0"], a["goal"], cfg, z0=a["z0"], scale=a["scale"], **kind
        )
    if name == "inverse_dynamics":
        return orientation.inverse_dynamics(a["q"], cfg, goal=a["goal"], z0=a["z0"], **kind)
    if name == "fit_weights":
        return orientation.fit_weights(a["q"], cfg, **kind)
    if name == "forcing":
        return orientation.forcing(a["weights"], cfg, a["q0"], a["goal"])
    if name == "log_map":
        return orientation.log_map(a["q"], a["goal"])
    if name == "exp_map":
        return orientation.exp_map(a["y"], a["goal"])
    return orientation.step(a["q"], a["z"], 2, a["force"], a["goal"], cfg, 3, a["scale"], **kind)


@st.composite
def orientation_arguments(draw) -> tuple[str, dict, str]:
    name = draw(st.sampled_from(sorted(ORIENTATION_ARGS)))
    arrays = {}
    for arg, axes in ORIENTATION_ARGS[name].items():
        values = draw(argument(axes))
        if axes.endswith("4") and values.ndim and draw(st.integers(0, 3)):  # mostly unit
            with np.errstate(all="ignore"):
                values = values / np.linalg.norm(values, axis=-1, keepdims=True)
        arrays[arg] = values
    return name, arrays, draw(st.sampled_from(["log", "ude"]))


@settings(SETTINGS, max_examples=300)
@given(case=orientation_arguments(), use_torch=st.booleans())
def test_orientation_functions(case, use_torch) -> None:
    """A CvaeDmpError, or finite results whose quaternions are of unit norm."""
    name, arrays, formulation = case

    def run(a: dict):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # fit_weights' half turns
            return _orientation_call(name, a, formulation)

    result = _finite_or_error(f"orientation.{name}", run, arrays, use_torch)
    if result is None:
        return
    first = outputs(result)[0]
    first = first.numpy() if isinstance(first, torch.Tensor) else np.asarray(first)
    if name in ("rollout", "exp_map", "step"):
        np.testing.assert_allclose(np.linalg.norm(first, axis=-1), 1.0, atol=1e-9)


def _mostly(draw, usual: st.SearchStrategy, unusual: st.SearchStrategy):
    """A draw from ``usual`` three times in four, else from ``unusual``."""
    return draw(usual if draw(st.integers(0, 3)) else unusual)


@st.composite
def config_fields(draw) -> dict:
    fields = {
        "n_steps": _mostly(
            draw, st.integers(20, 400), st.sampled_from([-3, 2, 5, 16, 10**7, 10**9, 2**70])
        ),
        "n_basis": _mostly(draw, st.integers(2, 60), st.sampled_from([-1, 1, 10**5, 2**64])),
        "n_dims": _mostly(draw, st.integers(1, 2), st.sampled_from([0, 3, 10**6])),
        "alpha_z": _mostly(draw, st.floats(1.0, 40.0), st.sampled_from([-1.0, 200.0, 1e4, np.nan])),
        "alpha_x": _mostly(draw, st.floats(0.1, 10.0), st.sampled_from([0.0, 1000.0, np.inf])),
        "tau": draw(st.floats(0.5, 5.0)),
        "run_time": draw(st.floats(0.1, 2.0)),
        "scaling": _mostly(draw, st.sampled_from(["none", "paper"]), st.just("bogus")),
    }
    if draw(st.booleans()):
        fields["beta_z"] = draw(st.floats(0.1, 50.0))
    return fields


@SETTINGS
@given(fields=config_fields())
def test_configurations(fields) -> None:
    """A configuration is rejected naming a field, or it is stable: a unit step stays
    bounded (the issue's unstable ones reached 1e4 to inf)."""
    try:
        cfg = DMPConfig(**fields)
    except CvaeDmpError as err:
        event(type(err).__name__)
        assert any(name in str(err) for name in fields), err
        return
    event("a stable configuration")
    assert np.isfinite(cfg.basis).all()
    y = rollout(np.zeros((cfg.n_steps, cfg.n_dims)), np.zeros(cfg.n_dims), np.ones(cfg.n_dims), cfg)
    assert np.abs(y).max() < 100.0


ARRAY_KINDS = st.sampled_from(["float", "int", "complex", "bool", "str", "bytes", "huge_int"])


def _array(kind: str, shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
    values = rng.normal(size=shape)
    return {
        "float": values,
        "int": np.rint(values * 3).astype(np.int64),
        "complex": values + 1j,
        "bool": values > 0,
        "str": values.astype(str),
        "bytes": values.astype(str).astype(bytes),
        "huge_int": np.full(shape, 10**12, dtype=np.int64),
    }[kind]


@st.composite
def npz_arrays(draw) -> dict[str, np.ndarray]:
    """The npz layout's arrays: a valid set with at most one array of another kind or shape,
    or a key left out."""
    rng = np.random.default_rng(draw(st.integers(0, 2**16)))
    b, steps, d = draw(st.integers(1, 4)), draw(st.integers(2, 6)), draw(st.integers(1, 3))
    k = draw(st.integers(1, 3))
    arrays = {
        "trajectories": rng.normal(size=(b, steps, d)),
        "labels": rng.integers(0, k, b),
        "task_names": np.array([f"task{i}" for i in range(k)]),
    }
    if draw(st.booleans()):
        name = draw(st.sampled_from(sorted(arrays)))
        shape = tuple(draw(st.lists(st.integers(0, 4), max_size=3)))
        arrays[name] = _array(draw(ARRAY_KINDS), shape, rng)
    for name in draw(st.sets(st.sampled_from(["labels", "task_names"]), max_size=1)):
        del arrays[name]
    return arrays


@SETTINGS
@given(arrays=npz_arrays())
def test_npz_loader(tmp_path_factory, arrays) -> None:
    path = tmp_path_factory.mktemp("npz") / "d.npz"
    with open(path, "wb") as stream:
        np.savez(stream, **arrays)
    _check_dataset(lambda: Dataset.from_npz(path))


@st.composite
def csv_rows(draw) -> list[list[str]]:
    """The csv layout: a valid table with at most one cell replaced, or a row dropped."""
    d, steps = draw(st.integers(1, 2)), draw(st.integers(2, 5))
    points = st.lists(st.tuples(*[st.floats(-5, 5)] * d), min_size=steps, max_size=steps)
    rows = [
        [str(i), draw(st.sampled_from("ab")), repr(t / (steps - 1)), *map(repr, point)]
        for i in range(draw(st.integers(1, 3)))
        for t, point in enumerate(draw(points))
    ]
    if draw(st.booleans()):
        row, column = draw(st.integers(0, len(rows) - 1)), draw(st.integers(0, d + 2))
        cell = st.sampled_from(["", "a", "nan", "inf", "-1e308", "1e309", "0.0", "1"])
        rows[row][column] = draw(cell)
    if draw(st.booleans()):
        del rows[draw(st.integers(0, len(rows) - 1))]
    return [["trajectory", "task", "t", *"xy"[:d]], *rows]


@SETTINGS
@given(rows=csv_rows())
def test_csv_loader(tmp_path_factory, rows) -> None:
    text = io.StringIO()
    csv.writer(text).writerows(rows)
    path = tmp_path_factory.mktemp("csv") / "d.csv"
    path.write_text(text.getvalue())
    _check_dataset(lambda: Dataset.from_csv(path))


def _check_dataset(load) -> None:
    """``load()`` raises a CvaeDmpError or gives a valid, finite data set."""
    try:
        data = load()
    except CvaeDmpError as err:
        event(type(err).__name__)
        assert str(err)
        return
    event("a data set")
    assert np.isfinite(data.trajectories).all() and data.trajectories.ndim == 3
    assert ((data.labels >= 0) & (data.labels < data.n_tasks)).all()
    assert all(isinstance(name, str) and name for name in data.task_names)


@pytest.mark.parametrize("content", [b"", b"\x00" * 7, b"PK\x05\x06" + b"\x00" * 18])
def test_npz_loader_on_garbage(tmp_path, content) -> None:
    path = tmp_path / "g.npz"
    path.write_bytes(content)
    with pytest.raises(DataError, match=r"g\.npz"):
        Dataset.from_npz(path)


@functools.cache
def _tiny_model() -> CVAEDMP:
    data = Dataset.builtin(digits=("1", "2"), n_per_task=2)
    config = ModelConfig(epochs=1, batch_size=64, augment_per_demo=1)
    return CVAEDMP(config).fit(data, progress=False)


@st.composite
def generate_arguments(draw) -> dict:
    """Arguments of ``generate``: a valid call with at most one argument replaced."""
    point = st.lists(st.floats(-2.0, 2.0), min_size=2, max_size=2)
    n = draw(st.integers(1, 3))
    arguments = {
        "task": draw(st.sampled_from(["1", "2"])),
        "start": draw(point),
        "goal": draw(st.lists(point, min_size=n, max_size=n)),
        "n": draw(st.sampled_from([None, n])),
    }
    unusual = {
        "task": st.sampled_from(["9", b"1", 1, None]),
        "start": st.one_of(
            st.lists(VALUES, min_size=1, max_size=3),
            st.sampled_from([[1 + 1j, 0.0], "ab", None, [[0.0, 1.0], [1.0]]]),
        ),
        "goal": st.sampled_from([[np.nan, 0.0], [[0.0, 1.0]] * 7, np.zeros((1, 1, 2))]),
        "n": st.sampled_from([0, -1, 2.5, True, 10**12, "3"]),
    }
    if draw(st.booleans()):
        name = draw(st.sampled_from(sorted(unusual)))
        arguments[name] = draw(unusual[name])
    return arguments


@SETTINGS
@given(arguments=generate_arguments())
def test_generate(arguments) -> None:
    try:
        result = _tiny_model().generate(**arguments)
    except CvaeDmpError as err:
        event(type(err).__name__)
        assert str(err)
        return
    event("trajectories")
    assert np.isfinite(result.positions).all()
    np.testing.assert_allclose(result.positions[:, 0], result.start, atol=1e-12)
    np.testing.assert_allclose(result.positions[:, -1], result.goal, atol=1e-9)


# --- issue 25: the npz loader's members, the CLI's number and path options -------------------


def _npz_bytes(arrays: dict[str, np.ndarray]) -> dict[str, bytes]:
    """The ``.npy`` member of each array."""
    members = {}
    for name, array in arrays.items():
        stream = io.BytesIO()
        np.save(stream, array)
        members[f"{name}.npy"] = stream.getvalue()
    return members


@st.composite
def npz_members(draw) -> list[tuple[str, bytes]]:
    """The members of a valid npz data set with context, one of them damaged: a flipped or
    dropped byte, a header whose shape or dtype was rewritten, or a member stored twice."""
    rng = np.random.default_rng(draw(st.integers(0, 2**16)))
    arrays = {
        "trajectories": rng.normal(size=(3, 4, 2)),
        "labels": np.array([0, 1, 0]),
        "task_names": np.array(["a", "b"]),
        "context_goal": rng.normal(size=(3, 2)),
    }
    members = list(_npz_bytes(arrays).items())
    index = draw(st.integers(0, len(members) - 1))
    name, data = members[index]
    how = draw(st.sampled_from(["flip", "cut", "shape", "dtype", "twice", "none"]))
    if how == "flip":
        at = draw(st.integers(0, len(data) - 1))
        data = data[:at] + bytes([data[at] ^ (1 << draw(st.integers(0, 7)))]) + data[at + 1 :]
    elif how == "cut":
        data = data[: draw(st.integers(0, len(data) - 1))]
    elif how == "shape":
        shape = draw(st.sampled_from(["()", "(0,)", "(10000000000000,)", "(3, 4, 2, 1)", "(-1,)"]))
        data = re.sub(rb"\(\d[\d, ]*\)", shape.encode(), data, count=1)
    elif how == "dtype":
        dtype = draw(st.sampled_from(["|O", "<U3", "|V8", "<c16", "|b1", ">f8", "<f2", "bogus"]))
        data = re.sub(rb"'descr': '[^']*'", f"'descr': '{dtype}'".encode(), data, count=1)
    members[index] = (name, data)
    if how == "twice":
        members.append((name, data))
    return members


@SETTINGS
@given(members=npz_members())
def test_npz_loader_members(tmp_path_factory, members) -> None:
    path = tmp_path_factory.mktemp("members") / "d.npz"
    with warnings.catch_warnings():  # zipfile warns of the duplicated names it writes
        warnings.simplefilter("ignore", UserWarning)
        with zipfile.ZipFile(path, "w") as archive:
            for name, data in members:
                archive.writestr(name, data)
    _check_dataset(lambda: Dataset.from_npz(path))


#: Numbers as text in every form, and text that is not a finite number.
NUMBER_TEXT = st.one_of(
    st.floats(-1e3, 1e3).map(repr),
    st.floats(-1e3, 1e3).map(lambda x: f"{x:e}"),
    st.floats(-1e3, 1e3).map(lambda x: f"{x:.2E}"),
    st.integers(-(10**6), 10**6).map(str),
    st.sampled_from(["nan", "-inf", "1e999", "-1e999", "", "abc", "-", "-e5", "1_0", "0x1"]),
    st.sampled_from(["-.5", "-5.", "+1", "1" + "0" * 400, "-" + "9" * 5000]),
)
#: What an output option may name (created in the test's folder).
OUTPUTS = ("new.npz", "new.csv", "sub/dir/new.npz", "x.txt", "fifo.npz", "link.npz", "dir.npz")
#: What a model option may name.
MODELS = ("model", "missing.pt", "dir.npz", "garbage.pt", "/dev/null", "data.npz")


@functools.cache
def _cli_folder() -> Path:
    """A folder with a small model, a data file, garbage, a FIFO, a link to it, a folder."""
    folder = Path(tempfile.mkdtemp(prefix="cvae_dmp_fuzz_"))
    _tiny_model().save(folder / "model")
    Dataset.builtin(digits=("1",), n_per_task=2).to_npz(folder / "data.npz")
    (folder / "garbage.pt").write_bytes(b"PK\x03\x04" + bytes(range(256)))
    os.mkfifo(folder / "fifo.npz")
    (folder / "link.npz").symlink_to(folder / "fifo.npz")
    (folder / "dir.npz").mkdir()
    return folder


@SETTINGS
@given(
    command=st.sampled_from(["generate", "finetune"]),
    start=st.lists(NUMBER_TEXT, min_size=2, max_size=3),
    goal=st.lists(NUMBER_TEXT, min_size=1, max_size=2),
    n=st.one_of(st.integers(-2, 3).map(str), st.sampled_from(["1e3", "100001", "x"])),
    model=st.sampled_from(MODELS),
    out=st.sampled_from(OUTPUTS),
)
def test_cli_numbers_and_paths(command, start, goal, n, model, out) -> None:
    folder = _cli_folder()
    goal = goal if len(goal) == 2 else [*goal, "0.5"]
    argv = [command, "1", "--model", str(folder / model), "--start", *start, "--goal", *goal]
    argv += ["-n", n] if command == "generate" else ["--via", "0.5", "0.5"]
    argv += ["--out", str(folder / out)]
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):
        try:
            code = main(argv)
        except SystemExit as done:  # argparse: malformed options
            code = done.code
    event(f"exit {code}")
    assert code in (0, 2), stderr.getvalue()
    assert "internal error" not in stderr.getvalue()
    assert stat.S_ISFIFO((folder / "fifo.npz").lstat().st_mode)
    assert (folder / "link.npz").is_symlink() and (folder / "dir.npz").is_dir()
    assert not list(folder.rglob("*.tmp"))
    if code == 0:
        written = Dataset.from_npz if out.endswith(".npz") else Dataset.from_csv
        assert np.isfinite(written(folder / out).trajectories).all()


def _integer_options() -> list[tuple[str, list[str], str]]:
    """Every integer option of every command: (command, the arguments it needs, option)."""
    base = {
        "train": ["--out", "m.pt"],
        "evaluate": [],
        "demo": [],
        "plot": ["--model", "m.pt", "--out", "f"],
        "generate": [
            "1",
            "--model",
            "m",
            "--start",
            "0",
            "0",
            "--goal",
            "1",
            "1",
            "--out",
            "g.npz",
        ],
        "robot": ["--env", "reach"],
        "demos": ["--env", "reach", "--out", "d.npz"],
    }
    options = {
        "train": ["--epochs", "--batch-size", "--max-steps", "--augment-per-demo",
                  "--finetune-steps", "--seed"],
        "evaluate": ["--goals", "--seed", "--epochs"],
        "demo": ["--goals", "--seed"],
        "plot": ["--seed"],
        "generate": ["-n"],
        "robot": ["--episodes", "--seed", "--model-seed", "--workers"],
        "demos": ["--per-task", "--seed", "--steps", "--linger"],
    }  # fmt: skip
    return [(c, base[c], option) for c, names in options.items() for option in names]


def _parse(command: str, argv: list[str]) -> argparse.Namespace:
    """``argv`` parsed as ``cvae-dmp`` does (the robot commands by their own parser)."""
    if command not in ("robot", "demos"):
        return build_parser().parse_args([command, *argv])
    from cvae_dmp.robot import cli as robot_cli

    parser = Parser(prog="cvae-dmp")
    commands = parser.add_subparsers(dest="command", required=True)
    robot_cli.add_parser(commands)
    robot_cli.add_demos_parser(commands)
    return parser.parse_args([command, *argv])


@SETTINGS
@given(
    case=st.sampled_from(_integer_options()),
    text=st.one_of(
        st.integers(-(2**70), 2**70).map(str),
        st.integers(-3, 3).map(str),
        NUMBER_TEXT,
    ),
)
def test_integer_options_are_bounded_while_parsing(case, text) -> None:
    command, argv, option = case
    if command in ("robot", "demos"):
        pytest.importorskip("gymnasium")
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):
        try:
            args = _parse(command, [*argv, option, text])
        except SystemExit as done:
            assert done.code == 2 and f"argument {option}" in stderr.getvalue()
            event("refused")
            return
    event("parsed")
    value = getattr(args, option.lstrip("-").replace("-", "_"))
    assert isinstance(value, int) and 0 <= value <= MAX_SEED
