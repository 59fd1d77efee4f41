"""Times the model-level targets on this machine and writes a Markdown table.

    python benches/model_speed.py [--out benches/results]

Training on the built-in digits 1 2 3 7 and (where the file is there) on the 300 demos per
digit of ``--smnist`` digits 1 2 3 7 (bounded by ``ModelConfig.max_steps``), augmentation of
50,000 samples, batched generation of 100,000 trajectories, and a batched via-point
fine-tune of 50 trajectories (recovery of the unconverged ones included).
Each timing is the median of a few repeats after a warm-up; the load average is recorded.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from cvae_dmp import CVAEDMP, Dataset
from cvae_dmp.model import augment

TASKS = ("1", "2", "3", "7")


def median_seconds(run: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``run`` over ``repeats`` calls, after one warm-up call."""
    run()
    times = []
    for _ in range(repeats):
        begin = time.perf_counter()
        run()
        times.append(time.perf_counter() - begin)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benches/results")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--smnist", default="../shared/data/smnist_strokes_train.npz")
    args = parser.parse_args()
    load_before = os.getloadavg()[0]
    dataset = Dataset.builtin(digits=TASKS)
    model = CVAEDMP()
    train_s = median_seconds(lambda: model.fit(dataset, progress=False), args.repeats)
    rows = [("training on the built-in digits 1 2 3 7", f"{train_s:.2f} s", "<= 5 s")]
    if Path(args.smnist).is_file():
        strokes = Dataset.from_smnist(args.smnist, digits=TASKS)
        strokes_s = median_seconds(lambda: CVAEDMP().fit(strokes, progress=False), args.repeats)
        what = f"training on {len(strokes)} MNIST strokes (digits 1 2 3 7)"
        rows.append((what, f"{strokes_s:.2f} s", "<= 10 s"))
    demos = dataset.trajectories
    per_demo = 50_000 // len(demos)
    rng = np.random.default_rng(0)
    augment_s = median_seconds(lambda: augment(demos, model.dmp, per_demo, rng=rng), args.repeats)
    goals = np.array([1.0, 0.0]) + 0.3 * rng.standard_normal((100_000, 2))
    generate_s = median_seconds(lambda: model.generate("2", [0.0, 1.0], goals), args.repeats)
    untuned = model.generate("2", [0.0, 1.0], goals[:50])
    via = untuned.positions[:, 50][:, None] + np.array([-0.2, 0.0])
    finetune_s = median_seconds(lambda: model.finetune(untuned, via_points=via), args.repeats)
    rows += [
        (f"augmentation of {per_demo * len(demos):,} samples", f"{augment_s:.2f} s", "<= 2 s"),
        ("batched generation", f"{100_000 / generate_s:,.0f} trajectories / s", ">= 100,000 / s"),
        (
            "via-point fine-tune, 50 in one batch",
            f"{finetune_s / 50:.3f} s / trajectory",
            "<= 0.05 s",
        ),
    ]
    lines = [
        "# Model speed",
        "",
        f"- Command: `python benches/model_speed.py`; median of {args.repeats} after a warm-up;"
        f" torch threads: {torch.get_num_threads()}.",
        f"- Machine: {os.cpu_count()} logical CPUs; load average (1 min) before / after: "
        f"{load_before:.2f} / {os.getloadavg()[0]:.2f}.",
        "",
        "| what | measured | target |",
        "|---|---|---|",
        *(f"| {what} | {measured} | {target} |" for what, measured, target in rows),
    ]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "model_speed.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
