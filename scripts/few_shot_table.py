"""Meta-World ML45 / ML10: held-out tasks learned from a few demonstrations each.

For each benchmark it trains one model on the train tasks (10 expert demonstrations each),
then for each number of shots K adds the held-out tasks from K demonstrations each
(``CVAEDMP.add_tasks``) and runs them on the benchmark's variations
(``metaworld.MT1(task, seed=--seed)``, the first ``--episodes``), side by side: the
extended model, the same K demonstrations replayed (``single-demo``), a model trained from
scratch on the K demonstrations alone and one from scratch on everything. The train tasks
are run once with the train tasks' model and once with the extended one (largest K, the
first ``--forget-episodes`` variations): what adding cost them. It writes
``<out>/<benchmark>.json``, ``<out>/few_shot.md`` (the tables of the docs) and
``<out>/few_shot.png`` (success against K per held-out task).

    python scripts/few_shot_table.py --episodes 50 --workers 2
    python scripts/few_shot_table.py --table-only
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from cvae_dmp.robot.adapters import FEW_SHOT
from cvae_dmp.robot.few_shot import TRAIN_PER_TASK, few_shot_models, strokes_of
from cvae_dmp.robot.runner import fit_skills, run_tasks, skill_scaling

#: The rows: (name, model of few_shot_models, method).
ROWS = (
    ("extended model", "extended", "model"),
    ("single-demo (the same K demos)", "extended", "single-demo"),
    ("from scratch on the K demos", "scratch-shots", "model"),
    ("from scratch on everything", "scratch-all", "model"),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--benchmarks", nargs="+", default=list(FEW_SHOT), choices=FEW_SHOT)
    parser.add_argument("--shots", nargs="+", type=int, default=[1, 3, 5, 10])
    parser.add_argument("--episodes", type=int, default=50, help="variations per task")
    parser.add_argument("--forget-episodes", type=int, default=10, help="variations per train task")
    parser.add_argument("--seed", type=int, default=0, help="the benchmark seed evaluated")
    parser.add_argument("--workers", type=int, help="worker processes (default: the cores)")
    parser.add_argument("--out", default="results/few_shot")
    parser.add_argument(
        "--table-only", action="store_true", help="only rewrite the table and figure"
    )
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if not args.table_only:
        for benchmark in args.benchmarks:
            result = _run(benchmark, args)
            (out / f"{benchmark}.json").write_text(json.dumps(result, indent=2) + "\n")
    results = {b: json.loads((out / f"{b}.json").read_text()) for b in args.benchmarks}
    (out / "few_shot.md").write_text(_table(results))
    _figure(results, out / "few_shot.png")


def _run(benchmark: str, args: argparse.Namespace) -> dict[str, Any]:
    """Every row for every K, and the train tasks before and after adding."""
    train, test = FEW_SHOT[benchmark]["train"], FEW_SHOT[benchmark]["test"]
    begin = time.perf_counter()
    strokes = strokes_of(train, TRAIN_PER_TASK, workers=args.workers)
    record_s = time.perf_counter() - begin
    begin = time.perf_counter()
    base = fit_skills(strokes, scaling=skill_scaling("mt50"))
    result: dict[str, Any] = {
        "benchmark": benchmark,
        "seed": args.seed,
        "episodes": args.episodes,
        "record_s": record_s,
        "train_s": time.perf_counter() - begin,
        "shots": {},
    }
    run = {"seed": args.seed, "workers": args.workers}
    for shots in args.shots:
        models, timing = few_shot_models(benchmark, shots, base, references=True)
        rows = {}
        for name, model, method in ROWS:
            rows[name] = run_tasks(
                benchmark, test, [method], args.episodes, model=models[model], **run
            )[method]
        result["shots"][str(shots)] = {"add_s": timing["add_s"], "rows": rows}
        print(benchmark, shots, {n: round(r["success_rate"], 3) for n, r in rows.items()})
    result["train_tasks"] = {
        "before": run_tasks(benchmark, train, ["model"], args.forget_episodes, model=base, **run)[
            "model"
        ],
        "after": run_tasks(
            benchmark, train, ["model"], args.forget_episodes, model=models["extended"], **run
        )["model"],
        "episodes": args.forget_episodes,
        "shots": max(args.shots),
    }
    return result


def _percent(rate: float) -> str:
    return f"{100 * rate:.1f}%"


def _table(results: dict[str, dict[str, Any]]) -> str:
    """The docs' tables: per benchmark, the rows by K, then per held-out task."""
    lines = []
    for benchmark, result in results.items():
        shots = list(result["shots"])
        lines += [
            f"### {benchmark.upper()}: the held-out tasks, {result['episodes']} variations each "
            f"(seed {result['seed']})",
            "",
            "| row | " + " | ".join(f"K = {k}" for k in shots) + " |",
            "|---|" + "---|" * len(shots),
        ]
        for name, *_ in ROWS:
            cells = [_percent(result["shots"][k]["rows"][name]["success_rate"]) for k in shots]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        adds = ", ".join(f"{result['shots'][k]['add_s']:.1f}" for k in shots)
        lines += ["", f"Adding the five tasks took {adds} s (K = {', '.join(shots)}).", ""]
        tasks = list(result["shots"][shots[0]]["rows"][ROWS[0][0]]["tasks"])
        lines += [
            "| task | " + " | ".join(f"K = {k}: extended / single-demo" for k in shots) + " |",
            "|---|" + "---|" * len(shots),
        ]
        for task in tasks:
            cells = []
            for k in shots:
                rows = result["shots"][k]["rows"]
                cells.append(
                    " / ".join(
                        _percent(rows[name]["tasks"][task]["success_rate"])
                        for name in (ROWS[0][0], ROWS[1][0])
                    )
                )
            lines.append(f"| {task} | " + " | ".join(cells) + " |")
        forget = result["train_tasks"]
        lines += [
            "",
            f"The {len(forget['before']['tasks'])} train tasks ({forget['episodes']} variations "
            f"each): {_percent(forget['before']['success_rate'])} with the train tasks' model, "
            f"{_percent(forget['after']['success_rate'])} after adding the held-out tasks "
            f"(K = {forget['shots']}). Recording the train tasks' demos {result['record_s']:.0f} "
            f"s, training on them {result['train_s']:.0f} s.",
            "",
        ]
    return "\n".join(lines)


def _figure(results: dict[str, dict[str, Any]], path: Path) -> None:
    """Success against K per held-out task, the extended model and single-demo."""
    fig, axes = plt.subplots(1, len(results), figsize=(6 * len(results), 4), squeeze=False)
    for axis, (benchmark, result) in zip(axes[0], results.items(), strict=True):
        shots = list(result["shots"])
        tasks = result["shots"][shots[0]]["rows"][ROWS[0][0]]["tasks"]
        for number, task in enumerate(tasks):
            colour = f"C{number}"
            for name, style in ((ROWS[0][0], "-o"), (ROWS[1][0], ":x")):
                rates = [
                    100 * result["shots"][k]["rows"][name]["tasks"][task]["success_rate"]
                    for k in shots
                ]
                label = task if style == "-o" else None
                axis.plot([int(k) for k in shots], rates, style, color=colour, label=label)
        axis.set(
            title=f"{benchmark.upper()} held-out tasks (solid: extended model, dotted: "
            "single-demo)",
            xlabel="demonstrations per task (K)",
            ylabel="success (%)",
            xscale="log",
            ylim=(-5, 105),
        )
        axis.set_xticks([int(k) for k in shots], shots)
        axis.legend(fontsize=8)
        axis.title.set_fontsize(9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
