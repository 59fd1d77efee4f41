"""The push over model seeds: held-out success per model seed, with and without the drift
and the arm's speed limit.

For each ``--model-seeds`` it trains the env's family model (as ``cvae-dmp robot
--model-seed S`` does) and runs ``--episodes`` pushes from ``--seed`` with the executor as it
is, with ``Executor.drift = 0`` and with the workspace's ``speed`` removed. It writes
``<out>/push_seeds_<env>.json`` (per variant: the success rate and failed seeds of each model
seed) and prints the rows of the model-seed table in docs/robot.md.

    python scripts/push_seeds.py --env push --episodes 200
    python scripts/push_seeds.py --env panda-push --episodes 100
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from unittest import mock

import numpy as np
from cvae_dmp.robot import episodes, runner
from cvae_dmp.robot.executor import Executor

#: The executors compared: settings that differ from the runner's.
VARIANTS: dict[str, dict] = {
    "this executor": {},
    "without the drift (drift 0)": {"drift": 0.0},
    "without the arm's speed limit (speed None)": {"speed": None},
}


def executor_of(variant: dict) -> Callable[..., Executor]:
    """What the runner builds its executors with, changed by ``variant``: ``drift`` is passed
    on, ``speed`` replaces the workspace's."""
    settings = {key: value for key, value in variant.items() if key != "speed"}

    def make(*args, workspace=None, **kwargs) -> Executor:
        if "speed" in variant and workspace is not None:
            workspace = dataclasses.replace(workspace, speed=variant["speed"])
        return Executor(*args, workspace=workspace, **settings, **kwargs)

    return make


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="push", choices=["push", "panda-push"])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0, help="the first evaluated seed")
    parser.add_argument("--model-seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--out", default="results/robot")
    args = parser.parse_args()
    rows: dict[str, dict[int, dict]] = {name: {} for name in VARIANTS}
    for model_seed in args.model_seeds:
        model = runner.train_skills(runner.family_of(args.env), model_seed=model_seed)
        for name, variant in VARIANTS.items():
            # Episodes build their executors with the default settings: patch in the variant
            # (in this process: one worker).
            with mock.patch.object(episodes, "Executor", executor_of(variant)):
                result = runner.run_episodes(args.env, args.episodes, args.seed, model, workers=1)
            rows[name][model_seed] = {
                "success_rate": result["success_rate"],
                "failed": [e["seed"] for e in result["episodes"] if not e["success"]],
            }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {"env": args.env, "episodes": args.episodes, "seed": args.seed, "rows": rows}
    (out / f"push_seeds_{args.env}.json").write_text(json.dumps(summary, indent=2) + "\n")
    for name, by_seed in rows.items():
        rates = [100 * r["success_rate"] for r in by_seed.values()]
        cells = " / ".join(f"{rate:g}%" for rate in rates)
        print(f"| {args.env} {name} | {cells} | {np.mean(rates):.1f}% |")


if __name__ == "__main__":
    main()
