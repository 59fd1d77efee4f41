"""Success rates of the scripted teacher, one fresh environment per seeded episode.

Usage: python scripts/teacher_rates.py [--seed 0] [--episodes 100] [--env ENV ...]
Prints one JSON line per environment: successes, episodes, mean and max steps, failed seeds.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from cvae_dmp.robot.adapters import ENV_NAMES, resolve
from cvae_dmp.robot.demos import run_episode
from cvae_dmp.robot.teacher import teacher_policy


def rates(env_name: str, seed: int, episodes: int) -> dict:
    """The teacher's record on seeds ``seed .. seed + episodes - 1`` of one environment."""
    adapter, task = resolve(env_name)
    steps, failed = [], []
    for episode_seed in range(seed, seed + episodes):
        env = adapter.make(task)
        try:
            path, _, success = run_episode(adapter, task, env, teacher_policy(task), episode_seed)
        finally:
            env.close()
        steps.append(len(path) - 1)
        if not success:
            failed.append(episode_seed)
    return {
        "env": env_name,
        "seeds": f"{seed}-{seed + episodes - 1}",
        "successes": episodes - len(failed),
        "episodes": episodes,
        "mean_steps": round(float(np.mean(steps)), 1),
        "max_steps": int(max(steps)),
        "failed_seeds": failed,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--env", action="append", help=f"default: all of {ENV_NAMES}")
    args = parser.parse_args()
    for name in args.env or ENV_NAMES:
        print(json.dumps(rates(name, args.seed, args.episodes)), flush=True)


if __name__ == "__main__":
    main()
