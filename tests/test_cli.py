"""The ``cvae-dmp`` command, run in-process on tiny settings, and its input errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from cvae_dmp import Dataset, box_penetration
from cvae_dmp.cli import build_parser, main
from cvae_dmp.evaluation.figures import FIGURES

TINY = ["--epochs", "2", "--augment-per-demo", "2", "--finetune-steps", "5"]


@pytest.fixture(scope="module")
def model_file(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("cli") / "model.pt"
    assert main(["train", "--tasks", "1", "2", *TINY, "--out", str(path)]) == 0
    return str(path)


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_subcommands() -> None:
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    assert {"train", "generate", "finetune", "evaluate", "plot", "demo"} <= set(commands)


def test_train_normalises_the_forces_as_asked(model_file, tmp_path) -> None:
    from cvae_dmp import CVAEDMP

    assert CVAEDMP.load(model_file).config.normalise_force == "global"
    path = tmp_path / "task.pt"
    argv = ["train", "--tasks", "1", "2", *TINY, "--normalise-force", "task", "--out", str(path)]
    assert main(argv) == 0
    model = CVAEDMP.load(path)
    assert model.config.normalise_force == "task"
    assert not torch.equal(model.force_mean[0], model.force_mean[1])


def test_train_resume_adds_tasks_and_keeps_the_model_file(model_file, tmp_path, capsys) -> None:
    from cvae_dmp import CVAEDMP

    path, before = tmp_path / "more.pt", Path(model_file).read_bytes()
    code, text, _ = _run(capsys, "train", "--tasks", "7", "--resume", model_file, "--epochs",
                         "3", "--out", str(path))  # fmt: skip
    assert code == 0 and "added ('7',)" in text and "3 tasks" in text
    model, old = CVAEDMP.load(path), CVAEDMP.load(model_file)
    assert model.task_names == ("1", "2", "7") and model.config.epochs == 3
    np.testing.assert_allclose(
        model.generate("2", [0, 1], [1, 0], sample=False).positions,
        old.generate("2", [0, 1], [1, 0], sample=False).positions,
        atol=1e-6,
    )
    for extra, message in (
        (["--tasks", "2"], "already has the tasks ['2']"),
        (["--tasks", "7", "--scaling", "none"], "--scaling: set by the --resume model"),
        (["--tasks", "7", "--normalise-force", "task"], "--normalise-force"),
    ):
        code, _, err = _run(capsys, "train", *extra, "--resume", model_file, "--out", model_file)
        assert code == 2 and message in err, err
        assert Path(model_file).read_bytes() == before


def test_generate_writes_loadable_trajectories(model_file, tmp_path, capsys) -> None:
    out = tmp_path / "g.npz"
    code, text, _ = _run(
        capsys, "generate", "2", "--model", model_file, "--start", "0", "1", "--goal", "1",
        "0", "-n", "3", "--out", str(out),
    )  # fmt: skip
    assert code == 0 and "3 trajectories" in text
    data = Dataset.from_npz(out)
    assert data.trajectories.shape == (3, 100, 2) and data.task_names == ("2",)
    np.testing.assert_allclose(data.trajectories[:, -1], np.tile([1.0, 0.0], (3, 1)), atol=1e-9)
    csv = tmp_path / "g.csv"
    assert main(["generate", "1", "--model", model_file, "--start", "0", "1", "--goal",
                 "1", "0", "--mean", "--out", str(csv)]) == 0  # fmt: skip
    assert Dataset.from_csv(csv).trajectories.shape == (1, 100, 2)


def test_finetune_task_and_auto(model_file, tmp_path, capsys) -> None:
    out = tmp_path / "f.npz"
    base = ["--model", model_file, "--start", "0", "1", "--goal", "1", "0", "--out", str(out)]
    code, text, _ = _run(capsys, "finetune", "auto", *base, "--via", "0.4", "0.5")
    assert code == 0 and "via-point distances" in text
    assert text.split()[1].rstrip(":") in {"1", "2"}
    vias = ["--via", "0.4", "0.5", "--via", "0.6", "0.3"]
    code, text, _ = _run(capsys, "finetune", "1", *base, *vias)
    assert code == 0 and text.count(",") >= 2
    assert Dataset.from_npz(out).task_names == ("1",)


def test_finetune_around_a_box(model_file, tmp_path, capsys) -> None:
    out = tmp_path / "f.npz"
    base = ["--model", model_file, "--start", "0", "1", "--goal", "1", "0", "--out", str(out)]
    code, text, _ = _run(capsys, "finetune", "2", *base, "--avoid", "0.5", "0.5", "0.05", "0.05")
    assert code == 0 and "box depths" in text and "via-point" not in text, text
    tuned = Dataset.from_npz(out).trajectories
    assert ("NOT" in text) == bool(box_penetration(tuned, [[0.5, 0.5]], [[0.05, 0.05]]).max())
    box = ["--avoid", "0.5", "0.5", "0.05", "0.05", "0.02", "--via", "0.4", "0.5"]
    code, text, _ = _run(capsys, "finetune", "auto", *base, *box)
    assert code == 0 and "box depths" in text and "via-point distances" in text


def test_evaluate_json_layout_with_baselines(tmp_path, capsys) -> None:
    out, md = tmp_path / "e.json", tmp_path / "e.md"
    code, _, _ = _run(
        capsys, "evaluate", "--tasks", "1", "7", *TINY, "--goals", "2", "--json", str(out),
        "--markdown", str(md), "--baselines", "single_demo_dmp", "promp",
    )  # fmt: skip
    assert code == 0
    table = json.loads(out.read_text())
    assert table["train_s"] > 0
    assert set(table["tasks"]) == {"1", "7"}
    wanted = {"end_error", "end_error_tuned", "via_error", "shape_error", "finetune_s"}
    for metrics in table["tasks"].values():
        assert wanted | {"spread_ratio"} <= set(metrics)
    assert set(table["baselines"]) == {"single_demo_dmp", "promp"}
    assert set(table["baselines"]["promp"]) == {"1", "7"}
    assert "| 7 | promp |" in md.read_text()


def test_evaluate_saved_model_without_baselines(model_file, capsys) -> None:
    code, text, _ = _run(capsys, "evaluate", "--tasks", "2", "--model", model_file,
                         "--goals", "2", "--baselines", "none")  # fmt: skip
    table = json.loads(text)
    assert code == 0 and table["train_s"] is None and table["baselines"] == {}
    assert list(table["tasks"]) == ["2"]


def test_plot_writes_the_figures(model_file, tmp_path, capsys) -> None:
    code, _, _ = _run(capsys, "plot", "--model", model_file, "--out", str(tmp_path))
    assert code == 0
    for name in FIGURES:
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"


def test_demo_writes_report_model_and_figures(tmp_path, capsys) -> None:
    code, text, _ = _run(capsys, "demo", "--out", str(tmp_path), "--goals", "2", *TINY,
                         "--baselines", "points_cvae")  # fmt: skip
    assert code == 0 and "| 3 | points_cvae |" in text
    report = json.loads((tmp_path / "report.json").read_text())
    assert set(report) == {"train", "1", "2", "3", "7", "baselines", "baseline_train_s"}
    assert (tmp_path / "model.pt").is_file()
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == sorted(FIGURES)


def _npz(path, trajectories, labels=None) -> str:
    labels = np.zeros(len(trajectories), dtype=np.int64) if labels is None else labels
    np.savez(path, trajectories=trajectories, labels=labels, task_names=np.array(["a"]))
    return str(path)


def test_bad_input_exits_2_naming_the_problem(model_file, tmp_path, capsys) -> None:
    line = np.linspace(0.0, 1.0, 100)[None, :, None] * np.ones((2, 1, 2))
    nan = line.copy()
    nan[1, 5, 0] = np.nan
    tune = ["--model", model_file, "--start", "0", "1", "--goal", "1", "0"]
    out = ["--out", str(tmp_path / "x.npz")]
    cases = [
        (["generate", "5", *tune, *out], "unknown task '5'"),
        (["generate", "1", "--model", model_file, "--start", "0", "1", "2", "--goal", "1",
          "0", *out], "start: expected shape (2,)"),
        (["finetune", "1", *tune, "--via", "4", "4", *out], "out of reach"),
        (["finetune", "1", *tune, "--via", "1", "2", "3", *out], "via_points: expected shape"),
        (["finetune", "1", *tune, *out], "expected at least one --via or --avoid"),
        (["finetune", "1", *tune, "--avoid", "0", "1", "0.1", "0.1", *out], "contains the start"),
        (["finetune", "1", *tune, "--avoid", "0.5", "0.5", "0.1", "-0.1", *out], ">= 0"),
        (["finetune", "1", *tune, "--avoid", "0.5", "0.5", "0.1", "0.1", "-1", *out], ">= 0"),
        (["finetune", "1", *tune, "--avoid", "0.5", *out], "2 k or 2 k + 1 numbers"),
        (["generate", "1", *tune, "--out", str(tmp_path / "x.txt")], "expected a .npz or .csv"),
        (["generate", "1", "--model", str(tmp_path / "none.pt"), "--start", "0", "1",
          "--goal", "1", "0", *out], "no such file"),
        (["evaluate", "--format", "npz", "--data", _npz(tmp_path / "nan.npz", nan)], "NaN"),
        (["evaluate", "--format", "npz", "--data",
          _npz(tmp_path / "empty.npz", np.zeros((0, 100, 2)))], "empty"),
        (["evaluate", "--format", "smnist"], "needs --data"),
        (["train", "--tasks", "1", "x", "--out", str(tmp_path / "m.pt")], "unknown digits ['x']"),
    ]  # fmt: skip
    for argv, message in cases:
        code, _, err = _run(capsys, *argv)
        assert code == 2, (argv, err)
        assert message in err, (argv, err)
        assert err.startswith(f"cvae-dmp {argv[0]}: ")
    for argv in (["generate", "1", *tune, "--start", "0", "nan", *out],
                 ["evaluate", "--tasks", "1", "--goals", "0", *TINY]):  # fmt: skip
        with pytest.raises(SystemExit) as exit_info:
            main(argv)
        assert exit_info.value.code == 2
