"""Measures the spread ratio on data of little and of much variety, with and without the
spread that fits the data (``augment_spread``, ``calibrate_prior``), and writes a table.

    python benches/spread_ratio.py [--out benches/results] [--seed 1]

Data: the built-in digits 1 2 3 7 (20 demos each), and "near-identical" sets made from the
first built-in demo of each digit: 7 copies each, bent by ``size * sin(pi t)`` with a
standard-normal direction and ``size`` 0.002 or 0.02 (the demos differ by about that).
The ratio is :func:`cvae_dmp.evaluation.spread_ratio` (10 samples per demo); the model's
calibration draws its own latents, so the ratio is measured on other samples.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
from cvae_dmp import CVAEDMP, Dataset
from cvae_dmp.evaluation import spread_ratio
from cvae_dmp.model import ModelConfig

TASKS = ("1", "2", "3", "7")


def near_identical(size: float, seed: int, copies: int = 7) -> Dataset:
    """``copies`` bent copies of the first built-in demo of each digit of :data:`TASKS`."""
    base = Dataset.builtin(digits=TASKS, n_per_task=1)
    rng = np.random.default_rng(seed)
    bend = np.sin(np.pi * np.linspace(0.0, 1.0, base.n_steps))[:, None]
    demos = [
        y + size * bend * rng.standard_normal(2) for y in base.trajectories for _ in range(copies)
    ]
    return Dataset(np.array(demos), np.repeat(base.labels, copies), base.task_names)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benches/results")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    sets = {
        "built-in digits (20 demos)": Dataset.builtin(digits=TASKS),
        "near-identical, 0.002 (7 demos)": near_identical(0.002, args.seed),
        "near-identical, 0.02 (7 demos)": near_identical(0.02, args.seed),
    }
    configs = {
        "fixed k (augment_spread=None, calibrate_prior=False)": replace(
            ModelConfig(), augment_spread=None, calibrate_prior=False
        ),
        "default (augment_spread=0.5, calibrate_prior=True)": ModelConfig(),
    }
    lines = [
        "# Spread ratio",
        "",
        f"- Command: `python benches/spread_ratio.py --seed {args.seed}`.",
        "",
        "| data | model | " + " | ".join(f"task {t}" for t in TASKS) + " |",
        "|---|---|" + "---|" * len(TASKS),
    ]
    for data_name, data in sets.items():
        for config_name, config in configs.items():
            model = CVAEDMP(config).fit(data, progress=False)
            ratios = [spread_ratio(model, data, task) for task in TASKS]
            cells = " | ".join(f"{r:.2f}" for r in ratios)
            lines.append(f"| {data_name} | {config_name} | {cells} |")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "spread_ratio.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
