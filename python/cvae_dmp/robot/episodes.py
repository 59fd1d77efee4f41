"""Closed-loop episodes, played in this process or in worker processes with the same results.

An :class:`Episode` says everything one episode needs: the adapter and task, which episode
of which run (:meth:`~cvae_dmp.robot.adapters.Adapter.reset`), and the controller: the
planned strokes with their skill and scene (played by the
:class:`~cvae_dmp.robot.executor.Executor`), or none (the adapter's expert). An episode
depends on nothing else (a fresh environment, or one the adapter reuses because its episodes
depend on their variation alone), so :class:`Players` can hand episodes to worker processes
in any grouping and give back what a serial run gives. An episode that keeps camera frames
always plays in a worker process: a process that has loaded MuJoCo's EGL crashes when torch
later imports triton.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
from tqdm.auto import tqdm

from cvae_dmp.robot.adapters import Adapter, environments
from cvae_dmp.robot.executor import Executor
from cvae_dmp.robot.skills import Entries, Plan, Skill

__all__ = ["Episode", "Outcome", "Players", "play", "read_scenes"]

#: Entries -> (target (3,), grip), or (target, grip, heading) where the hand turns.
Controller = Callable[
    [dict[str, np.ndarray]], tuple[np.ndarray, float] | tuple[np.ndarray, float, float]
]


@dataclass(frozen=True)
class Episode:
    """One episode to play.

    Attributes
    ----------
    adapter : Adapter
    task : str
    seed, index : int
        Episode ``index`` of a run with seed ``seed``.
    plan : Plan or None
        The planned strokes (one scene's); None for the adapter's expert.
    skill : Skill or None
        The skill the plan is of.
    scene : mapping or None
        The observation entries the plan was made for.
    frames : bool
        Whether to keep a camera frame per tick.
    """

    adapter: Adapter
    task: str
    seed: int
    index: int
    plan: Plan | None = None
    skill: Skill | None = None
    scene: Entries | None = None
    frames: bool = False

    def controller(self) -> Controller:
        """A fresh controller: the executor of the plan, or the expert."""
        if self.plan is None or self.skill is None or self.scene is None:
            return self.adapter.expert(self.task)
        return Executor(
            self.plan.episode(0),
            self.skill,
            self.scene,
            self.plan.ends,
            workspace=self.adapter.workspace,
        )


@dataclass(frozen=True)
class Outcome:
    """What an episode gave.

    Attributes
    ----------
    record : dict
        ``seed`` (the run's seed plus the index: the episode's seed where the adapter seeds
        episodes so), ``index``, ``success``, ``steps`` (ticks until success or the limit),
        ``final_error`` (the adapter's goal distance, m), ``collision`` (whether the arm or
        its object touched an obstacle: :meth:`~cvae_dmp.robot.adapters.Adapter.collided`).
    path : ndarray, shape (T + 1, 3) or (T + 1, 4)
        The end effector per tick, and where the hand turns its heading (rad) as a fourth
        column.
    frames : list of ndarray, shape (H, W, 3)
        A camera frame per tick where asked for, else empty.
    """

    record: dict[str, Any]
    path: np.ndarray
    frames: list[np.ndarray]


def play(episode: Episode, env: gymnasium.Env) -> Outcome:
    """Play ``episode`` in ``env`` (made by ``episode.adapter.make(episode.task)``, with
    ``render`` where frames are kept)."""
    adapter, task = episode.adapter, episode.task
    controller = episode.controller()
    obs, info = adapter.reset(env, task, episode.seed, episode.index)
    entries = adapter.read(obs)
    path, steps, frames = [_pose(entries)], 0, []
    if episode.frames:
        frames.append(np.asarray(env.render())[..., :3].copy())
    done = adapter.success(info)
    collision = adapter.collided(info)
    while not done:
        obs, _, terminated, truncated, info = env.step(
            adapter.action(entries, *controller(entries))
        )
        entries = adapter.read(obs)
        path.append(_pose(entries))
        if episode.frames:
            frames.append(np.asarray(env.render())[..., :3].copy())
        steps += 1
        done = terminated or truncated
        collision = collision or adapter.collided(info)
    record = {
        "seed": episode.seed + episode.index,
        "index": episode.index,
        "success": bool(adapter.success(info)),
        "steps": steps,
        "final_error": adapter.goal_distance(obs, info),
        "collision": collision,
    }
    return Outcome(record, np.array(path), frames)


def _pose(entries: Entries) -> np.ndarray:
    """The end effector (3,), with the hand's heading where it turns (4,)."""
    if "ee_heading" in entries:
        return np.append(entries["ee"], entries["ee_heading"][0])
    return np.asarray(entries["ee"], dtype=np.float64)


def read_scenes(
    adapter: Adapter, task: str, seed: int, indices: Sequence[int]
) -> list[dict[str, np.ndarray]]:
    """The observation entries (:meth:`~cvae_dmp.robot.adapters.Adapter.read`) of the reset
    of episodes ``indices`` of a run with seed ``seed``."""
    with environments(adapter, task) as environment:
        return [adapter.read(adapter.reset(environment(), task, seed, i)[0]) for i in indices]


def _play_all(episodes: Sequence[Episode]) -> list[Outcome]:
    """Play episodes of one task in order, in the environments the adapter allows."""
    outcomes = []
    with environments(episodes[0].adapter, episodes[0].task) as environment:
        for episode in episodes:
            if episode.frames:
                with environments(episode.adapter, episode.task, render=True) as rendered:
                    outcomes.append(play(episode, rendered()))
            else:
                outcomes.append(play(episode, environment()))
    return outcomes


class Players:
    """Plays episodes serially (``workers == 1``) or in ``workers`` processes; a context
    manager that shuts its processes down.

    Parameters
    ----------
    workers : int, optional
        At least 1; the machine's cores by default.

    Raises
    ------
    ValueError
        For ``workers < 1``.
    """

    def __init__(self, workers: int | None = None) -> None:
        workers = (os.cpu_count() or 1) if workers is None else workers
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers: expected an integer >= 1, got {workers!r}")
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> Players:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None

    def _processes(self) -> ProcessPoolExecutor:
        """The worker processes (``workers`` of them, at least one), started once."""
        if self._pool is None:
            context = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(self.workers, mp_context=context)
        return self._pool

    def _chunks(self, items: Sequence[Any]) -> Iterator[Sequence[Any]]:
        """Consecutive runs of a few items each (several per worker, for the progress)."""
        size = max(1, -(-len(items) // (4 * self.workers)))
        for begin in range(0, len(items), size):
            yield items[begin : begin + size]

    def _map(
        self, function: Callable[..., Any], chunks: list[tuple], away: Sequence[bool] = ()
    ) -> Iterator[Any]:
        """``function(*chunk)`` of each chunk, in order: here (one worker), or in the worker
        processes; the chunks marked in ``away`` in a worker process always."""
        away = list(away) or [False] * len(chunks)
        here = self.workers == 1 or len(chunks) == 1
        futures = [
            None if here and not far else self._processes().submit(function, *chunk)
            for chunk, far in zip(chunks, away, strict=True)
        ]
        for chunk, future in zip(chunks, futures, strict=True):
            yield function(*chunk) if future is None else future.result()

    def each(self, function: Callable[..., Any], arguments: Sequence[tuple]) -> Iterator[Any]:
        """``function(*args)`` for each ``args`` of ``arguments``, in their order, each call a
        job of its own (in the worker processes where there are several: ``function`` and its
        arguments must then pickle); yielded as they are ready, in order."""
        yield from self._map(function, list(arguments))

    def scenes(
        self, adapter: Adapter, task: str, seed: int, episodes: int
    ) -> list[dict[str, np.ndarray]]:
        """:func:`read_scenes` of episodes ``0 .. episodes - 1``."""
        chunks = [(adapter, task, seed, c) for c in self._chunks(range(episodes))]
        return [scene for part in self._map(read_scenes, chunks) for scene in part]

    def play(
        self, episodes: Sequence[Episode], progress: bool = False, desc: str = "episodes"
    ) -> list[Outcome]:
        """The outcomes of ``episodes`` (all of one task), in their order.

        A progress bar (with the running success rate) where ``progress``.
        """
        bar = tqdm(total=len(episodes), desc=desc, disable=not progress, leave=False)
        outcomes: list[Outcome] = []

        def update(done: list[Outcome]) -> None:
            outcomes.extend(done)
            bar.update(len(done))
            bar.set_postfix(success=f"{np.mean([o.record['success'] for o in outcomes]):.3f}")

        chunks = [(c,) for c in self._chunks(episodes)]
        rendered = [any(e.frames for e in chunk) for (chunk,) in chunks]
        try:
            for done in self._map(_play_all, chunks, rendered):
                update(done)
        finally:
            bar.close()
        return outcomes
