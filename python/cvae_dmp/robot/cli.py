"""The ``cvae-dmp robot`` subcommand: seeded robot episodes with the CVAE-DMP planner."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cvae_dmp.model import CVAEDMP
from cvae_dmp.robot.runner import ENVS, run_episodes, train_model

__all__ = ["add_parser", "run"]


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
