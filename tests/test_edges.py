"""Regression tests of issue 25, the hardening at the edges: special files are neither
replaced nor read, every output is written aside and renamed, damaged npz and model files
are refused, every user error is a CvaeDmpError of its class (API and CLI), the CLI checks
its options before any work, Ctrl-C is one line and exit 130, negative numbers in every
form are numbers. A test that could hang (a FIFO read) runs in a child with a timeout."""

from __future__ import annotations

import io
import os
import re
import signal
import stat
import subprocess
import sys
import textwrap
import warnings
import zipfile
from pathlib import Path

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
    FileError,
    ModelFileError,
    NonFiniteResultError,
    OutOfRangeError,
    ShapeError,
)
from cvae_dmp._files import write_text
from cvae_dmp.cli import main
from cvae_dmp.dynamics import frame_matrices
from cvae_dmp.evaluation import write_report
from cvae_dmp.model import ModelConfig
from cvae_dmp.model.io import load_model, save_model

#: Seconds after which a child that should have refused its input at once counts as hung.
HANG = 240


@pytest.fixture(scope="module")
def model() -> CVAEDMP:
    data = Dataset.builtin(digits=("1", "2"), n_per_task=3)
    return CVAEDMP(ModelConfig(epochs=1, augment_per_demo=1)).fit(data, progress=False)


@pytest.fixture(scope="module")
def model_file(model, tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("edges") / "model.pt"
    model.save(path)
    return str(path)


def special_files(folder: Path) -> dict[str, Path]:
    """A FIFO, a symbolic link to it, a folder and (where this process may make one) a
    character device like ``/dev/null``, all in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    files = {"fifo": folder / "fifo.npz", "link": folder / "link.npz", "folder": folder / "dir.npz"}
    os.mkfifo(files["fifo"])
    files["link"].symlink_to(files["fifo"])
    files["folder"].mkdir()
    try:
        os.mknod(folder / "null.npz", stat.S_IFCHR | 0o666, os.makedev(1, 3))
        files["device"] = folder / "null.npz"
    except (PermissionError, OSError):
        pass
    return files


def kinds(folder: Path) -> dict[str, int]:
    """The file type of every entry of ``folder`` (links not followed)."""
    return {p.name: stat.S_IFMT(p.lstat().st_mode) for p in sorted(folder.iterdir())}


# --- 1. outputs: one writer, never over a special file ---------------------------------------


def test_no_writer_replaces_a_special_file(model, tmp_path) -> None:
    files = special_files(tmp_path / "out")
    before = kinds(tmp_path / "out")
    data = Dataset.builtin(digits=("1",), n_per_task=2)
    writers = {
        "to_npz": data.to_npz,
        "to_csv": data.to_csv,
        "save": model.save,
        "write_text": lambda path: write_text(path, "x"),
    }
    for name, write in writers.items():
        for kind, path in files.items():
            with pytest.raises(FileError, match=re.escape(str(path))) as info:
                write(path)
            assert "not a regular file" in str(info.value), (name, kind)
    os.mkfifo(tmp_path / "out" / "report.md")
    with pytest.raises(FileError, match=r"report\.md"):
        write_report({}, tmp_path / "out" / "report")
    assert not (tmp_path / "out" / "report.json").exists()  # both were checked first
    (tmp_path / "out" / "report.md").unlink()
    assert kinds(tmp_path / "out") == before  # nothing replaced, no temporary file left


def test_npz_and_csv_outputs_are_written_aside_and_keep_the_umask_mode(tmp_path) -> None:
    data = Dataset.builtin(digits=("1",), n_per_task=2)
    old = os.umask(0o027)
    try:
        for name, write in (("d.npz", data.to_npz), ("d.csv", data.to_csv)):
            target = tmp_path / name
            target.write_text("old")
            target.chmod(0o604)
            inode = target.stat().st_ino
            write(target)
            assert target.stat().st_ino != inode  # a new file renamed over the old one
            assert stat.S_IMODE(target.stat().st_mode) == 0o604  # the file's mode is kept
            (tmp_path / "new").mkdir(exist_ok=True)
            write(tmp_path / "new" / name)
            assert stat.S_IMODE((tmp_path / "new" / name).stat().st_mode) == 0o640
    finally:
        os.umask(old)
    np.testing.assert_array_equal(
        Dataset.from_npz(tmp_path / "d.npz").trajectories, data.trajectories
    )
    np.testing.assert_allclose(Dataset.from_csv(tmp_path / "d.csv").trajectories, data.trajectories)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.csv", "d.npz", "new"]


# --- 2. inputs: opened for what they are --------------------------------------------------------

READ_FIFOS = textwrap.dedent(
    """
    import os, sys
    from pathlib import Path
    import cvae_dmp as cd
    from cvae_dmp.data import load_npz_context
    folder = Path(sys.argv[1])
    fifo = folder / "data.npz"
    os.mkfifo(fifo)
    (folder / "digits").mkdir()
    os.mkfifo(folder / "digits" / "1.txt")
    readers = {
        "from_npz": lambda: cd.Dataset.from_npz(fifo),
        "from_csv": lambda: cd.Dataset.from_csv(fifo),
        "from_smnist": lambda: cd.Dataset.from_smnist(fifo),
        "from_lasa": lambda: cd.Dataset.from_lasa(fifo),
        "from_author_digits": lambda: cd.Dataset.from_author_digits(folder / "digits", ("1",)),
        "load_npz_context": lambda: load_npz_context(fifo),
        "CVAEDMP.load": lambda: cd.CVAEDMP.load(fifo),
        "from_npz(folder)": lambda: cd.Dataset.from_npz(folder),
        "from_csv(/dev/null)": lambda: cd.Dataset.from_csv("/dev/null"),
    }
    for name, read in readers.items():
        try:
            read()
        except cd.CvaeDmpError as err:
            print(name, type(err).__name__, str(err).splitlines()[0])
    """
)


def test_fifos_devices_and_folders_are_refused_unread(tmp_path) -> None:
    done = subprocess.run(
        [sys.executable, "-c", READ_FIFOS, str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=HANG,
        check=True,
    )
    lines = done.stdout.strip().splitlines()
    assert len(lines) == 9, done.stdout + done.stderr
    for line in lines:
        name, error, message = line.split(" ", 2)
        wanted = "ModelFileError" if name == "CVAEDMP.load" else "FileError"
        assert error == wanted and "not a regular file" in message, line


def _zip_members(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as archive:
        return {info.filename: archive.read(info) for info in archive.infolist()}


def _write_zip(path: Path, members: list[tuple[str, bytes]]) -> Path:
    with warnings.catch_warnings():  # zipfile warns of the duplicated names it writes
        warnings.simplefilter("ignore", UserWarning)
        with zipfile.ZipFile(path, "w") as archive:
            for name, data in members:
                archive.writestr(name, data)
    return path


def _npy(array: np.ndarray) -> bytes:
    stream = io.BytesIO()
    np.save(stream, array, allow_pickle=True)
    return stream.getvalue()


def _flip_last_data_byte(path: Path, member: str) -> None:
    """Flips a byte inside a stored member's data, leaving the zip directory intact."""
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo(member)
    raw = bytearray(path.read_bytes())
    name_length = int.from_bytes(raw[info.header_offset + 26 : info.header_offset + 28], "little")
    extra_length = int.from_bytes(raw[info.header_offset + 28 : info.header_offset + 30], "little")
    start = info.header_offset + 30 + name_length + extra_length
    raw[start + info.compress_size - 1] ^= 0x01
    path.write_bytes(bytes(raw))


GOOD = {
    "trajectories": np.zeros((2, 5, 2)),
    "labels": np.array([0, 1]),
    "task_names": np.array(["a", "b"]),
}


def _good_members(**changes: bytes) -> list[tuple[str, bytes]]:
    members = {f"{k}.npy": _npy(v) for k, v in GOOD.items()}
    members.update(changes)
    return list(members.items())


@pytest.mark.parametrize(
    ("members", "match"),
    [
        (
            [*_good_members(), ("labels.npy", _npy(np.array([1, 1])))],
            "more than once",
        ),
        (
            _good_members(**{"context_goal.npy": _npy(np.array([[1], "x"], dtype=object))}),
            "objects",
        ),
        (_good_members(**{"trajectories.npy": _npy(np.zeros((2, 5, 2)))[:-8]}), "declares shape"),
        (
            _good_members(
                **{"trajectories.npy": _npy(np.zeros(3)).replace(b"(3,)", b"(10000000000000,)")}
            ),
            "declares shape",
        ),
        (_good_members(**{"trajectories.npy": b"not an npy member"}), "not a readable npz"),
    ],
    ids=["duplicated", "object-context", "truncated-member", "huge-declared-shape", "not-npy"],
)
def test_npz_members_are_checked(tmp_path, members, match) -> None:
    path = _write_zip(tmp_path / "d.npz", members)
    with pytest.raises(DataError, match=match):
        Dataset.from_npz(path)


def test_npz_contexts_that_are_not_numbers_are_data_errors(tmp_path) -> None:
    for values in (np.array([["1.5"], ["2"]]), np.array([[1 + 1j], [2]]), np.zeros((2, 1, 1))):
        path = tmp_path / "d.npz"
        np.savez(path, **GOOD, context_goal=values)
        with pytest.raises(DataError, match="context"):
            Dataset.from_npz(path)


def test_a_damaged_npz_member_is_found_by_its_crc(tmp_path) -> None:
    path = tmp_path / "d.npz"
    np.savez(path, **GOOD)
    assert Dataset.from_npz(path).task_names == ("a", "b")
    _flip_last_data_byte(path, "trajectories.npy")
    with pytest.raises(DataError, match="CRC"):
        Dataset.from_npz(path)


def test_an_npy_file_named_npz_is_a_data_error(tmp_path) -> None:
    path = tmp_path / "d.npz"
    path.write_bytes(_npy(np.zeros((2, 5, 2))))
    with pytest.raises(DataError, match=r"an \.npy array, not an \.npz archive"):
        Dataset.from_npz(path)


def test_a_flipped_byte_in_a_model_file_is_found(model_file, tmp_path) -> None:
    path = tmp_path / "m.pt"
    path.write_bytes(Path(model_file).read_bytes())
    with zipfile.ZipFile(path) as archive:
        largest = max(archive.infolist(), key=lambda info: info.compress_size).filename
    _flip_last_data_byte(path, largest)
    with pytest.raises(ModelFileError, match="CRC"):
        CVAEDMP.load(path)


#: Values of the wrong type or shape for any field of a model file.
WRONG = [None, "x", 1.5, [1, 2], {"a": 1}, torch.zeros(3, 1, 2), torch.tensor([np.nan])]


@pytest.mark.parametrize("wrong", range(len(WRONG)))
def test_every_field_of_a_model_file_is_validated(model_file, tmp_path, wrong) -> None:
    content = load_model(model_file)
    fields = [key for key in content if key not in ("format", "version")]
    assert len(fields) >= 10
    for field in fields:
        path = tmp_path / f"{field}.pt"
        changed = {k: v for k, v in content.items() if k not in ("format", "version")}
        changed[field] = WRONG[wrong]
        save_model(path, changed)
        try:
            CVAEDMP.load(path)
        except ModelFileError as err:
            assert str(path) in str(err)
        else:  # only an optional field may take None (older files lack it)
            assert WRONG[wrong] is None and field == "demonstrations", field


def test_demonstrations_of_another_dimension_are_inconsistent(model_file, tmp_path) -> None:
    content = {k: v for k, v in load_model(model_file).items() if k not in ("format", "version")}
    demos = content["demonstrations"]
    content["demonstrations"] = {**demos, "trajectories": demos["trajectories"][..., :1]}
    save_model(tmp_path / "m.pt", content)
    with pytest.raises(ModelFileError, match="demonstrations"):
        CVAEDMP.load(tmp_path / "m.pt")


# --- 3. the hierarchy everywhere ----------------------------------------------------------------


def _with_context(context: object) -> Dataset:
    return Dataset(np.zeros((2, 5, 2)), [0, 1], ("a", "b"), context)


def _digits(message: str) -> int:
    """The longest run of digits in ``message``."""
    return max((len(run) for run in re.findall(r"\d+", message)), default=0)


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: DMPConfig(alpha_z=None), ArgumentTypeError, "alpha_z"),
        (lambda: DMPConfig(alpha_z=10**400), ConfigError, "alpha_z"),
        (lambda: DMPConfig(alpha_z=1e300), ConfigError, "alpha_z = 1e"),
        (lambda: DMPConfig(tau="1"), ArgumentTypeError, "tau"),
        (lambda: DMPConfig(scaling=np.array(["similarity", "none"])), ArgumentTypeError, "scaling"),
        (lambda: DMPConfig(scaling=None), ArgumentTypeError, "scaling"),
        (lambda: DMPConfig(n_steps=10**400), ConfigError, "n_steps"),
        (lambda: ModelConfig(epochs=10**400), ConfigError, "epochs"),
        (lambda: ModelConfig(learning_rate=-(10**300)), ConfigError, "learning_rate"),
        (lambda: Dataset.builtin(seed=-1), OutOfRangeError, "seed"),
        (lambda: Dataset.builtin(seed=1.5), ArgumentTypeError, "seed"),
        (lambda: CVAEDMP.load(None), ArgumentTypeError, "path"),
        (lambda: CVAEDMP.load(3), ArgumentTypeError, "path"),
        (lambda: _with_context([1]), DataError, "mapping"),
        (lambda: _with_context({1: [[0], [1]]}), DataError, "names"),
        (lambda: _with_context({"g": [[0]]}), DataError, "shape"),
        (lambda: _with_context({"g": [["x"], ["y"]]}), DataError, "real numbers"),
        (lambda: _with_context({"g": [[np.nan], [1]]}), DataError, "NaN"),
        (lambda: _with_context({"g": [[1], [1, 2]]}), DataError, "ragged"),
    ],
)  # fmt: skip
def test_user_errors_are_of_their_class(call, error, match) -> None:
    with pytest.raises(error, match=match) as info:
        call()
    assert isinstance(info.value, CvaeDmpError)
    assert _digits(str(info.value)) < 12, str(info.value)  # %.3g, no 300-digit numbers


def test_ragged_via_points_and_via_times_of_the_wrong_length(model) -> None:
    start, goal = [0.0, 1.0], [1.0, 0.0]
    with pytest.raises(DataError, match=r"via_points.*ragged"):
        model.finetune("1", start, goal, via_points=[[0.5, 0.5], [0.5]])
    with pytest.raises(ShapeError, match="via_times"):
        model.finetune("1", start, goal, via_points=[[0.5, 0.5]], via_times=[0.2, 0.5])
    with pytest.raises(DataError, match=r"via_times.*ragged"):
        model.finetune("1", start, goal, via_points=[[0.5, 0.5]], via_times=[[0.2], []])


def test_frames_that_overflow_are_errors() -> None:
    config = DMPConfig()
    tiny = np.array([[1e-310, 0.0]])
    with pytest.raises(NonFiniteResultError, match="inverse frame"):
        frame_matrices(np.zeros((1, 2)), tiny, config, inverse=True)
    assert np.isfinite(frame_matrices(np.zeros((1, 2)), tiny, config)).all()
    with pytest.raises(NonFiniteResultError, match=r"goal - y0"):
        frame_matrices(np.array([[-1e308, 0.0]]), np.array([[1e308, 0.0]]), config)
    with pytest.raises(ShapeError, match="goal"):
        frame_matrices(np.zeros((1, 2)), np.zeros((2, 2)), config)


def test_a_robot_model_with_two_dimensional_strokes_is_a_data_error() -> None:
    skills = pytest.importorskip("cvae_dmp.robot.skills")
    from cvae_dmp.robot.tasks import SPECS

    spec = next(iter(SPECS.values()))
    names = spec.stroke_names()
    flat = Dataset(np.zeros((len(names), 5, 2)), np.arange(len(names)), names)
    with pytest.raises(DataError, match=r"\(x, y, z, grip\).*d = 2"):
        skills.Skill.learn(flat, spec)


# --- 4. the CLI checks everything before the work ---------------------------------------------


def _refused(capsys, *argv: str, match: str) -> str:
    """Runs ``argv``: exit 2 with ``match`` on stderr, by argparse or by the command."""
    try:
        code = main(list(argv))
    except SystemExit as done:
        code = done.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert match in err and "internal error" not in err, err
    return err


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["demos", "--env", "reach", "--seed", "-1", "--out", "d.npz"], "--seed"),
        (["demos", "--env", "reach", "--per-task", "1000000000", "--out", "d.npz"], "--per-task"),
        (["demos", "--env", "reach", "--steps", "1", "--out", "d.npz"], "--steps"),
        (["demos", "--env", "reach", "--linger", "-1", "--out", "d.npz"], "--linger"),
        (["robot", "--env", "reach", "--episodes", "0"], "--episodes"),
        (["robot", "--env", "reach", "--model-seed", "-1"], "--model-seed"),
        (["robot", "--env", "reach", "--seed", "1e3"], "--seed"),
        (["robot", "--env", "reach", "--workers", "0"], "--workers"),
        (["train", "--epochs", "1" + "0" * 400, "--out", "m.pt"], "--epochs"),
        (["train", "--seed", "-1", "--out", "m.pt"], "--seed"),
        (["train", "--max-steps", "0", "--out", "m.pt"], "--max-steps"),
        (["evaluate", "--goals", "0"], "--goals"),
        (["evaluate", "--goals", "1000000000"], "--goals"),
        (["demo", "--seed", "4294967296"], "--seed"),
        (["plot", "--model", "m.pt", "--out", "f", "--seed", "x"], "--seed"),
        (["generate", "1", "--model", "m.pt", "--start", "0", "0", "--goal", "nan", "0",
          "--out", "g.npz"], "--goal"),
        (["generate", "1", "--model", "m.pt", "--start", "0", "0", "--goal", "1", "0",
          "-n", "0", "--out", "g.npz"], "-n"),
    ],
)  # fmt: skip
def test_options_are_refused_while_parsing(capsys, tmp_path, monkeypatch, argv, option) -> None:
    if argv[0] in ("robot", "demos"):
        pytest.importorskip("gymnasium")
    monkeypatch.chdir(tmp_path)
    err = _refused(capsys, *argv, match=f"argument {option}")
    assert _digits(err) < 12, err
    assert list(tmp_path.iterdir()) == []  # nothing was written, no folder made


def test_special_outputs_are_refused_before_the_work(capsys, tmp_path, model_file) -> None:
    files = special_files(tmp_path / "out")
    before = kinds(tmp_path / "out")
    missing = str(tmp_path / "missing.npz")  # would fail later: the output is checked first
    point = ("--start", "0", "1", "--goal", "1", "0")
    for path in map(str, files.values()):
        runs = [
            ["train", "--format", "npz", "--data", missing, "--out", path],
            ["evaluate", "--format", "npz", "--data", missing, "--json", path],
            ["evaluate", "--format", "npz", "--data", missing, "--markdown", path],
            ["generate", "1", "--model", missing, *point, "--out", path],
            ["finetune", "1", "--model", missing, *point, "--via", "0", "0", "--out", path],
        ]
        for argv in runs:
            _refused(capsys, *argv, match=path)
    assert kinds(tmp_path / "out") == before


def test_outputs_that_cannot_be_written_are_found_by_writing(capsys, tmp_path) -> None:
    if not Path("/proc/self").is_dir():
        pytest.skip("needs /proc")
    out = "/proc/cvae_dmp_model.pt"
    missing = str(tmp_path / "missing.npz")
    argv = ["train", "--format", "npz", "--data", missing, "--out", out]
    _refused(capsys, *argv, match=f"--out {out}: cannot write")


def test_robot_outputs_are_refused_before_recording(capsys, tmp_path) -> None:
    pytest.importorskip("gymnasium")
    files = special_files(tmp_path / "out")
    before = kinds(tmp_path / "out")
    _refused(capsys, "robot", "--env", "reach", "--json", str(files["fifo"]), match="--json")
    _refused(capsys, "demos", "--env", "reach", "--out", str(files["link"]), match="--out")
    _refused(capsys, "robot", "--env", "reach", "--render", str(files["fifo"]), match="--render")
    assert kinds(tmp_path / "out") == before


def _cli(*argv: str, timeout: float = HANG) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "cvae_dmp", *argv],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def test_fifo_inputs_do_not_hang_the_cli(tmp_path) -> None:
    fifo = tmp_path / "in.npz"
    os.mkfifo(fifo)
    out = str(tmp_path / "m.pt")
    for argv in (
        ["train", "--format", "npz", "--data", str(fifo), "--out", out],
        ["generate", "1", "--model", str(fifo), "--start", "0", "1", "--goal", "1", "0",
         "--out", str(tmp_path / "g.npz")],
    ):  # fmt: skip
        done = _cli(*argv)
        assert done.returncode == 2, done.stderr
        assert done.stderr.strip().count("\n") == 0 and "not a regular file" in done.stderr
    assert stat.S_ISFIFO(fifo.lstat().st_mode)


# --- 5. Ctrl-C ----------------------------------------------------------------------------------

#: ``cvae-dmp`` that says "training" when its training starts.
INTERRUPTED = textwrap.dedent(
    """
    import sys
    from cvae_dmp import CVAEDMP
    from cvae_dmp.cli import main
    fit = CVAEDMP.fit
    def announced(self, *args, **kwargs):
        print("training", flush=True)
        return fit(self, *args, **kwargs)
    CVAEDMP.fit = announced
    sys.exit(main(sys.argv[1:]))
    """
)


def _interrupted(code: str, argv: list[str], cue: str) -> tuple[int, str]:
    """Run ``python -c code *argv``, send SIGINT once it prints ``cue``: its status, stderr."""
    child = subprocess.Popen(
        [sys.executable, "-c", code, *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # A job started with & by a non-interactive shell ignores SIGINT, and so would the
        # child (Python keeps an inherited SIG_IGN): the default, as a terminal gives it.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        assert child.stdout.readline().strip() == cue
        child.send_signal(signal.SIGINT)
        _, err = child.communicate(timeout=HANG)
    finally:
        child.kill()
    return child.returncode, err


def test_ctrl_c_is_one_line_and_exit_130(tmp_path) -> None:
    out = tmp_path / "m.pt"
    argv = ["train", "--epochs", "1000000", "--max-steps", "10000000", "--out", str(out)]
    status, err = _interrupted(INTERRUPTED, argv, "training")
    assert status == 130, err
    assert err.strip().splitlines() == ["cvae-dmp train: interrupted"]
    assert list(tmp_path.iterdir()) == []  # no model, no temporary file


#: ``python -m cvae_dmp`` whose import of torch says "importing" and waits for the signal.
INTERRUPTED_IMPORT = textwrap.dedent(
    """
    import importlib.abc, runpy, sys, time
    class Slow(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path, target=None):
            if name == "torch":
                print("importing", flush=True)
                time.sleep(60)
    sys.meta_path.insert(0, Slow())
    sys.argv = ["cvae-dmp", *sys.argv[1:]]
    runpy.run_module("cvae_dmp", run_name="__main__")
    """
)


def test_ctrl_c_while_importing_is_one_line_and_exit_130() -> None:
    status, err = _interrupted(INTERRUPTED_IMPORT, ["train", "--out", "never.pt"], "importing")
    assert status == 130, err
    assert err.strip().splitlines() == ["cvae-dmp: interrupted"]


# --- 6. negative numbers in every form ---------------------------------------------------------


def test_negative_numbers_in_every_form_are_numbers(tmp_path, model_file) -> None:
    out = tmp_path / "g.npz"
    code = main(["generate", "1", "--model", model_file, "--start", "-5e-1", "-.25", "--goal",
                 "-1E2", "2.5e+1", "--out", str(out)])  # fmt: skip
    assert code == 0
    positions = Dataset.from_npz(out).trajectories[0]
    np.testing.assert_allclose(positions[0], [-0.5, -0.25], atol=1e-12)
    np.testing.assert_allclose(positions[-1], [-100.0, 25.0], atol=1e-6)
    code = main(["finetune", "1", "--model", model_file, "--start", "-5e-1", "0", "--goal",
                 "5E-1", "-1e0", "--via", "-0.1", "-5e-1",
                 "--out", str(tmp_path / "t.csv")])  # fmt: skip
    assert code == 0
    assert Dataset.from_csv(tmp_path / "t.csv").trajectories[0, 0].tolist() == [-0.5, 0.0]
