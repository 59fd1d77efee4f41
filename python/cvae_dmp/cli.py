"""The ``cvae-dmp`` command line: train, evaluate, and the demo (the main job)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cvae_dmp.data import Dataset
from cvae_dmp.evaluation import evaluate, write_report
from cvae_dmp.model import CVAEDMP

FORMATS = ("builtin", "smnist", "author", "lasa", "npz")
PAPER_TASKS = ("1", "2", "3", "7")


def load_dataset(data: str | None, data_format: str, tasks: Sequence[str] | None) -> Dataset:
    """The data set of ``--data`` / ``--format``, restricted to ``tasks`` when given."""
    if data_format != "builtin" and data is None:
        raise SystemExit(f"cvae-dmp: --format {data_format} needs --data PATH")
    if data_format == "builtin":
        dataset = Dataset.builtin(digits=tuple(tasks) if tasks else PAPER_TASKS)
    elif data_format == "smnist":
        dataset = Dataset.from_smnist(data, digits=tuple(tasks) if tasks else None)
    elif data_format == "author":
        dataset = Dataset.from_author_digits(data, digits=tuple(tasks) if tasks else PAPER_TASKS)
    elif data_format == "lasa":
        dataset = Dataset.from_lasa(data)
    else:
        dataset = Dataset.from_npz(data)
    return dataset.subset(tasks) if tasks else dataset


def table(report: dict[str, dict[str, float]]) -> dict[str, Any]:
    """The report of :func:`cvae_dmp.evaluation.evaluate` in the CLI's JSON layout."""
    out: dict[str, Any] = {"train_s": report.get("train", {}).get("train_s")}
    out["tasks"] = {task: values for task, values in report.items() if task != "train"}
    return out


def _train(args: argparse.Namespace) -> None:
    dataset = load_dataset(args.data, args.format, args.tasks)
    begin = time.perf_counter()
    model = CVAEDMP().fit(dataset)
    model.save(args.out)
    print(
        f"trained on {len(dataset)} demonstrations of {dataset.task_names} in "
        f"{time.perf_counter() - begin:.2f} s; saved {args.out}"
    )


def _evaluate(args: argparse.Namespace) -> None:
    dataset = load_dataset(args.data, args.format, args.tasks)
    model = CVAEDMP.load(args.model) if args.model else CVAEDMP()
    report = evaluate(model, dataset, n_goals=args.goals, seed=args.seed, progress=True)
    result = table(report)
    text = json.dumps(result, indent=2)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(text + "\n")
    print(text)


def _demo(args: argparse.Namespace) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    dataset = Dataset.builtin(digits=PAPER_TASKS, seed=args.seed)
    model = CVAEDMP()
    report = evaluate(model, dataset, n_goals=args.goals, seed=args.seed, progress=True)
    model.save(out / "model.pt")
    json_path, md_path = write_report(report, out / "report")
    print(md_path.read_text())
    print(f"wrote {json_path}, {md_path} and {out / 'model.pt'}")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cvae-dmp``."""
    parser = argparse.ArgumentParser(prog="cvae-dmp", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    def data_arguments(sub: argparse.ArgumentParser) -> None:
        sub.add_argument("--data", help="file or folder of the data set (not for builtin)")
        sub.add_argument("--format", choices=FORMATS, default="builtin")
        sub.add_argument("--tasks", nargs="+", help="task names, e.g. 1 2 3 7 or CShape")

    train = commands.add_parser("train", help="train a model and save it")
    data_arguments(train)
    train.add_argument("--out", required=True, help="model file to write")
    train.set_defaults(run=_train)

    evaluation = commands.add_parser("evaluate", help="the paper's protocol, as JSON")
    data_arguments(evaluation)
    evaluation.add_argument("--model", help="a saved model (else one is trained here)")
    evaluation.add_argument("--json", help="where to write the table")
    evaluation.add_argument("--goals", type=int, default=50, help="random goals per task")
    evaluation.add_argument("--seed", type=int, default=0)
    evaluation.set_defaults(run=_evaluate)

    demo = commands.add_parser("demo", help="train on the built-in digits, evaluate, report")
    demo.add_argument("--out", default="results/demo", help="folder for the report")
    demo.add_argument("--goals", type=int, default=50)
    demo.add_argument("--seed", type=int, default=0)
    demo.set_defaults(run=_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``cvae-dmp``."""
    args = build_parser().parse_args(argv)
    try:
        args.run(args)
    except (ValueError, KeyError, OSError) as err:
        print(f"cvae-dmp {args.command}: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
