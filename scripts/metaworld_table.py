"""Meta-World MT50 (or MT10): one model over every task, its ablations and the experts.

It records the Meta-World experts (``--per-task`` demonstrations per task, the variations of
``metaworld.MT1(task, seed=DEMO_SEED)``), finds each task's outline in them, trains one
CVAE-DMP on all their strokes, and runs every method on the benchmark's variations
(``metaworld.MT1(task, seed=--seed)``, the first ``--episodes`` per task) with the same
executor (``cvae-dmp robot --env mt50``): the learned model, the replayed nearest demo and
the experts on ``--episodes`` variations, the shape-less strokes through the learned
waypoints and the plain attractor to the goal on the first ``--ablation-episodes``. Then the
model with ``--few`` demos per task, and, where hand-written specs exist (MT10), the model
whose strokes are cut and placed by them. It writes ``<out>/<env>.json`` (and
``<env>_<few>demos.json``, ``<env>_written.json``; the ``cvae-dmp robot --env mt50 --method
...`` JSON plus the recording and training times) and ``<out>/<env>.md``, the tables of the
docs, per task and per difficulty group.

    python scripts/metaworld_table.py --env mt50 --episodes 50 --ablation-episodes 10
    python scripts/metaworld_table.py --env mt10 --written
    python scripts/metaworld_table.py --env mt50 --table-only
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from cvae_dmp.robot.adapters import DIFFICULTY, GROUPS
from cvae_dmp.robot.runner import run_group, timed_training
from cvae_dmp.robot.tasks import SPECS

#: The rows run on ``--episodes`` variations, the learned model first.
METHODS = ("model", "single-demo", "scripted")
#: The ablations run on the first ``--ablation-episodes`` variations.
ABLATIONS = ("zero-force-waypoints", "straight-line-waypoints", "zero-force")
#: The table's columns, in order.
COLUMNS = ("model", "single-demo", *ABLATIONS[:2], "zero-force", "scripted")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="mt50", choices=["mt10", "mt50"])
    parser.add_argument("--episodes", type=int, default=50, help="variations per task")
    parser.add_argument(
        "--ablation-episodes", type=int, default=10, help="variations per task of the ablations"
    )
    parser.add_argument("--seed", type=int, default=0, help="the benchmark seed evaluated")
    parser.add_argument("--per-task", type=int, default=10, help="demonstrations per task")
    parser.add_argument("--few", type=int, default=3, help="demonstrations per task, 2nd run")
    parser.add_argument(
        "--written", action="store_true", help="also the model of the hand-written specs"
    )
    parser.add_argument("--workers", type=int, help="worker processes (default: the cores)")
    parser.add_argument(
        "--table-only", action="store_true", help="only rewrite <env>.md from the JSON there"
    )
    parser.add_argument("--out", default="results/metaworld")
    parser.add_argument(
        "--figures",
        help="write <task>/paths.png and <task>/model.gif of the main run there (MuJoCo renders "
        "on the CPU here: about 0.15 s a frame)",
    )
    args = parser.parse_args()
    if args.written and any(task not in SPECS for task in GROUPS[args.env]):
        parser.error(f"--written: no hand-written specs for every task of {args.env} (mt10 has)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if not args.table_only:
        runs: list[tuple[str, dict[str, Any]]] = [
            ("", {"per_task": args.per_task, "ablations": True, "figures": args.figures}),
            (f"_{args.few}demos", {"per_task": args.few}),
        ]
        if args.written:
            written = {task: SPECS[task] for task in GROUPS[args.env]}
            runs.append(("_written", {"per_task": args.per_task, "specs": written}))
        for suffix, settings in runs:
            result = _run(args, **settings)
            (out / f"{args.env}{suffix}.json").write_text(json.dumps(result, indent=2) + "\n")
            rates = {m: round(r["success_rate"], 3) for m, r in result["methods"].items()}
            print(suffix or "main", rates)
    (out / f"{args.env}.md").write_text(_table(out, args))


def _run(
    args: argparse.Namespace,
    per_task: int,
    ablations: bool = False,
    figures: str | None = None,
    specs: dict | None = None,
) -> dict[str, Any]:
    """Record, train and run on every task of the group; the result with its timings."""
    model, timing = timed_training(
        args.env, per_task, progress=True, specs=specs, workers=args.workers
    )
    options = {"model": model, "progress": True, "specs": specs, "workers": args.workers}
    methods = METHODS if ablations else ("model",)
    results = run_group(args.env, methods, args.episodes, args.seed, render_dir=figures, **options)
    if ablations and args.ablation_episodes:
        results.update(run_group(args.env, ABLATIONS, args.ablation_episodes, args.seed, **options))
    return {"env": args.env, "per_task": per_task, **timing, "methods": results}


def _cell(result: dict[str, Any]) -> str:
    return f"{100 * result['success_rate']:.0f}% ({result['mean_steps']:.0f})"


def _table(out: Path, args: argparse.Namespace) -> str:
    """The markdown tables of the JSON results in ``out``."""
    main_run = json.loads((out / f"{args.env}.json").read_text())
    extra = [
        (f"model, {run['per_task']} demos" if suffix != "_written" else "model, written specs", run)
        for suffix in (f"_{args.few}demos", "_written")
        if (path := out / f"{args.env}{suffix}.json").is_file()
        and (run := json.loads(path.read_text()))
    ]
    rows = main_run["methods"]
    columns = [(m, rows[m]) for m in COLUMNS if m in rows]
    columns += [(name, run["methods"]["model"]) for name, run in extra]
    counts = {name: len(next(iter(r["tasks"].values()))["episodes"]) for name, r in columns}
    head = "| task | " + " | ".join(f"{name} ({counts[name]})" for name, _ in columns) + " |"
    lines = [
        f"Success rate (mean steps) on the variations of `metaworld.MT1(task, seed={args.seed})`"
        f" (their number per task in each column's head), {main_run['per_task']} "
        "demonstrations per task unless said. Made by `python scripts/metaworld_table.py "
        f"--env {args.env}`.",
        "",
        head,
        "|" + "---|" * (len(columns) + 1),
    ]
    for group in DIFFICULTY:
        present = [(name, r) for name, r in columns if group in r["groups"]]
        if len(present) == len(columns):
            cells = [_cell(r["groups"][group]) for _, r in columns]
            tasks = columns[0][1]["groups"][group]["tasks"]
            lines.append(f"| **{group}** ({tasks} tasks) | " + " | ".join(cells) + " |")
    means = [f"**{_cell(r)}**" for _, r in columns]
    lines += ["| **mean** | " + " | ".join(means) + " |"]
    for task in rows["model"]["tasks"]:
        group = next(g for g, names in DIFFICULTY.items() if task in names)
        cells = [_cell(r["tasks"][task]) for _, r in columns]
        lines.append(f"| {task} ({group}) | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| run | demonstrations (strokes) | recording s | training s "
        "| planning ms / episode: mean | max | model row: evaluation s |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, run in [("main", main_run), *extra]:
        model = run["methods"]["model"]
        plans = [r["plan_ms"] for r in model["tasks"].values()]
        evaluation = sum(r["seconds"] for r in model["tasks"].values())
        lines.append(
            f"| {name} | {run['demos']} ({run['strokes']}) | {run['record_s']:.0f} "
            f"| {run['train_s']:.1f} | {sum(plans) / len(plans):.1f} | {max(plans):.1f} "
            f"| {evaluation:.0f} |"
        )
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
