"""Push success by the angle between the cube-to-goal line and the cube's nearest face normal.

The cube starts axis-aligned, so the angle of the line to the world axes, folded into
[0, 45] degrees, is how far the push runs off the normal of the face it is pushed by. It
trains the env's family model (``cvae-dmp robot`` without ``--model``: model seed
``--model-seed``), runs ``--episodes`` pushes from ``--seed`` and prints one JSON line: the
success per 15-degree band and each failed seed with its angle.

    python scripts/push_angles.py --env push --episodes 200 --seed 1000
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from cvae_dmp.robot.adapters import resolve
from cvae_dmp.robot.episodes import read_scenes
from cvae_dmp.robot.runner import family_of, run_episodes, train_skills

BANDS = ((0, 15), (15, 30), (30, 45))


def line_angle(entries: dict[str, np.ndarray]) -> float:
    """Degrees between a scene's cube-to-goal line and the nearest world axis."""
    line = entries["goal"][:2] - entries["object"][:2]
    angle = float(np.degrees(np.arctan2(line[1], line[0]))) % 90.0
    return min(angle, 90.0 - angle)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="push", choices=["push", "panda-push"])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--model-seed", type=int, default=0)
    args = parser.parse_args()
    model = train_skills(family_of(args.env), model_seed=args.model_seed)
    result = run_episodes(args.env, args.episodes, args.seed, model)
    scenes = read_scenes(*resolve(args.env), args.seed, range(args.episodes))
    angles = np.array([line_angle(scene) for scene in scenes])
    success = np.array([e["success"] for e in result["episodes"]])
    bands = {}
    for low, high in BANDS:
        chosen = (angles >= low) & (angles < high) if high < 45 else angles >= low
        bands[f"{low}-{high}"] = {
            "pushes": int(chosen.sum()),
            "success": float(success[chosen].mean()),
        }
    failed = {
        int(e["seed"]): round(float(a), 1)
        for e, a, ok in zip(result["episodes"], angles, success, strict=True)
        if not ok
    }
    print(
        json.dumps(
            {
                "env": args.env,
                "success_rate": result["success_rate"],
                "bands": bands,
                "failed": failed,
            }
        )
    )


if __name__ == "__main__":
    main()
