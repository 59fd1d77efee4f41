"""How closely a skill model reproduces its own demonstrated strokes, per force normalisation.

Records a family's demonstrations (10 per task, as ``cvae-dmp robot`` does), cuts them into
strokes at their inferred outlines, and trains one model per ``ModelConfig.normalise_force``
(model seed 0). For every stroke task it generates the mean-latent stroke at each
demonstration's own start and goal and measures its largest distance from that
demonstration (m, the hand's x, y, z); beside it, the same for the task's mean force (the
demonstrations' mean canonical force, rolled out at each start and goal), which is what a
model conditioned on the task alone can at best give. Reports, over the stroke tasks, the
median, 95th percentile and worst of each task's median distance, and writes the JSON.

    python scripts/stroke_fidelity.py --family mt50 --json results/metaworld/fidelity.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from cvae_dmp.dynamics import inverse_dynamics
from cvae_dmp.model import CVAEDMP
from cvae_dmp.model.config import FORCE_NORMALISATIONS
from cvae_dmp.model.frame import to_canonical
from cvae_dmp.robot.demos import record_many
from cvae_dmp.robot.outline import infer_specs
from cvae_dmp.robot.runner import DEMO_SEED, FAMILY_ENVS, fit_skills, skill_scaling
from cvae_dmp.robot.skills import split_strokes


def distances(model: CVAEDMP) -> dict[str, dict[str, float]]:
    """Per stroke task: the median over its demos of the largest distance (m) of the
    mean-latent stroke (``model``) and of the task's mean force (``mean``) from the demo."""
    strokes, dmp = model.demonstrations, model.dmp
    rows = {}
    for index, name in enumerate(strokes.task_names):
        y = torch.from_numpy(strokes.trajectories[strokes.labels == index])
        start, goal = y[:, 0], y[:, -1]
        generated = model.generate(name, start.numpy(), goal.numpy(), sample=False).positions
        force = inverse_dynamics(to_canonical(y, start, goal, dmp).numpy(), dmp)
        mean = torch.from_numpy(np.broadcast_to(force.mean(0), force.shape).copy())
        tasks = torch.full((len(y),), index)
        frame = model.trajectory_map.frame(start, goal)
        averaged = model.trajectory_map(mean, tasks, start, frame).numpy()
        rows[name] = {
            key: float(
                np.median(np.linalg.norm(path[..., :3] - y.numpy()[..., :3], axis=-1).max(1))
            )
            for key, path in (("model", generated), ("mean", averaged))
        }
    return rows


def summary(values: list[float]) -> dict[str, float]:
    """Median, 95th percentile and worst, in metres."""
    return {
        "median": float(np.median(values)),
        "p95": float(np.percentile(values, 95)),
        "worst": float(np.max(values)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--family", default="mt50", choices=list(FAMILY_ENVS))
    parser.add_argument("--workers", type=int, help="recording processes (default: the cores)")
    parser.add_argument("--json", help="write the result here")
    args = parser.parse_args()
    demos = record_many(
        FAMILY_ENVS[args.family], 10, DEMO_SEED, progress=True, workers=args.workers
    )
    strokes = split_strokes(demos, infer_specs(demos))
    result = {"family": args.family, "strokes": len(strokes), "tasks": len(strokes.task_names)}
    scaling = skill_scaling(args.family)
    for how in FORCE_NORMALISATIONS:
        rows = distances(fit_skills(strokes, scaling=scaling, progress=True, normalise_force=how))
        result[how] = {
            "model": summary([r["model"] for r in rows.values()]),
            "mean": summary([r["mean"] for r in rows.values()]),
            "per_stroke": rows,
        }
        print(how, json.dumps({k: result[how][k] for k in ("model", "mean")}), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
