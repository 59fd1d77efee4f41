"""The scripted teachers on ``cvae_dmp/PickPlaceRotate-v0``: the one that turns the hand, and
pick and place's, which does not (what the turn is worth).

    python scripts/rotate_teacher.py --episodes 200 --seed 1000
"""

from __future__ import annotations

import argparse

import gymnasium
import numpy as np
from cvae_dmp.robot.adapters.table import TableAdapter
from cvae_dmp.robot.teacher import teacher_policy

TEACHERS = ("pick_place_rotate", "pick_place")


def episode(env: gymnasium.Env, adapter: TableAdapter, task: str, seed: int) -> tuple[bool, int]:
    """Success and steps of the teacher of ``task`` on the episode of ``seed``."""
    obs, info = env.reset(seed=seed)
    policy, done, steps = teacher_policy(task), info["is_success"], 0
    while not done:
        entries = adapter.read(obs)
        obs, _, terminated, truncated, info = env.step(adapter.action(entries, *policy(entries)))
        steps, done = steps + 1, terminated or truncated
    return bool(info["is_success"]), steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1000)
    args = parser.parse_args()
    adapter = TableAdapter()
    env = gymnasium.make("cvae_dmp/PickPlaceRotate-v0")
    try:
        for task in TEACHERS:
            runs = [episode(env, adapter, task, args.seed + i) for i in range(args.episodes)]
            success = np.array([ok for ok, _ in runs])
            steps = np.array([n for _, n in runs])
            print(
                f"{task} teacher: {success.mean():.1%} of {args.episodes} "
                f"(seeds {args.seed}-{args.seed + args.episodes - 1}), "
                f"mean steps {steps.mean():.1f}"
            )
    finally:
        env.close()


if __name__ == "__main__":
    main()
