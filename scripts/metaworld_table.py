"""Meta-World MT10: one model over the ten tasks, its ablations and the experts, one run.

It records the Meta-World experts (``--per-task`` demonstrations per task, seeds from
``cvae_dmp.robot.runner.DEMO_SEED``), trains one CVAE-DMP on all their strokes, and runs
every method on the same held-out variations (``--episodes`` per task from ``--seed``) with
the same executor (``cvae-dmp robot --env mt10``). Then the same with ``--few`` demos per
task, the learned model and the single-demo row only. It writes ``<out>/mt10.json`` and
``<out>/mt10_<few>demos.json`` (the ``cvae-dmp robot --env mt10 --method ...`` JSON plus the
recording and training times), ``<out>/mt10.md`` (the table of the docs) and a figure of
executed hand paths per task in ``--figures``. ``--time-training`` only records and trains
(both demo counts) and prints their times, for a machine that runs nothing else.

    python scripts/metaworld_table.py --episodes 50
    python scripts/metaworld_table.py --time-training
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cvae_dmp.model import CVAEDMP
from cvae_dmp.robot.runner import run_group, timed_training

#: The rows of the table, the learned model first.
METHODS = ("model", "zero-force", "straight-line", "single-demo", "scripted")
#: The rows of the few-demos run.
FEW_METHODS = ("model", "single-demo")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50, help="variations per task")
    parser.add_argument("--seed", type=int, default=0, help="the first evaluated seed")
    parser.add_argument("--per-task", type=int, default=10, help="demonstrations per task")
    parser.add_argument("--few", type=int, default=3, help="demonstrations per task, 2nd run")
    parser.add_argument(
        "--table-only", action="store_true", help="only rewrite mt10.md from the JSON there"
    )
    parser.add_argument(
        "--time-training", action="store_true", help="only time recording and training"
    )
    parser.add_argument("--out", default="results/metaworld")
    parser.add_argument("--figures", default="docs/figures/metaworld")
    args = parser.parse_args()
    if args.time_training:
        for per_task in (args.per_task, args.few):
            timing = _train(per_task)[1]
            print(json.dumps({"per_task": per_task, **timing}))
        return
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if not args.table_only:
        runs = ((args.per_task, METHODS, args.figures), (args.few, FEW_METHODS, None))
        for per_task, methods, figures in runs:
            result = _run(per_task, methods, args.episodes, args.seed, figures)
            (out / _name(args, per_task)).write_text(json.dumps(result, indent=2) + "\n")
            print(per_task, {m: round(r["success_rate"], 3) for m, r in result["methods"].items()})
    (out / "mt10.md").write_text(_table(out, args))


def _name(args: argparse.Namespace, per_task: int) -> str:
    return "mt10.json" if per_task == args.per_task else f"mt10_{per_task}demos.json"


def _run(
    per_task: int, methods: tuple[str, ...], episodes: int, seed: int, figures: str | None
) -> dict:
    """Record, train and run ``methods`` on every MT10 task; the result with its timings."""
    model, timing = _train(per_task)
    results = run_group("mt10", methods, episodes, seed, model, render_dir=figures, progress=True)
    return {"env": "mt10", "per_task": per_task, **timing, "methods": results}


def _train(per_task: int) -> tuple[CVAEDMP, dict]:
    """The model of ``per_task`` expert demos per MT10 task, with the counts and times."""
    return timed_training("metaworld", per_task, progress=True)


def _table(out: Path, args: argparse.Namespace) -> str:
    """The markdown tables of the JSON results in ``out``."""
    main_run = json.loads((out / "mt10.json").read_text())
    few_path = out / _name(args, args.few)
    few = json.loads(few_path.read_text()) if few_path.is_file() else None
    rows = main_run["methods"]
    episodes = len(next(iter(rows["model"]["tasks"].values()))["episodes"])
    columns = [(m, rows[m]) for m in METHODS if m in rows]
    if few is not None:
        columns += [(f"{m}, {few['per_task']} demos", few["methods"][m]) for m in FEW_METHODS]
    lines = [
        f"Success rate (mean steps) on {episodes} held-out variations per task (seeds "
        f"{args.seed}-{args.seed + episodes - 1}), {main_run['per_task']} demonstrations per task "
        "unless said. Made by `python scripts/metaworld_table.py`.",
        "",
        "| task | " + " | ".join(name for name, _ in columns) + " |",
        "|" + "---|" * (len(columns) + 1),
    ]
    for task in rows["model"]["tasks"]:
        cells = [
            f"{100 * r['tasks'][task]['success_rate']:.0f}% ({r['tasks'][task]['mean_steps']:.0f})"
            for _, r in columns
        ]
        lines.append(f"| {task} | " + " | ".join(cells) + " |")
    means = [f"**{100 * r['success_rate']:.1f}%** ({r['mean_steps']:.0f})" for _, r in columns]
    lines += ["| **mean** | " + " | ".join(means) + " |", ""]
    lines += [
        "| demos per task | demonstrations (strokes) | recording s | training s "
        "| planning ms / episode: mean | max "
        f"| model row: evaluation s ({10 * episodes} episodes) |",
        "|---|---|---|---|---|---|---|",
    ]
    for run in (main_run, few) if few is not None else (main_run,):
        model = run["methods"]["model"]
        plans = [r["plan_ms"] for r in model["tasks"].values()]
        evaluation = sum(r["seconds"] for r in model["tasks"].values())
        lines.append(
            f"| {run['per_task']} | {run['demos']} ({run['strokes']}) | {run['record_s']:.0f} "
            f"| {run['train_s']:.1f} | {sum(plans) / len(plans):.1f} | {max(plans):.1f} "
            f"| {evaluation:.0f} |"
        )
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
