"""The ``cvae-dmp`` command on bad input: one line on stderr and exit status 2, checked
before long work; a traceback only with ``--debug``; the robot extra truly optional."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch
from cvae_dmp import CVAEDMP, CvaeDmpError, Dataset
from cvae_dmp.cli import ROBOT_EXTRA, main
from cvae_dmp.model import ModelConfig
from cvae_dmp.model.io import load_model, save_model

#: The modules of the optional extras, blocked in a child interpreter by a meta-path finder.
BLOCK_EXTRAS = textwrap.dedent(
    """
    import importlib.abc, sys
    EXTRAS = {"gymnasium", "pybullet", "pybullet_data", "panda_gym", "movement_primitives"}

    class BlockExtras(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in EXTRAS:
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
            return None

    sys.meta_path.insert(0, BlockExtras())
    from cvae_dmp.cli import main
    try:
        code = main(sys.argv[1:])
    except SystemExit as done:  # --help
        code = done.code
    loaded = sorted(m for m in sys.modules if m.split(".")[0] in EXTRAS)
    print("extras loaded:", loaded)
    sys.exit(code)
    """
)


def without_extras(*argv: str) -> subprocess.CompletedProcess:
    """Runs ``cvae-dmp argv`` in a child interpreter where the extras cannot be imported."""
    command = [sys.executable, "-c", BLOCK_EXTRAS, *argv]
    return subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)


@pytest.fixture(scope="module")
def model_file(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("cli_errors") / "model.pt"
    data = Dataset.builtin(digits=("1", "2"), n_per_task=3)
    CVAEDMP(ModelConfig(epochs=1, augment_per_demo=1)).fit(data, progress=False).save(path)
    return str(path)


def _fails(capsys, *argv: str, match: str) -> str:
    """Runs ``argv``, asserting exit 2 and one line on stderr that contains ``match``."""
    code = main(list(argv))
    _, err = capsys.readouterr()
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], err
    return lines[0]


def _npz(path, **arrays) -> str:
    with open(path, "wb") as stream:
        np.savez(stream, **arrays)
    return str(path)


def test_help_and_training_without_the_extras(tmp_path) -> None:
    done = without_extras("--help")
    assert done.returncode == 0, done.stderr
    assert "robot" in done.stdout and "extras loaded: []" in done.stdout
    out = tmp_path / "m.pt"
    tiny = ("--epochs", "1", "--augment-per-demo", "1", "--baselines", "none")
    done = without_extras("train", "--tasks", "1", *tiny[:4], "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "extras loaded: []" in done.stdout and CVAEDMP.load(out).task_names == ("1",)


def test_robot_without_the_extras_names_the_extra() -> None:
    done = without_extras("robot", "--env", "reach")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"cvae-dmp robot: needs the robot extra (the module 'gymnasium' is not installed): "
        f"{ROBOT_EXTRA}"
    ]


def test_other_commands_do_not_import_the_robot_package() -> None:
    code = "import sys, cvae_dmp.cli; print(sorted(m for m in sys.modules if 'robot' in m))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


@pytest.mark.parametrize(
    ("content", "match"),
    [(b"", "not a readable npz"), (b"PK\x03\x04broken", "not a readable npz")],
    ids=["empty", "corrupt"],
)
def test_unreadable_data_files(capsys, tmp_path, content, match) -> None:
    path = tmp_path / "data.npz"
    path.write_bytes(content)
    _fails(
        capsys,
        "train",
        "--format",
        "npz",
        "--data",
        str(path),
        "--out",
        str(tmp_path / "m.pt"),
        match=match,
    )


def test_data_file_contents(capsys, tmp_path) -> None:
    out = str(tmp_path / "m.pt")
    zero_d = _npz(
        tmp_path / "a.npz", trajectories=np.zeros((1, 5, 2)), labels=[0], task_names=np.array("a")
    )
    _fails(capsys, "train", "--format", "npz", "--data", zero_d, "--out", out, match="task_names")
    huge = _npz(tmp_path / "b.npz", trajectories=np.zeros((2, 5, 2)), labels=np.array([0, 10**9]))
    _fails(capsys, "train", "--format", "npz", "--data", huge, "--out", out, match="labels")
    short = _npz(tmp_path / "c.npz", points=np.zeros((3, 4)), offsets=[0, 2, 9], labels=[1, 2])
    _fails(capsys, "train", "--format", "smnist", "--data", short, "--out", out, match="offsets")
    (tmp_path / "lasa").mkdir()
    (tmp_path / "lasa" / "Empty.mat").write_bytes(b"")
    _fails(
        capsys,
        "train",
        "--format",
        "lasa",
        "--data",
        str(tmp_path / "lasa"),
        "--out",
        out,
        match="Empty.mat",
    )


def test_a_single_demonstration_without_augmentation(capsys, tmp_path) -> None:
    one = _npz(
        tmp_path / "one.npz",
        trajectories=Dataset.builtin(("1",), n_per_task=1).trajectories,
        labels=[0],
    )
    out = tmp_path / "m.pt"
    _fails(
        capsys,
        "train",
        "--format",
        "npz",
        "--data",
        one,
        "--augment-per-demo",
        "0",
        "--out",
        str(out),
        match="augment_per_demo",
    )
    assert not out.exists()


def test_outputs_are_checked_before_the_work(capsys, tmp_path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    # The data path does not exist: the error must be about the output, checked first.
    missing = str(tmp_path / "missing.npz")
    _fails(
        capsys,
        "train",
        "--format",
        "npz",
        "--data",
        missing,
        "--out",
        str(blocker / "m.pt"),
        match="--out",
    )
    _fails(
        capsys,
        "evaluate",
        "--format",
        "npz",
        "--data",
        missing,
        "--json",
        str(blocker / "r.json"),
        match="--json",
    )
    _fails(capsys, "train", "--out", str(tmp_path), match="is a folder")


def test_model_files(capsys, tmp_path, model_file) -> None:
    args = ["--start", "0", "1", "--goal", "1", "0", "--out", str(tmp_path / "g.npz")]
    content = load_model(model_file)
    content["dmp_config"] = {**content["dmp_config"], "n_steps": 10**9}
    save_model(
        tmp_path / "big.pt", {k: v for k, v in content.items() if k not in ("format", "version")}
    )
    _fails(capsys, "generate", "1", "--model", str(tmp_path / "big.pt"), *args, match="n_steps")
    with pytest.raises(SystemExit) as refused:  # -n is bounded while parsing
        main(["generate", "1", "--model", model_file, "-n", "1000000000", *args])
    assert refused.value.code == 2 and "argument -n" in capsys.readouterr().err
    _fails(capsys, "generate", "9", "--model", model_file, *args, match="unknown task '9'")


def test_debug_shows_the_traceback(tmp_path) -> None:
    with pytest.raises(CvaeDmpError, match="no such file"):
        main(["--debug", "generate", "1", "--model", str(tmp_path / "none.pt"), "--start", "0", "0",
              "--goal", "1", "1", "--out", str(tmp_path / "g.npz")])  # fmt: skip


def test_internal_errors_are_one_line_with_exit_1(
    capsys, monkeypatch, model_file, tmp_path
) -> None:
    def broken(*args, **kwargs):
        raise RuntimeError("a bug")

    monkeypatch.setattr(torch, "randn", broken)
    code = main(["generate", "1", "--model", model_file, "--start", "0", "1", "--goal", "1", "0",
                 "--out", str(tmp_path / "g.npz")])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and "--debug" in err[0]
