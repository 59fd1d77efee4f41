"""The robot subcommands: ``cvae-dmp robot`` (seeded episodes with the generic executor, by
method) and ``cvae-dmp demos`` (expert demonstrations recorded and cut into strokes, an npz
data set for ``cvae-dmp train``). Their imports load gymnasium and pybullet only when run."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

from cvae_dmp._options import count, seed

__all__ = ["add_demos_parser", "add_parser", "run", "run_demos"]

#: Caps of the counts (far beyond any run that ends within hours).
MAX_EPISODES = 10_000
MAX_WORKERS = 1024
MAX_PER_TASK = 10_000
MAX_SAMPLES = 10_000


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``robot`` on the ``cvae-dmp`` subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``ArgumentParser.add_subparsers()``; the ``robot`` parser's ``run`` default
        runs the command (as for the other ``cvae-dmp`` subcommands).
    """
    from cvae_dmp.robot.adapters import DIFFICULTY, ENV_NAMES, FEW_SHOT, GROUPS
    from cvae_dmp.robot.adapters.metaworld import VARIATIONS
    from cvae_dmp.robot.runner import (
        ALL_METHODS,
        HANDWRITING_METHODS,
        OBSTACLE_METHODS,
        TURNING_METHODS,
    )

    parser = subparsers.add_parser(
        "robot",
        help="run seeded robot episodes (ours, panda-gym, Meta-World) with the generic executor",
        description="Drive a simulated arm with the strokes of a CVAE-DMP learned from "
        "recorded demonstrations (or an ablation, or the expert) and measure success. "
        "Without --model, the demonstrations are recorded and the model trained first, on "
        "seeds the evaluation never uses. A group (mt10) runs each of its tasks and reports "
        "the mean over them.",
    )
    parser.add_argument(
        "--env",
        required=True,
        metavar="ENV",
        help=f"an environment or a group: {', '.join((*GROUPS, *FEW_SHOT, *ENV_NAMES))} "
        "(ml45, ml10: the held-out tasks learned from --shots demonstrations each)",
    )
    parser.add_argument(
        "--shots",
        type=count(1, VARIATIONS),
        help="with --env ml45 or ml10: demonstrations of each held-out task added to the "
        "model of the train tasks (--model, or trained here)",
    )
    parser.add_argument(
        "--tasks",
        nargs="+",
        metavar="TASK",
        help="with a group --env: only these of its tasks (e.g. push-v3 peg-insert-side-v3); "
        "with ml45 or ml10: train tasks evaluated beside the held-out ones",
    )
    parser.add_argument(
        "--group",
        metavar="GROUP",
        help=f"with --env mt50: only the tasks of this difficulty group ({', '.join(DIFFICULTY)})",
    )
    parser.add_argument(
        "--workers",
        type=count(1, MAX_WORKERS),
        help="worker processes that play the episodes (default: the number of cores); the "
        "results do not depend on it",
    )
    parser.add_argument(
        "--method",
        nargs="+",
        default=["model"],
        choices=(*ALL_METHODS, *OBSTACLE_METHODS, *TURNING_METHODS, *HANDWRITING_METHODS, "all"),
        help="what makes the strokes (several, or all: side by side on the same seeds; in an "
        "obstacle scene also model-unaware and straight-line-via; where the hand turns also "
        "model-fixed-heading); on reach and push, handwriting and handwriting-auto: the "
        "paper's experiment, a model of handwritten digits (--model, or trained here on the "
        "built-in digits) with the paper's digit or the one chosen per scene",
    )
    parser.add_argument(
        "--episodes",
        type=count(1, MAX_EPISODES),
        default=20,
        help="number of episodes (per task for a group)",
    )
    parser.add_argument("--seed", type=seed, default=0, help="seed of episode 0")
    parser.add_argument(
        "--model",
        help="a CVAEDMP trained on `cvae-dmp demos` output (for the handwriting methods, on "
        "handwriting: `cvae-dmp demo`'s model.pt)",
    )
    parser.add_argument(
        "--model-seed", type=seed, default=0, help="seed of the model trained without --model"
    )
    parser.add_argument(
        "--context",
        nargs="+",
        default=[],
        metavar="ENTRY",
        help="without --model: also condition the model on these scene entries at reset "
        "(object, goal), beyond the paper's task condition",
    )
    parser.add_argument("--json", help="write the metrics there")
    parser.add_argument(
        "--render",
        metavar="DIR",
        help="write paths.png (executed paths per method) and <method>.gif (camera frames of "
        "the first method's first episode) there; in <task>/ for a group",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> dict:
    """Run the episodes of parsed ``robot`` arguments, print and write the summary.

    Returns
    -------
    dict
        The metrics of :func:`cvae_dmp.robot.runner.run_episodes` (of
        :func:`~cvae_dmp.robot.runner.run_group` for a group) for one method, else
        ``{"env", "methods": {method: metrics}}``.

    Raises
    ------
    ValueError
        For an unknown ``--env``, ``--tasks`` without a group ``--env``, ``--group`` without
        ``--env mt50``, ``--workers`` below 1, ``--context`` with ``--model``, and as the
        runner's functions; before any long work.
    """
    from cvae_dmp._files import write_atomically
    from cvae_dmp.model import CVAEDMP
    from cvae_dmp.robot.adapters import DIFFICULTY, FEW_SHOT, GROUPS, expand
    from cvae_dmp.robot.few_shot import run_few_shot
    from cvae_dmp.robot.runner import ALL_METHODS, methods_of, run_group, run_methods

    few_shot = args.env in FEW_SHOT
    if few_shot and args.shots is None:
        raise ValueError(f"--env {args.env}: give --shots, the demonstrations per held-out task")
    if args.shots is not None and not few_shot:
        raise ValueError(f"--shots: only with --env {' or '.join(FEW_SHOT)}")
    if not few_shot:
        expand(args.env)
    group = args.env in GROUPS or few_shot
    every = ALL_METHODS if group else methods_of(args.env)
    methods = list(every) if "all" in args.method else list(dict.fromkeys(args.method))
    if args.tasks and not group:
        raise ValueError(f"--tasks: only with a group --env ({', '.join((*GROUPS, *FEW_SHOT))})")
    if args.group and args.env != "mt50":
        raise ValueError(f"--group: only with --env mt50, got --env {args.env}")
    if args.group and args.group not in DIFFICULTY:
        raise ValueError(f"--group: expected one of {list(DIFFICULTY)}, got {args.group!r}")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers: expected at least 1, got {args.workers}")
    if args.context and args.model:
        raise ValueError("--context: only for the model trained here (without --model)")
    unused = [option for option in ("context", "render") if few_shot and getattr(args, option)]
    if unused:
        raise ValueError(f"--{unused[0]}: not with --env {args.env}")
    model = CVAEDMP.load(args.model) if args.model else None
    options = {
        "progress": True,
        "model_seed": args.model_seed,
        "context": args.context,
        "workers": args.workers,
    }
    if few_shot:
        results = run_few_shot(
            args.env,
            methods,
            args.shots,
            args.episodes,
            args.seed,
            model,
            args.tasks,
            progress=True,
            model_seed=args.model_seed,
            workers=args.workers,
        )
    elif group:
        results = run_group(
            args.env,
            methods,
            args.episodes,
            args.seed,
            model,
            args.tasks,
            args.render,
            difficulty=args.group,
            **options,
        )
    else:
        results = run_methods(
            args.env, methods, args.episodes, args.seed, model, args.render, **options
        )
    result = results[methods[0]] if len(methods) == 1 else {"env": args.env, "methods": results}
    if args.json:
        text = json.dumps(result, indent=2) + "\n"
        write_atomically(args.json, lambda stream: stream.write(text.encode()))
    for method, metrics in results.items():
        summary = {key: metrics[key] for key in ("success_rate", "mean_steps")}
        if group:
            summary["tasks"] = {t: r["success_rate"] for t, r in metrics["tasks"].items()}
            summary["groups"] = {g: r["success_rate"] for g, r in metrics["groups"].items()}
        else:
            summary["final_error"] = metrics["final_error"]
            if metrics["collisions"]:
                summary["collisions"] = metrics["collisions"]
        if few_shot:
            summary["shots"] = args.shots
        print(json.dumps({"env": args.env, "method": method, **summary, "episodes": args.episodes}))
    return result


def add_demos_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``demos`` on the ``cvae-dmp`` subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``ArgumentParser.add_subparsers()``; the parser's ``run`` default is
        :func:`run_demos`.
    """
    from cvae_dmp.robot.adapters import ENV_NAMES, GROUPS
    from cvae_dmp.robot.demos import DEFAULT_PER_TASK, LINGER

    parser = subparsers.add_parser(
        "demos",
        help="record scripted expert demonstrations (x, y, z, grip) into an npz data set",
        description="Run the scripted teacher on seeded episodes and save the successful "
        "ones, resampled, with their context (object, goal, steps); readable by "
        "`cvae-dmp train --format npz`.",
    )
    parser.add_argument(
        "--env",
        action="append",
        required=True,
        help=f"environment (repeat for several): {', '.join((*ENV_NAMES, *GROUPS))}",
    )
    parser.add_argument(
        "--per-task",
        type=count(1, MAX_PER_TASK),
        default=DEFAULT_PER_TASK,
        help="successful demonstrations per environment",
    )
    parser.add_argument(
        "--seed",
        type=seed,
        default=100_000,
        help="seed of the first episode (evaluated seeds lie below 100000)",
    )
    parser.add_argument(
        "--steps", type=count(2, MAX_SAMPLES), default=100, help="samples per demonstration"
    )
    parser.add_argument(
        "--linger",
        type=count(0, MAX_SAMPLES),
        default=LINGER,
        help="ticks recorded after an episode's first success",
    )
    parser.add_argument("--out", required=True, help="the .npz file to write")
    parser.set_defaults(run=run_demos)


def run_demos(args: argparse.Namespace) -> None:
    """Record the demonstrations of parsed ``demos`` arguments, find their outlines, and write
    their strokes; print the outline of each task.

    Raises
    ------
    ValueError
        For an unknown env or group name, two envs of one task, an ``--out`` without ``.npz``, a
        negative ``--linger`` or when no episode succeeds (nothing is written).
    """
    from cvae_dmp.robot.adapters import expand
    from cvae_dmp.robot.demos import record_many
    from cvae_dmp.robot.outline import infer_specs
    from cvae_dmp.robot.skills import split_strokes

    names = [name for group in args.env for name in expand(group)]
    out = Path(args.out)
    if out.suffix != ".npz":
        raise ValueError(f"--out {args.out}: expected a .npz file")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        demos = record_many(
            names, args.per_task, args.seed, args.steps, progress=True, linger=args.linger
        )
        specs = infer_specs(demos)
        dataset = split_strokes(demos, specs)
    for warning in caught:
        print(f"cvae-dmp demos: {warning.message}", file=sys.stderr)
    out.parent.mkdir(parents=True, exist_ok=True)
    dataset.to_npz(out)
    counts = ", ".join(
        f"{name} {int((dataset.labels == k).sum())}" for k, name in enumerate(dataset.task_names)
    )
    print(f"recorded {len(demos)} demonstrations, {len(dataset)} strokes ({counts}) to {out}")
    print("outlines found in them:")
    for task, spec in specs.items():
        print(f"  {task}: {spec.describe()}")
