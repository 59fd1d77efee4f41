"""Inferred outlines against the hand-written specs: the same demonstrations, the same seeds.

For each family it records the demonstrations once (10 per task, as ``cvae-dmp robot`` does),
finds their outlines (:func:`cvae_dmp.robot.outline.infer_specs`) and compares them with the
hand-written references (:data:`cvae_dmp.robot.tasks.SPECS`). Where a task's inferred spec
differs, it trains a model on the strokes of each (model seed 0) and runs the learned model
of both on the same ``--episodes`` held-out seeds (at most 50 on Meta-World). Where the
specs are equal the strokes, the model and so every episode are the same, and nothing is
run. Prints one JSON line per task and adds its rows to ``<out>/outlines.json``.

    python scripts/outline_check.py --families table wall --episodes 200
    python scripts/outline_check.py --families panda --episodes 100
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cvae_dmp.robot.adapters import resolve
from cvae_dmp.robot.demos import record_many
from cvae_dmp.robot.outline import infer_specs
from cvae_dmp.robot.runner import (
    DEMO_SEED,
    FAMILY_ENVS,
    fit_skills,
    run_episodes,
    skill_scaling,
)
from cvae_dmp.robot.skills import split_strokes
from cvae_dmp.robot.tasks import SPECS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200, help="held-out seeds per task")
    parser.add_argument(
        "--families", nargs="+", default=["table", "wall", "panda"], choices=list(FAMILY_ENVS)
    )
    parser.add_argument("--workers", type=int, help="worker processes (default: the cores)")
    parser.add_argument("--out", default="results/robot")
    args = parser.parse_args()
    rows = {}
    for family in args.families:
        demos = record_many(FAMILY_ENVS[family], 10, DEMO_SEED, progress=True)
        inferred = infer_specs(demos)
        written = {task: SPECS[task] for task in demos.task_names}
        models = {}
        for env in FAMILY_ENVS[family]:
            adapter, task = resolve(env)
            row = {"inferred": inferred[task].describe(), "written": written[task].describe()}
            row["equal"] = inferred[task] == written[task]
            if not row["equal"]:
                episodes = min(args.episodes, adapter.max_episodes or args.episodes)
                for name, specs in (("inferred", inferred), ("written", written)):
                    if name not in models:
                        models[name] = fit_skills(
                            split_strokes(demos, specs), scaling=skill_scaling(family)
                        )
                    result = run_episodes(
                        env, episodes, 0, models[name], specs=specs, workers=args.workers
                    )
                    row[f"{name}_success"] = result["success_rate"]
                row["episodes"] = episodes
            rows[env] = row
            print(json.dumps({"env": env, **row}))
    path = Path(args.out) / "outlines.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    earlier = json.loads(path.read_text()) if path.is_file() else {}
    path.write_text(json.dumps({**earlier, **rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
