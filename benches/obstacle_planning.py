"""Planning around an obstacle: time, clearance and success per fine-tune setting.

For each setting of ``ModelConfig``'s ``finetune_steps``, ``finetune_lr`` and
``finetune_restarts`` (``--settings``), on the tuning scenes of ``reach_obstacle`` and
``pick_place_obstacle`` (``--seed``, ``--scenes``), with the table model that ``cvae-dmp
robot`` trains (model seed 0): the planning time per episode (``plan_strokes("model", ...)``
alone, median, 95th percentile and worst), how many plans the fine-tune got out of the box
(``Plan.clear``), and the depth of the deepest played sample in a grown box (median, 95th
percentile, worst: the re-timed samples lie on the chords of the tuned path). With
``--success`` it also plays ``--episodes`` episodes from ``--success-seed`` per setting and
reports the success without a collision. Prints a table (the one of docs/robot.md,
"Obstacles no demonstration saw") and writes ``--json``.

    python benches/obstacle_planning.py --json benches/results/obstacle_planning.json
    python benches/obstacle_planning.py --settings 200,0.01,2 8,0.25,0 --success
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from cvae_dmp._files import write_atomically
from cvae_dmp.dynamics import box_penetration
from cvae_dmp.robot.adapters import resolve
from cvae_dmp.robot.episodes import read_scenes
from cvae_dmp.robot.outline import spec_of
from cvae_dmp.robot.runner import run_methods, train_skills
from cvae_dmp.robot.skills import Skill, obstacle_boxes, plan_strokes

SCENES = ("reach_obstacle", "pick_place_obstacle")
DEFAULT_SETTINGS = ("200,0.01,2", "50,0.01,0", "50,0.03,0", "30,0.05,0", "20,0.1,0", "8,0.25,0")


def _stats(values: list[float]) -> dict[str, float]:
    v = np.asarray(values, dtype=np.float64)
    return {
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "max": float(v.max()),
    }


def measure(model, env: str, setting: dict, seed: int, scenes: int) -> dict:
    """Planning time (ms), clear plans and the deepest played sample (mm) on ``scenes``."""
    adapter, task = resolve(env)
    strokes = model.demonstrations
    skill = Skill.learn(strokes, spec_of(strokes, adapter.skill_task(task)))
    tuned = model.with_config(**setting)
    hand = adapter.workspace.hand
    times, clear, depths = [], 0, []
    for scene in read_scenes(adapter, task, seed, range(scenes)):
        begin = time.perf_counter()
        plan = plan_strokes("model", skill, [scene], tuned, hand)
        times.append(1000.0 * (time.perf_counter() - begin))
        clear += bool(plan.clear[0])
        boxes = obstacle_boxes(scene, hand)
        centres = np.array([b.centre for b in boxes])
        grown = np.array([b.grown for b in boxes])
        deepest = max(box_penetration(y[0][:, :3], centres, grown).max() for y in plan.strokes)
        depths.append(1000.0 * float(deepest))
    return {"ms": _stats(times), "clear": clear, "scenes": scenes, "depth_mm": _stats(depths)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--settings",
        nargs="+",
        default=list(DEFAULT_SETTINGS),
        help="steps,rate,recovery rounds of the fine-tune",
    )
    parser.add_argument("--seed", type=int, default=2000, help="the first planning scene")
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--success", action="store_true", help="also play the episodes")
    parser.add_argument("--success-seed", type=int, default=1000)
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--threads", type=int, default=2, help="torch threads")
    parser.add_argument("--json", help="write the measurements here")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    model = train_skills("table", workers=2)
    rows = []
    for text in args.settings:
        steps, rate, rounds = text.split(",")
        setting = {
            "finetune_steps": int(steps),
            "finetune_lr": float(rate),
            "finetune_restarts": int(rounds),
        }
        row = {"setting": setting}
        for env in SCENES:
            row[env] = measure(model, env, setting, args.seed, args.scenes)
            if args.success:
                played = run_methods(
                    env,
                    ["model"],
                    args.episodes,
                    args.success_seed,
                    model.with_config(**setting),
                    workers=2,
                )["model"]
                row[env]["clear_success_rate"] = played["clear_success_rate"]
        rows.append(row)
        cells = []
        for env in SCENES:
            m = row[env]
            cell = (
                f"{m['ms']['median']:.0f} / {m['ms']['p95']:.0f} ms, {m['clear']} of "
                f"{m['scenes']} clear, depth {m['depth_mm']['median']:.1f} / "
                f"{m['depth_mm']['p95']:.1f} / {m['depth_mm']['max']:.1f} mm"
            )
            if "clear_success_rate" in m:
                cell += f", {100 * m['clear_success_rate']:.1f}% clear successes"
            cells.append(cell)
        print(f"| {steps}, {rate}, {rounds} | " + " | ".join(cells) + " |", flush=True)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        text = (json.dumps(rows, indent=2) + "\n").encode()
        write_atomically(args.json, lambda out: out.write(text))


if __name__ == "__main__":
    main()
