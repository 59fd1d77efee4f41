"""The robot subcommands: ``cvae-dmp robot`` (seeded episodes with the CVAE-DMP planner)
and ``cvae-dmp demos`` (expert demonstrations recorded into an npz data set)."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

from cvae_dmp.model import CVAEDMP
from cvae_dmp.robot.runner import ENVS, run_episodes, train_model

__all__ = ["add_demos_parser", "add_parser", "run", "run_demos"]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``robot`` on the ``cvae-dmp`` subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``ArgumentParser.add_subparsers()``; the ``robot`` parser's ``run`` default
        runs the command (as for the other ``cvae-dmp`` subcommands).
    """
    parser = subparsers.add_parser(
        "robot",
        help="run seeded reach / push / pick-and-place episodes in PyBullet",
        description="Drive a simulated Panda with CVAE-DMP trajectories and measure success.",
    )
    parser.add_argument("--env", choices=sorted(ENVS), required=True)
    parser.add_argument("--episodes", type=int, default=20, help="number of episodes")
    parser.add_argument("--seed", type=int, default=0, help="seed of episode 0")
    parser.add_argument("--model", help="a saved CVAEDMP (default: train one on digits 1 2 3 7)")
    parser.add_argument(
        "--model-seed", type=int, help="seed of the trained model (default: --seed)"
    )
    parser.add_argument("--shape", help="model task of the push stroke ('auto': best fit)")
    parser.add_argument("--json", help="write the metrics there")
    parser.add_argument("--render", metavar="DIR", help="write PNG frames and summary.png there")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> dict:
    """Run the episodes of parsed ``robot`` arguments, print and write the summary.

    Returns
    -------
    dict
        The metrics of :func:`cvae_dmp.robot.runner.run_episodes`.
    """
    if args.model:
        model = CVAEDMP.load(args.model)
    else:
        model_seed = args.seed if args.model_seed is None else args.model_seed
        model = train_model(model_seed, progress=True)
    shapes = {"push": args.shape} if args.shape else None
    result = run_episodes(
        args.env,
        args.episodes,
        seed=args.seed,
        model=model,
        render_dir=args.render,
        shapes=shapes,
        progress=True,
    )
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    summary = {key: result[key] for key in ("env", "success_rate", "mean_steps", "final_error")}
    print(json.dumps({**summary, "episodes": len(result["episodes"])}))
    return result


def add_demos_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``demos`` on the ``cvae-dmp`` subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``ArgumentParser.add_subparsers()``; the parser's ``run`` default is
        :func:`run_demos`.
    """
    from cvae_dmp.robot.adapters import ENV_NAMES
    from cvae_dmp.robot.demos import DEFAULT_PER_TASK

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
        help=f"environment (repeat for several): {', '.join(ENV_NAMES)}",
    )
    parser.add_argument(
        "--per-task",
        type=int,
        default=DEFAULT_PER_TASK,
        help="successful demonstrations per environment",
    )
    parser.add_argument("--seed", type=int, default=5000, help="seed of the first episode")
    parser.add_argument("--steps", type=int, default=100, help="samples per demonstration")
    parser.add_argument("--out", required=True, help="the .npz file to write")
    parser.set_defaults(run=run_demos)


def run_demos(args: argparse.Namespace) -> None:
    """Record the demonstrations of parsed ``demos`` arguments and write them.

    Raises
    ------
    ValueError
        For an unknown env name, two envs of one task, an ``--out`` without ``.npz`` or
        when no episode succeeds (nothing is written).
    """
    from cvae_dmp.robot.adapters import resolve
    from cvae_dmp.robot.demos import record_many

    for name in args.env:
        resolve(name)
    out = Path(args.out)
    if out.suffix != ".npz":
        raise ValueError(f"--out {args.out}: expected a .npz file")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        dataset = record_many(args.env, args.per_task, args.seed, args.steps, progress=True)
    for warning in caught:
        print(f"cvae-dmp demos: {warning.message}", file=sys.stderr)
    out.parent.mkdir(parents=True, exist_ok=True)
    dataset.to_npz(out)
    counts = ", ".join(
        f"{name} {int((dataset.labels == k).sum())}" for k, name in enumerate(dataset.task_names)
    )
    print(f"recorded {len(dataset)} demonstrations ({counts}) to {out}")
