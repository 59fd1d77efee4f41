"""Measures the via-point fine-tune with and without recovery on many goals and roundings.

    python benches/finetune_recovery.py [--out benches/results] [--seeds 1 2]

The model trained on the built-in digits 1 2 3 7; per goal seed, the protocol's 50 goals
per task (:func:`cvae_dmp.evaluation.protocol_cases`); the latents as generated and moved by
1e-6 (standing for another CPU's rounding). For ``finetune_restarts = 0`` (one run, as
before the recovery) and the default, per task the mean, 95th percentile and maximum of
the via-point error over all goals and latents, the trajectories left above the tolerance,
those restarted, and the wall time per trajectory of a batch of 50.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import torch
from cvae_dmp import CVAEDMP, Dataset
from cvae_dmp.evaluation import protocol_cases, protocol_via_points
from cvae_dmp.model import Trajectories

TASKS = ("1", "2", "3", "7")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benches/results")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    data = Dataset.builtin(digits=TASKS)
    model = CVAEDMP().fit(data, progress=False)
    variants = {"one run (finetune_restarts=0)": model.with_config(finetune_restarts=0)}
    variants["default (finetune_restarts=2)"] = model
    rng = np.random.default_rng(0)
    batches = []
    for seed in args.seeds:
        for task, case in protocol_cases(TASKS, data, 50, seed).items():
            untuned = model.generate(task, case.start, case.goals)
            for bump in (0.0, 1e-6):
                latents = untuned.latents + bump * rng.standard_normal(untuned.latents.shape)
                moved = Trajectories(
                    untuned.positions, latents, untuned.tasks, untuned.start, untuned.goal
                )
                batches.append((task, moved, protocol_via_points(untuned.positions)))
    tolerance = model.config.finetune_tolerance
    lines = [
        "# Via-point fine-tune: recovery of the unconverged",
        "",
        f"- Command: `python benches/finetune_recovery.py --seeds "
        f"{' '.join(map(str, args.seeds))}`; {len(batches) // len(TASKS)} batches of 50 per "
        f"task; torch threads: {torch.get_num_threads()}; load average (1 min) before: "
        f"{os.getloadavg()[0]:.2f}.",
        "",
        "| fine-tune | task | via error mean | p95 | max | above "
        f"{tolerance} | restarted | s / trajectory |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, variant in variants.items():
        for task in TASKS:
            errors, restarted, seconds, count = [], 0, 0.0, 0
            for batch_task, moved, via in batches:
                if batch_task != task:
                    continue
                begin = time.perf_counter()
                result = variant.finetune(moved, via_points=via)
                seconds += time.perf_counter() - begin
                errors.append(result.via_distance.max(1))
                restarted += int((result.restarts > 0).sum())
                count += len(moved)
            e = np.concatenate(errors)
            lines.append(
                f"| {name} | {task} | {e.mean():.5f} | {np.percentile(e, 95):.5f} | "
                f"{e.max():.5f} | {(e > tolerance).sum()} of {len(e)} | {restarted} | "
                f"{seconds / count:.3f} |"
            )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "finetune_recovery.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
