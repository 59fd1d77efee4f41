"""Success rates of the scripted teacher, one fresh environment per seeded episode.

Usage: python scripts/teacher_rates.py [--seed 0] [--episodes 100] [--env ENV ...]
Prints one JSON line per environment: successes, episodes, mean and max steps, failed seeds;
for a push, also the fraction of the successful episodes whose push is clean: the cube
starts to move (the tick before :func:`~cvae_dmp.robot.demos.motion_onset`) only once the
hand is down, at most ``CLEAN`` above push height, and from then on the hand never rises
more than ``CLEAN`` above it (no lift and re-approach). An episode that
succeeds without moving the cube counts as clean.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from cvae_dmp.robot.adapters import ENV_NAMES, resolve
from cvae_dmp.robot.demos import motion_onset, run_episode
from cvae_dmp.robot.teacher import Geometry, Policy, teacher_policy

#: How far above push height (m) the hand may be once the cube moves.
CLEAN = 0.01


def _recording(policy: Policy) -> tuple[Policy, list[np.ndarray], list[np.ndarray]]:
    """``policy`` wrapped to keep the end effector and cube it is shown, tick by tick."""
    hands, cubes = [], []

    def recorded(entries: dict[str, np.ndarray]) -> tuple[np.ndarray, float]:
        hands.append(entries["ee"])
        cubes.append(entries["object"])
        return policy(entries)

    return recorded, hands, cubes


def clean_push(hands: np.ndarray, cubes: np.ndarray, geometry: Geometry) -> bool:
    """Whether an episode's hand positions (T, 3) and cube positions (T, 3) push cleanly."""
    onset = motion_onset(cubes)
    if onset is None:
        return True
    height = cubes[0, 2] + geometry.push_height + CLEAN
    return bool(hands[max(onset - 1, 0) :, 2].max() <= height)


def rates(env_name: str, seed: int, episodes: int) -> dict:
    """The teacher's record on seeds ``seed .. seed + episodes - 1`` of one environment."""
    adapter, task = resolve(env_name)
    steps, failed, clean = [], [], []
    for episode_seed in range(seed, seed + episodes):
        env = adapter.make(task)
        policy, hands, cubes = _recording(teacher_policy(task))
        try:
            path, _, success = run_episode(adapter, task, env, policy, episode_seed)
        finally:
            env.close()
        steps.append(len(path) - 1)
        if not success:
            failed.append(episode_seed)
        elif task == "push":
            # an episode that succeeds at reset shows no cube and counts as clean
            clean.append(not cubes or clean_push(np.array(hands), np.array(cubes), Geometry()))
    record = {
        "env": env_name,
        "seeds": f"{seed}-{seed + episodes - 1}",
        "successes": episodes - len(failed),
        "episodes": episodes,
        "mean_steps": round(float(np.mean(steps)), 1),
        "max_steps": int(max(steps)),
        "failed_seeds": failed,
    }
    if task == "push":
        record["clean_pushes"] = f"{sum(clean)}/{len(clean)}"
    return record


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
