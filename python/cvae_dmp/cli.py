"""The ``cvae-dmp`` command line: train, generate, finetune, evaluate, plot, demo, robot.

Bad input (an unknown task, wrong dimensions, NaN demonstrations, an empty data set, a
via-point out of reach, a missing or broken file, an output that cannot be written, a
missing optional extra) ends with exit code 2 and one line on stderr naming the problem,
checked before any long work; ``cvae-dmp --debug ...`` shows the traceback instead. Options
are checked while parsing (counts and seeds in their range, finite numbers in every form,
``-5e-1`` included); an output that is not a regular file (a FIFO, a device, a folder) is
refused, never replaced. Ctrl-C prints one line and exits with 130, leaving no partial file.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from cvae_dmp._files import check_output, probe_folder, write_text
from cvae_dmp._options import Parser, count, number, seed
from cvae_dmp.data import Dataset
from cvae_dmp.dynamics import DMPConfig
from cvae_dmp.dynamics.config import SCALINGS
from cvae_dmp.errors import CvaeDmpError, FileError
from cvae_dmp.evaluation import BASELINES, evaluate, make_baselines, task_names, write_report
from cvae_dmp.evaluation.figures import write_figures
from cvae_dmp.evaluation.protocol import markdown
from cvae_dmp.model import CVAEDMP, Box, ModelConfig, Trajectories
from cvae_dmp.model.config import FORCE_NORMALISATIONS, INTEGER_FIELDS

__all__ = ["FORMATS", "PAPER_TASKS", "build_parser", "load_dataset", "main", "table"]

FORMATS = ("builtin", "smnist", "author", "lasa", "npz")
PAPER_TASKS = ("1", "2", "3", "7")
OUTPUT_SUFFIXES = (".npz", ".csv")
#: How to install what ``cvae-dmp robot`` needs.
ROBOT_EXTRA = "pip install 'cvae_dmp[robot]'"
#: The most random goals per task of ``evaluate`` and ``demo``.
MAX_GOALS = 100_000
#: The most trajectories of one ``generate``.
MAX_GENERATE = 100_000
#: Exceptions that bad input causes: one line on stderr and exit status 2.
USER_ERRORS = (CvaeDmpError, ValueError, KeyError, OSError, ImportError, MemoryError)


class InputError(CvaeDmpError):
    """Bad command-line input; the message names the option and the problem."""


def writable_file(path: str, option: str) -> Path:
    """Checks, before any work, that ``path`` can be written as a file (creating its folder).

    A file is created and removed next to it (:func:`cvae_dmp._files.check_output`), so a
    folder that cannot be written in is found now, also where permissions do not tell (as
    root under ``/proc``, a read-only file system).

    Parameters
    ----------
    path : str
    option : str
        The option named in the error, e.g. ``"--out"``.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        If ``path`` is a folder or another file that is not a regular file (a FIFO, a
        device: never replaced), or its folder cannot be created or written to.
    """
    out = Path(path)
    writable_folder(str(out.parent), option, what=path)
    try:
        check_output(out)
    except OSError as err:
        raise InputError(f"{option} {err}") from None
    return out


def writable_folder(path: str, option: str, what: str | None = None) -> Path:
    """Creates folder ``path`` if needed and checks that files can be created in it.

    Parameters
    ----------
    path : str
    option : str
        The option named in the error, e.g. ``"--render"``.
    what : str, optional
        The path named in the error (the file to write in the folder); ``path`` by default.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        If the folder cannot be created or written to; naming ``option`` and ``what``
        (``path`` by default).
    """
    folder = Path(path)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(
            f"{option} {what or path}: cannot create {folder} ({err.strerror or err})"
        ) from None
    try:
        probe_folder(folder)
    except FileError as err:
        raise InputError(f"{option} {what or path}: {err}") from None
    return folder


def load_dataset(data: str | None, data_format: str, tasks: Sequence[str] | None) -> Dataset:
    """The data set of ``--data`` / ``--format``, restricted to ``tasks`` when given.

    Parameters
    ----------
    data : str or None
        File or folder (not for ``"builtin"``).
    data_format : str
        One of :data:`FORMATS`.
    tasks : sequence of str or None
        Task names as the data names them (digits ``"1"``, LASA file stems).

    Returns
    -------
    Dataset

    Raises
    ------
    InputError
        Without ``--data`` for a file format, or for a missing path.
    UnknownTaskError, ValueError
        For unknown tasks or invalid data (NaN, empty, wrong shapes).
    """
    if data_format == "builtin":
        return Dataset.builtin(digits=tuple(tasks) if tasks else PAPER_TASKS)
    if data is None:
        raise InputError(f"--format {data_format} needs --data PATH")
    if not Path(data).exists():
        raise InputError(f"--data {data}: no such file or folder")
    if data_format == "smnist":
        dataset = Dataset.from_smnist(data, digits=tuple(tasks) if tasks else None)
    elif data_format == "author":
        dataset = Dataset.from_author_digits(data, digits=tuple(tasks) if tasks else PAPER_TASKS)
    elif data_format == "lasa":
        dataset = Dataset.from_lasa(data)
    else:
        dataset = Dataset.from_npz(data)
    return dataset.subset(tasks) if tasks else dataset


def table(report: dict[str, Any]) -> dict[str, Any]:
    """A report of :func:`cvae_dmp.evaluation.evaluate` in the CLI's JSON layout.

    Parameters
    ----------
    report : dict

    Returns
    -------
    dict
        ``{"train_s", "tasks": {task: metrics}, "baselines": {name: {task: metrics}},
        "baseline_train_s": {name: s}}``.
    """
    return {
        "train_s": report.get("train", {}).get("train_s"),
        "tasks": {task: report[task] for task in task_names(report)},
        "baselines": report.get("baselines", {}),
        "baseline_train_s": report.get("baseline_train_s", {}),
    }


def _config(args: argparse.Namespace) -> ModelConfig:
    """The default ModelConfig with the ``--epochs`` ... options that were given."""
    changes = {
        name: getattr(args, name)
        for name in (
            "epochs",
            "batch_size",
            "max_steps",
            "augment_per_demo",
            "finetune_steps",
            "normalise_force",
        )
        if getattr(args, name) is not None
    }
    return replace(ModelConfig(), seed=args.seed, context=tuple(args.context), **changes)


def _context(args: argparse.Namespace) -> dict[str, list[float]] | None:
    """The ``--context`` values of generate / finetune, or None."""
    return None if not args.context else dict(args.context)


def _load_model(path: str) -> CVAEDMP:
    if not Path(path).exists():
        raise InputError(f"--model {path}: no such file")
    return CVAEDMP.load(path)


def _output(path: str) -> Path:
    if Path(path).suffix not in OUTPUT_SUFFIXES:
        raise InputError(f"--out {path}: expected a .npz or .csv file")
    return writable_file(path, "--out")


def _write_trajectories(positions: np.ndarray, tasks: Sequence[str], out: Path) -> None:
    """Trajectories in the npz / csv layout of :class:`Dataset` (readable by ``--format``)."""
    names = tuple(dict.fromkeys(tasks))
    labels = np.array([names.index(t) for t in tasks], dtype=np.int64)
    dataset = Dataset(positions, labels, names)
    if out.suffix == ".npz":
        dataset.to_npz(out)
    else:
        dataset.to_csv(out)


def _baselines(args: argparse.Namespace, model: CVAEDMP, config: ModelConfig) -> list:
    names = () if "none" in args.baselines else tuple(args.baselines)
    baselines, notes = make_baselines(names, config, model.dmp)
    for note in notes:
        print(f"cvae-dmp: {note}", file=sys.stderr)
    return baselines


# ----------------------------------------------------------------------- commands


def _train(args: argparse.Namespace) -> None:
    writable_file(args.out, "--out")
    if args.resume is not None:
        _add_tasks(args)
        return
    config = _config(args)
    dataset = load_dataset(args.data, args.format, args.tasks)
    dmp = None
    if args.scaling is not None:
        dmp = DMPConfig(n_dims=dataset.n_dims, n_steps=dataset.n_steps, scaling=args.scaling)
    begin = time.perf_counter()
    model = CVAEDMP(config, dmp).fit(dataset, progress=False)
    model.save(args.out)
    print(
        f"trained on {len(dataset)} demonstrations of {dataset.task_names} in "
        f"{time.perf_counter() - begin:.2f} s; saved {args.out}"
    )


#: The training options that ``train --resume`` takes; the rest are the model's.
BUDGET_OPTIONS = ("epochs", "batch_size", "max_steps", "augment_per_demo")


def _add_tasks(args: argparse.Namespace) -> None:
    """``train --resume``: the data's tasks added to a trained model (CVAEDMP.add_tasks)."""
    fixed = [
        option
        for option, value in (
            ("--scaling", args.scaling),
            ("--context", args.context),
            ("--normalise-force", args.normalise_force),
            ("--finetune-steps", args.finetune_steps),
        )
        if value
    ]
    if fixed:
        raise InputError(f"{', '.join(fixed)}: set by the --resume model; leave them out")
    model = _load_model(args.resume)
    dataset = load_dataset(args.data, args.format, args.tasks)
    changes = {name: getattr(args, name) for name in BUDGET_OPTIONS if getattr(args, name)}
    begin = time.perf_counter()
    model = model.with_config(**changes).add_tasks(dataset, progress=False)
    model.save(args.out)
    print(
        f"added {dataset.task_names} ({len(dataset)} demonstrations) to {args.resume} in "
        f"{time.perf_counter() - begin:.2f} s: {len(model.task_names)} tasks; saved {args.out}"
    )


def _generate(args: argparse.Namespace) -> None:
    out = _output(args.out)
    model = _load_model(args.model)
    result = model.generate(
        args.task, args.start, args.goal, n=args.n, sample=not args.mean, context=_context(args)
    )
    _write_trajectories(result.positions, result.tasks, out)
    print(f"wrote {len(result)} trajectories of task {args.task} to {out}")


def _box(values: Sequence[float]) -> Box:
    """The box of one ``--avoid``: its centre, its half extents, then optionally a margin."""
    if len(values) < 2:
        raise ValueError(
            f"--avoid {' '.join(map(str, values))}: expected a centre and half extents of one "
            "length k, then optionally a margin (2 k or 2 k + 1 numbers)"
        )
    k = len(values) // 2
    return Box(
        tuple(values[:k]), tuple(values[k : 2 * k]), values[2 * k] if len(values) % 2 else 0.0
    )


def _finetune(args: argparse.Namespace) -> None:
    out = _output(args.out)
    if not args.via and not args.avoid:
        raise ValueError("expected at least one --via or --avoid")
    avoid = [_box(values) for values in args.avoid or ()]
    model = _load_model(args.model)
    source = None if args.task == "auto" else args.task
    result = model.finetune(
        source,
        args.start,
        args.goal,
        via_points=args.via or (),
        context=_context(args),
        avoid=avoid,
    )
    tuned: Trajectories = result.trajectories
    _write_trajectories(tuned.positions, tuned.tasks, out)
    reached = []
    if args.via:
        reached.append(
            "via-point distances " + ", ".join(f"{d:.2g}" for d in result.via_distance[0])
        )
    if avoid:
        reached.append("box depths " + ", ".join(f"{d:.2g}" for d in result.penetration[0]))
    end = float(np.linalg.norm(tuned.positions[0, -1] - tuned.goal[0]))
    state = "converged" if result.converged[0] else "NOT converged"
    print(
        f"task {tuned.tasks[0]}: {', '.join(reached)}, end error {end:.2g}, "
        f"loss {result.loss[0]:.3g}, {state}; wrote {out}"
    )


def _evaluate(args: argparse.Namespace) -> None:
    for option, path in (("--json", args.json), ("--markdown", args.markdown)):
        if path:
            writable_file(path, option)
    config = _config(args)
    dataset = load_dataset(args.data, args.format, args.tasks)
    model = _load_model(args.model) if args.model else CVAEDMP(config)
    report = evaluate(
        model,
        dataset,
        n_goals=args.goals,
        seed=args.seed,
        baselines=_baselines(args, model, model.config if args.model else config),
    )
    text = json.dumps(table(report), indent=2)
    if args.json:
        write_text(args.json, text + "\n")
    if args.markdown:
        write_text(args.markdown, markdown(report))
    print(text)


def _plot(args: argparse.Namespace) -> None:
    writable_folder(args.out, "--out")
    model = _load_model(args.model)
    dataset = load_dataset(args.data, args.format, args.tasks or model.task_names)
    for path in write_figures(model, dataset, args.out, seed=args.seed):
        print(f"wrote {path}")


def _demo(args: argparse.Namespace) -> None:
    out = writable_folder(args.out, "--out")
    config = _config(args)
    dataset = Dataset.builtin(digits=PAPER_TASKS, seed=args.seed)
    model = CVAEDMP(config)
    report = evaluate(
        model,
        dataset,
        n_goals=args.goals,
        seed=args.seed,
        progress=True,
        baselines=_baselines(args, model, config),
    )
    model.save(out / "model.pt")
    json_path, md_path = write_report(report, out / "report")
    figures = write_figures(model, dataset, out / "figures", seed=args.seed)
    print(md_path.read_text())
    print(
        f"wrote {json_path}, {md_path}, {out / 'model.pt'} and {len(figures)} figures in "
        f"{out / 'figures'}"
    )


#: The subcommands of :mod:`cvae_dmp.robot.cli`, parsed there when they run.
ROBOT_COMMANDS = ("robot", "demos")


def _robot(args: argparse.Namespace) -> None:
    """Runs ``cvae-dmp robot`` or ``demos`` of :mod:`cvae_dmp.robot.cli`, imported only here."""
    try:
        from cvae_dmp.robot import cli as robot_cli
    except ModuleNotFoundError as err:
        if (err.name or "").startswith("cvae_dmp"):
            raise
        raise InputError(
            f"needs the robot extra (the module {err.name!r} is not installed): {ROBOT_EXTRA}"
        ) from None
    parser = Parser(prog="cvae-dmp")
    commands = parser.add_subparsers(dest="command", required=True)
    robot_cli.add_parser(commands)
    robot_cli.add_demos_parser(commands)
    robot_args = parser.parse_args([args.command, *args.arguments])
    if getattr(robot_args, "json", None):
        writable_file(robot_args.json, "--json")
    if getattr(robot_args, "render", None):
        writable_folder(robot_args.render, "--render")
    if args.command == "demos":
        writable_file(robot_args.out, "--out")
    robot_args.run(robot_args)


# ------------------------------------------------------------------------ parsers


def _context_entry(text: str) -> tuple[str, list[float]]:
    """``name=v1,v2,...`` as the name and its finite values."""
    name, equals, values = text.partition("=")
    if not name or not equals:
        raise argparse.ArgumentTypeError(f"expected ENTRY=V[,V...], got {text!r}")
    return name, [number(value) for value in values.split(",")]


def _data_arguments(sub: argparse.ArgumentParser) -> None:
    sub.add_argument("--data", help="file or folder of the data set (not for builtin)")
    sub.add_argument("--format", choices=FORMATS, default="builtin")
    sub.add_argument("--tasks", nargs="+", help="task names, e.g. 1 2 3 7 or CShape")


def _model_arguments(sub: argparse.ArgumentParser) -> None:
    """Training options (ModelConfig defaults when not given) and the seed."""
    for option, help_text in (
        ("--epochs", "training epochs"),
        ("--batch-size", "minibatch size"),
        ("--max-steps", "at most this many Adam steps of training"),
        ("--augment-per-demo", "augmented samples per demonstration"),
        ("--finetune-steps", "Adam steps of a via-point fine-tune"),
    ):
        low, high = INTEGER_FIELDS[option[2:].replace("-", "_")]
        sub.add_argument(option, type=count(low, high), help=f"{help_text} ({low} to {high})")
    sub.add_argument(
        "--context",
        nargs="+",
        default=[],
        metavar="ENTRY",
        help="condition on these context entries of the data (.npz) besides the task",
    )
    sub.add_argument(
        "--normalise-force",
        choices=FORCE_NORMALISATIONS,
        help="standardise the forces over all tasks (global, the default) or per task "
        "(task: robot strokes of many tasks)",
    )
    sub.add_argument("--seed", type=seed, default=0)


def _baseline_arguments(sub: argparse.ArgumentParser) -> None:
    sub.add_argument(
        "--baselines",
        nargs="+",
        choices=(*BASELINES, "none"),
        default=list(BASELINES),
        help="baselines run on the same goals (default: all; none: no baselines)",
    )


def _start_goal_arguments(sub: argparse.ArgumentParser) -> None:
    sub.add_argument("--model", required=True, help="a model saved by train")
    sub.add_argument("--start", type=number, nargs="+", required=True, help="start point")
    sub.add_argument("--goal", type=number, nargs="+", required=True, help="goal point")
    sub.add_argument("--out", required=True, help="trajectories to write (.npz or .csv)")
    sub.add_argument(
        "--context",
        type=_context_entry,
        action="append",
        metavar="ENTRY=V[,V...]",
        help="for a model trained with --context: the value of one of its entries (repeat)",
    )


def add_train(commands: argparse._SubParsersAction) -> None:
    """Register ``train``."""
    sub = commands.add_parser("train", help="train a model and save it")
    _data_arguments(sub)
    _model_arguments(sub)
    sub.add_argument(
        "--scaling",
        choices=SCALINGS,
        help="frame of the forcing term (default: similarity; robot strokes: upright)",
    )
    sub.add_argument(
        "--resume",
        metavar="MODEL",
        help="add the data's tasks to this trained model (only their task columns are "
        "trained; the model's tasks are kept as they were) instead of training anew",
    )
    sub.add_argument("--out", required=True, help="model file to write")
    sub.set_defaults(run=_train)


def add_generate(commands: argparse._SubParsersAction) -> None:
    """Register ``generate``."""
    sub = commands.add_parser("generate", help="trajectories of a task for a start and goal")
    sub.add_argument("task", help="a task of the model")
    _start_goal_arguments(sub)
    sub.add_argument("-n", type=count(1, MAX_GENERATE), default=1, help="number of trajectories")
    sub.add_argument("--mean", action="store_true", help="the mean latent instead of samples")
    sub.set_defaults(run=_generate)


def add_finetune(commands: argparse._SubParsersAction) -> None:
    """Register ``finetune``."""
    sub = commands.add_parser(
        "finetune", help="bend a task's trajectory through via-points and around boxes"
    )
    sub.add_argument("task", help="a task of the model, or auto (the task that fits best)")
    _start_goal_arguments(sub)
    sub.add_argument(
        "--via", type=number, nargs="+", action="append", help="a via-point (repeat for several)"
    )
    sub.add_argument(
        "--avoid",
        type=number,
        nargs="+",
        action="append",
        metavar="V",
        help="a box to keep out of: its centre, its half extents, then optionally a clearance "
        "margin (--avoid 0.5 0.5 0.1 0.1 0.02; repeat for several)",
    )
    sub.set_defaults(run=_finetune)


def add_evaluate(commands: argparse._SubParsersAction) -> None:
    """Register ``evaluate``."""
    sub = commands.add_parser("evaluate", help="the paper's protocol and baselines, as JSON")
    _data_arguments(sub)
    _model_arguments(sub)
    _baseline_arguments(sub)
    sub.add_argument("--model", help="a saved model (else one is trained here)")
    sub.add_argument("--json", help="where to write the table (JSON)")
    sub.add_argument("--markdown", help="where to write the table (Markdown)")
    sub.add_argument("--goals", type=count(1, MAX_GOALS), default=50, help="random goals per task")
    sub.set_defaults(run=_evaluate)


def add_plot(commands: argparse._SubParsersAction) -> None:
    """Register ``plot``."""
    sub = commands.add_parser("plot", help="the paper's figures of a saved model (PNG)")
    sub.add_argument("--model", required=True, help="a model saved by train")
    sub.add_argument("--out", required=True, help="folder for the figures")
    _data_arguments(sub)
    sub.add_argument("--seed", type=seed, default=0)
    sub.set_defaults(run=_plot)


def add_robot(commands: argparse._SubParsersAction) -> None:
    """Register ``robot`` and ``demos``; their options are parsed by :mod:`cvae_dmp.robot.cli`
    when they run, so that the robot extra (gymnasium, PyBullet) is imported by them only."""
    helps = {
        "robot": "run seeded reach / push / pick-and-place episodes with the generic executor",
        "demos": "record scripted expert demonstrations, cut into strokes, into an npz data set",
    }
    for name, text in helps.items():
        sub = commands.add_parser(
            name,
            help=f"{text} (needs the robot extra: {ROBOT_EXTRA}; 'cvae-dmp {name} --help' "
            "for its options)",
            add_help=False,
        )
        sub.set_defaults(run=_robot)


def add_demo(commands: argparse._SubParsersAction) -> None:
    """Register ``demo``."""
    sub = commands.add_parser(
        "demo", help="train on the built-in digits, evaluate, write the report and figures"
    )
    sub.add_argument("--out", default="results/demo", help="folder for report and figures")
    sub.add_argument("--goals", type=count(1, MAX_GOALS), default=50, help="random goals per task")
    _model_arguments(sub)
    _baseline_arguments(sub)
    sub.set_defaults(run=_demo)


#: The functions that register the subcommands, in help order; each takes the
#: ``add_subparsers`` object (the one place to register more, e.g. the robot's).
COMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (
    add_train,
    add_generate,
    add_finetune,
    add_evaluate,
    add_plot,
    add_demo,
    add_robot,
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cvae-dmp``, with the subcommands of :data:`COMMANDS`."""
    parser = Parser(
        prog="cvae-dmp", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of an error (before the command)"
    )
    commands = parser.add_subparsers(dest="command", required=True)
    for register in COMMANDS:
        register(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``cvae-dmp``.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        0 on success, 2 for bad input (one line on stderr), 1 for an internal error (one
        line; ``--debug`` shows its traceback), 130 when interrupted (Ctrl-C: one line,
        ``interrupted``; no partial output is left). Malformed options exit through
        argparse (also with 2).
    """
    command = "cvae-dmp"
    try:
        parser = build_parser()
        args, extra = parser.parse_known_args(argv)
        command = f"cvae-dmp {args.command}"
        if args.command in ROBOT_COMMANDS:
            args.arguments = extra
        elif extra:
            parser.error(f"unrecognized arguments: {' '.join(extra)}")
        return _run(args)
    except KeyboardInterrupt:
        print(f"{command}: interrupted", file=sys.stderr)
        return 130


def _run(args: argparse.Namespace) -> int:
    """Runs a parsed command: its exit status, with one line on stderr for an error."""
    try:
        args.run(args)
    except USER_ERRORS as err:
        if args.debug:
            raise
        message = str(err).strip().splitlines() or [type(err).__name__]
        print(f"cvae-dmp {args.command}: {message[0]}", file=sys.stderr)
        return 2
    except Exception as err:
        if args.debug:
            raise
        print(
            f"cvae-dmp {args.command}: internal error {type(err).__name__}: {err} "
            f"(run with --debug for the traceback)",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
