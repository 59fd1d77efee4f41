"""The robot results: the learned model and its ablations, every environment, one run.

For each environment family it records the teacher's demonstrations (10 per task, seeds
from ``cvae_dmp.robot.runner.DEMO_SEED``), trains one CVAE-DMP on all their strokes, and runs
every method of ``cvae-dmp robot`` on the same held-out seeds with the same executor (where
the hand turns, also the model with its heading held fixed, on the model's seeds). It
writes ``<out>/<env>.json`` (the ``cvae-dmp robot --method ...`` JSON), ``<out>/ablation.md``
(the table of the docs) and a figure of executed paths per environment in ``--figures``.

    python scripts/robot_ablation.py --episodes 50 --model-episodes 200 100
    python scripts/robot_ablation.py --families rotate    # pick and place with a turn
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from cvae_dmp.robot.runner import (
    FAMILY_ENVS,
    TURNING_METHODS,
    methods_of,
    run_methods,
    timed_training,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50, help="seeds per method")
    parser.add_argument(
        "--model-episodes",
        type=int,
        nargs=2,
        default=(200, 100),
        metavar=("OURS", "PANDA"),
        help="seeds of the learned model's own rows (ours, panda-gym)",
    )
    parser.add_argument("--seed", type=int, default=0, help="the first evaluated seed")
    parser.add_argument(
        "--families", nargs="+", default=["table", "wall", "panda"], choices=list(FAMILY_ENVS)
    )
    parser.add_argument(
        "--table-only", action="store_true", help="only rewrite ablation.md from the JSON there"
    )
    parser.add_argument("--out", default="results/robot")
    parser.add_argument("--figures", default="docs/figures/robot")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for family in [] if args.table_only else args.families:
        model, timing = timed_training(family, progress=True)
        for env in FAMILY_ENVS[family]:
            figures = Path(args.figures) / env
            methods = methods_of(env)
            results = run_methods(
                env, methods, args.episodes, args.seed, model, figures, progress=True
            )
            long = args.model_episodes[family == "panda"]
            rows = ["model", *(m for m in TURNING_METHODS if m in methods)]
            results.update(run_methods(env, rows, long, args.seed, model))
            (out / f"{env}.json").write_text(
                json.dumps({"env": env, **timing, "methods": results}, indent=2) + "\n"
            )
            print(env, {m: round(r["success_rate"], 3) for m, r in results.items()})
            (out / "ablation.md").write_text(_table(out, args))
    (out / "ablation.md").write_text(_table(out, args))


def _table(out: Path, args: argparse.Namespace) -> str:
    """The markdown table of the JSON results in ``out``, in the families' env order."""
    order = [env for envs in FAMILY_ENVS.values() for env in envs]
    rows = [
        (env, json.loads((out / f"{env}.json").read_text()))
        for env in order
        if (out / f"{env}.json").is_file()
    ]
    methods = list(dict.fromkeys(m for _, result in rows for m in result["methods"]))
    head = "| env | " + " | ".join(methods) + " |"
    lines = [
        f"Success rate (mean steps) from seed {args.seed} on: the learned model (and where "
        f"the hand turns, the model with its heading held fixed) on {args.model_episodes[0]} "
        f"(ours) / {args.model_episodes[1]} (panda-gym) seeds, every other method on the "
        f"first {args.episodes} of them. Made by `python scripts/robot_ablation.py`.",
        "",
        head,
        "|" + "---|" * (len(methods) + 1),
    ]
    for env, result in rows:
        results = result["methods"]
        cells = [
            f"{100 * results[m]['success_rate']:.1f}% ({results[m]['mean_steps']:.1f})"
            if m in results
            else ""
            for m in methods
        ]
        lines.append(f"| {env} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| env | model: episodes | failed | final error (m): mean | median | p95 | max "
        "| planning ms / episode | recording s | training s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for env, result in rows:
        model = result["methods"]["model"]
        errors = np.array([e["final_error"] for e in model["episodes"]])
        failed = sum(not e["success"] for e in model["episodes"])
        spread = " | ".join(f"{v:.3f}" for v in np.percentile(errors, [50, 95, 100]))
        lines.append(
            f"| {env} | {len(errors)} | {failed} | {errors.mean():.3f} | {spread} | "
            f"{model['plan_ms']:.1f} | {result['record_s']:.1f} | {result['train_s']:.1f} |"
        )
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
