"""Run seeded episodes of a task with the CVAE-DMP planner, collect metrics, render.

Episode ``i`` of a run with seed ``S`` resets its environment with seed ``S + i``. All
episodes are first reset to read their scenes, planned in one batched model call, then
executed in closed loop, each in a fresh environment reset with its seed: PyBullet keeps
contact and solver state across resets, so an episode then runs the same alone as within
a run.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from tqdm.auto import tqdm

from cvae_dmp.data import Dataset
from cvae_dmp.model import CVAEDMP, ModelConfig
from cvae_dmp.robot import ENV_IDS
from cvae_dmp.robot.panda import PANDA_IDS, make_panda, scene_of, to_action
from cvae_dmp.robot.planner import Plan, Planner, Scene, Settings

__all__ = ["ENVS", "EnvSpec", "run_episodes", "summary_figure", "train_model"]

TRAIN_DIGITS = ("1", "2", "3", "7")


@dataclass(frozen=True)
class EnvSpec:
    """A benchmark environment.

    Attributes
    ----------
    gym_id : str
        The gymnasium id.
    kind : {"reach", "push", "pick_place"}
        The planner's task.
    settings : dict
        Changes to the planner's :class:`Settings` (panda-gym allows 50 ticks an episode,
        so its motions run faster and the arm may lag farther behind the approach; the
        push height raised near the end of the reach, made for our env's IK, lost episodes
        there and is off; its arm is commanded out to 0.81 m from the base, where ours
        lets the hand dip).
    """

    gym_id: str
    kind: str
    settings: dict[str, Any] = field(default_factory=dict)


ENVS: dict[str, EnvSpec] = {
    **{name: EnvSpec(gym_id, name) for name, (gym_id, _, _) in ENV_IDS.items()},
    "panda-reach": EnvSpec(PANDA_IDS["panda-reach"], "reach", {"dmp_steps": 5}),
    "panda-push": EnvSpec(
        PANDA_IDS["panda-push"],
        "push",
        {
            "dmp_steps": 12,
            "lag": 0.06,
            "push_steps": 3,
            "push_lag": 0.015,
            "edge_raise": 0.0,
            "reach": 0.81,
        },
    ),
}


def train_model(seed: int = 0, progress: bool = False) -> CVAEDMP:
    """A CVAE-DMP trained on the built-in digits 1, 2, 3 and 7.

    Parameters
    ----------
    seed : int
        Seed of the data and of the model.
    progress : bool
        Show the training progress bar.

    Returns
    -------
    CVAEDMP
    """
    dataset = Dataset.builtin(digits=TRAIN_DIGITS, seed=seed)
    return CVAEDMP(ModelConfig(seed=seed)).fit(dataset, progress=progress)


def _make(spec: EnvSpec, render: bool) -> gymnasium.Env:
    if spec.gym_id.startswith("Panda"):
        return make_panda(spec.gym_id)
    return gymnasium.make(spec.gym_id, render_mode="rgb_array" if render else None)


def _distance(obs: dict[str, Any]) -> float:
    return float(np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"]))


def run_episodes(
    env: str,
    episodes: int,
    seed: int = 0,
    model: CVAEDMP | None = None,
    render_dir: str | Path | None = None,
    shapes: dict[str, str] | None = None,
    frame_every: int = 2,
    progress: bool = False,
) -> dict[str, Any]:
    """Success rate and per-episode metrics of ``episodes`` seeded episodes.

    Parameters
    ----------
    env : str
        A key of :data:`ENVS`: ``reach``, ``push``, ``pick_place``, ``panda-reach``,
        ``panda-push``.
    episodes : int
        Number of episodes (seeds ``seed .. seed + episodes - 1``).
    seed : int
    model : CVAEDMP, optional
        A trained 2-D model; :func:`train_model` (``seed``) by default.
    render_dir : str or Path, optional
        Write PNG frames of the first episode (every ``frame_every`` ticks) and
        ``summary.png``, the executed paths of all episodes, there.
    shapes : dict, optional
        The planner's shapes (see :class:`Planner`).
    frame_every : int
    progress : bool
        Show tqdm progress bars (training, episodes with the running success rate).

    Returns
    -------
    dict
        ``success_rate``, ``mean_steps`` (ticks until success or the time limit),
        ``final_error`` (mean final distance of achieved to desired goal, metres),
        ``episodes`` (``seed``, ``success``, ``steps``, ``final_error``, ``shapes``,
        ``realignments``), ``env``, ``gym_id``, ``seconds``.
    """
    if env not in ENVS:
        raise ValueError(f"env: expected one of {sorted(ENVS)}, got {env!r}")
    if episodes < 1:
        raise ValueError(f"episodes: expected >= 1, got {episodes}")
    begin = time.perf_counter()
    spec = ENVS[env]
    model = train_model(seed, progress=progress) if model is None else model
    planner = Planner(model, shapes=shapes, settings=replace(Settings(), **spec.settings))
    seeds = [seed + i for i in range(episodes)]
    environment = _make(spec, False)
    try:
        scenes = [scene_of(environment.reset(seed=s)[0], environment) for s in seeds]
    finally:
        environment.close()
    plans = planner.plan(spec.kind, scenes)
    records, paths = [], []
    out = None if render_dir is None else Path(render_dir)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    bar = tqdm(
        zip(seeds, plans, strict=True),
        total=episodes,
        desc=f"robot {env}",
        disable=not progress,
        leave=False,
    )
    successes = 0
    for index, (s, plan) in enumerate(bar):
        frames = out if index == 0 else None
        record, path = _run_episode(spec, planner, plan, s, frames, frame_every)
        records.append(record)
        paths.append(path)
        successes += record["success"]
        bar.set_postfix(success=f"{successes / (index + 1):.3f}")
    if out is not None:
        summary_figure(paths, spec.kind, out / "summary.png", title=f"{env}: {spec.gym_id}")
    return {
        "env": env,
        "gym_id": spec.gym_id,
        "seed": seed,
        "success_rate": successes / episodes,
        "mean_steps": float(np.mean([r["steps"] for r in records])),
        "final_error": float(np.mean([r["final_error"] for r in records])),
        "seconds": time.perf_counter() - begin,
        "episodes": records,
    }


def _run_episode(
    spec: EnvSpec,
    planner: Planner,
    plan: Plan,
    seed: int,
    frames: Path | None,
    frame_every: int,
) -> tuple[dict[str, Any], tuple[Scene, np.ndarray, np.ndarray]]:
    """One closed-loop episode in a fresh environment reset with ``seed``.

    Returns
    -------
    record : dict
        ``seed``, ``success``, ``steps``, ``final_error``, ``shapes``, ``realignments``.
    path : (Scene, ndarray (T, 3), ndarray (3,))
        The start scene, the end-effector path and the final cube position.
    """
    environment = _make(spec, frames is not None)
    try:
        obs, info = environment.reset(seed=seed)
        scene = scene_of(obs, environment)
        controller = planner.controller(plan, scene)
        size = environment.action_space.shape[0]
        steps, done = 0, bool(info.get("is_success", False))
        while not done:
            if frames is not None and steps % frame_every == 0:
                _save_frame(environment.render(), frames / f"frame_{steps:03d}.png")
            now = scene_of(obs, environment)
            target, open_fingers = controller(now.ee, now.obj, now.goal)
            velocity = np.asarray(obs["observation"][3:6], dtype=np.float64)
            action = to_action(target, now.ee, open_fingers, size, velocity)
            obs, _, terminated, truncated, info = environment.step(action)
            steps += 1
            done = terminated or truncated
        final = scene_of(obs, environment)
    finally:
        environment.close()
    record = {
        "seed": seed,
        "success": bool(info["is_success"]),
        "steps": steps,
        "final_error": _distance(obs),
        "shapes": [stroke.shape for stroke in plan.strokes],
        "realignments": controller.realignments,
    }
    return record, (scene, np.array([*controller.path, final.ee]), final.obj)


def _save_frame(image: np.ndarray | None, path: Path) -> None:
    import matplotlib.pyplot as plt

    if image is not None:
        plt.imsave(path, np.ascontiguousarray(image[:, :, :3]))


def summary_figure(
    paths: list[tuple[Any, np.ndarray, np.ndarray]],
    kind: str,
    path: str | Path,
    title: str = "",
    limit: int = 12,
) -> None:
    """Top view of executed end-effector paths, with cube starts, ends and goals.

    Parameters
    ----------
    paths : list of (Scene, ndarray (T, 3), ndarray (3,))
        Per episode: its start scene, the end-effector path and the final cube position.
    kind : str
        The task (reach plots no cube ends).
    path : str or Path
        Where to write the PNG.
    title : str
    limit : int
        At most this many episodes are drawn.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(4.2, 4.2), dpi=110)
    colours = plt.cm.tab10(np.arange(limit) % 10)
    for colour, (scene, ee, cube) in zip(colours, paths[:limit], strict=False):
        axis.plot(ee[:, 0], ee[:, 1], color=colour, lw=1.2)
        axis.plot(*scene.ee[:2], "o", color=colour, ms=3)
        if kind != "reach":
            axis.plot(*scene.obj[:2], "s", color=colour, ms=6, mfc="none")
            axis.plot(*cube[:2], "s", color=colour, ms=6, alpha=0.6)
        axis.plot(*scene.goal[:2], "*", color=colour, ms=9)
    axis.set_aspect("equal")
    axis.set_xlabel("x (m)")
    axis.set_ylabel("y (m)")
    note = "o start, * goal" + ("" if kind == "reach" else ", open square cube start, filled end")
    axis.set_title(f"{title}\n{note}", fontsize=8)
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)
