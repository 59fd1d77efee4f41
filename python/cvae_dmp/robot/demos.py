"""The recorder: an environment and an expert policy make a :class:`~cvae_dmp.data.Dataset`.

Each episode runs the expert (by default the adapter's, :meth:`~cvae_dmp.robot.adapters.
Adapter.expert`) in closed loop through the environment's adapter. Per tick it records the
end-effector position (the reset observation first, then after each step where the adapter
says the hand is demonstrated to be: :meth:`~cvae_dmp.robot.adapters.Adapter.demonstrated`,
the observed hand, or Meta-World's setpoint) and the gripper command in [0, 1] (1 closes)
issued from it; the last sample keeps the last command. Where the hand turns
(:meth:`~cvae_dmp.robot.adapters.Adapter.turns`), also its heading about the vertical as
observed (rad, unwrapped): pose paths ``(x, y, z, grip, heading)``. The expert goes on for
:data:`LINGER` ticks after its first success, while the object comes to rest, so the last
stroke learned from a demonstration does not end, and is not timed, at the moment the object
crossed the success radius. The path is resampled in time to ``n_steps`` samples (linear
interpolation over the tick index). Failed episodes are skipped. Each demonstration keeps
its context (:func:`context_sizes`): the positions of the adapter's anchor entries in the
reset observation (``object``, ``goal``; Meta-World's ``object2`` too; where the hand turns,
the headings of ``object`` and ``goal``), the events (each mover's motion onset, the first
grip change) and ``steps``, the number of ticks it took.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

import gymnasium
import numpy as np
from tqdm.auto import tqdm

from cvae_dmp.data import Dataset, resample
from cvae_dmp.robot.adapters import HEADINGS, Adapter, environments, resolve
from cvae_dmp.robot.adapters.base import commanded
from cvae_dmp.robot.episodes import Players
from cvae_dmp.robot.teacher import Policy

__all__ = [
    "DEFAULT_PER_TASK",
    "LINGER",
    "MOVED",
    "REST_SPEED",
    "context_sizes",
    "motion_onset",
    "record",
    "record_many",
    "run_episode",
]

#: Demonstrations per task when ``per_task`` is None.
DEFAULT_PER_TASK = 10
#: Ticks a demonstration goes on after the first success (within the steps limit). Measured
#: with the learned push and the executor's 1.5 cm wait on tuning seeds 1000-1199: 0 ticks
#: 96.5%, 3 ticks 99% on ours, 97% / 96.5% on panda-gym's; MT10 unchanged (99.5% on
#: variations 50000-50019).
LINGER = 3
#: The object counts as moved once it is this far (m) from where it last rested.
MOVED = 0.005
#: The object rests in a tick where it moves less than this (m per tick): a Meta-World peg
#: settling after its reset (0.1-0.5 mm per tick) or an open drawer creeping shut (at most
#: 0.4 mm) rests; a pushed, pulled or lifted object moves 0.7 mm per tick or more.
REST_SPEED = 0.0005


def context_sizes(adapter: Adapter, turns: bool = False) -> dict[str, int]:
    """The context entries a demonstration of ``adapter``'s family keeps, with their sizes:
    each anchor entry at reset (3), where the hand ``turns`` each of
    :data:`~cvae_dmp.robot.adapters.HEADINGS` (1), ``<mover>_moves`` per mover and
    ``grip_changes`` (the fractions of the episode at which they happen, 1 if never), and
    ``steps``."""
    return {
        **{name: 3 for name in adapter.anchors},
        **{name: 1 for name in HEADINGS if turns},
        **{f"{name}_moves": 1 for name in adapter.movers},
        "grip_changes": 1,
        "steps": 1,
    }


def motion_onset(positions: np.ndarray) -> int | None:
    """The tick at which an object starts to move: first seen :data:`MOVED` from where it last
    rested.

    The object rests in a tick where it moves less than :data:`REST_SPEED`; ticks before the
    first such tick (an object falling into place after the reset) do not count. So an object
    that settles or creeps slowly does not "move" until something pushes, pulls or lifts it.

    Parameters
    ----------
    positions : array, shape (T + 1, 3)
        The object's position per tick (the reset first).

    Returns
    -------
    int or None
        The first tick ``t`` whose position is more than :data:`MOVED` from the position at the
        last resting tick before it; None if there is none.
    """
    positions = np.asarray(positions, dtype=np.float64)
    speeds = np.linalg.norm(np.diff(positions, axis=0), axis=1)  # speeds[t - 1]: into tick t
    resting = np.flatnonzero(speeds < REST_SPEED) + 1
    if not resting.size:
        return None
    rest = positions[resting[0]]
    for tick in range(resting[0] + 1, len(positions)):
        if np.linalg.norm(positions[tick] - rest) > MOVED:
            return tick
        if speeds[tick - 1] < REST_SPEED:
            rest = positions[tick]
    return None


def run_episode(
    adapter: Adapter,
    task: str,
    env: gymnasium.Env,
    policy: Policy,
    seed: int,
    index: int = 0,
    linger: int = LINGER,
) -> tuple[np.ndarray, dict[str, np.ndarray], bool]:
    """One closed-loop episode of ``policy`` in ``env``: episode ``index`` of a run with seed
    ``seed`` (:meth:`~cvae_dmp.robot.adapters.Adapter.reset`).

    It ends ``linger`` ticks after the first success (a termination on success is passed
    over: ours and panda-gym's environments step on after it), at the steps limit, on
    truncation, or on a termination before any success.

    Parameters
    ----------
    adapter : Adapter
    task : str
        The task of ``env`` (its steps limit ends the episode).
    env : gymnasium.Env
        Made by ``adapter.make(task)``.
    policy : Policy
        A fresh policy: entries -> (end-effector target (3,), grip in [0, 1]), and where the
        hand turns (:meth:`~cvae_dmp.robot.adapters.Adapter.turns`), its heading (rad).
    seed, index : int
    linger : int
        Ticks recorded after the first success, at least 0.

    Returns
    -------
    path : ndarray, shape (T + 1, 4) or (T + 1, 5)
        ``(x, y, z, grip)`` per tick: the end effector (observed at reset, then
        :meth:`~cvae_dmp.robot.adapters.Adapter.demonstrated`) and the grip
        commanded from it (the last sample repeats the last command); where the hand turns,
        also its heading observed after the tick (rad, unwrapped).
    context : dict of str to ndarray
        :func:`context_sizes`: each anchor entry (3,) of the reset observation (and where
        the hand turns, each heading entry (1,)),
        ``<mover>_moves`` (1,) the fraction of the episode at which the mover started to
        move (the tick before :func:`motion_onset`; 1 if it never moved: the moment of the
        contact of a push or the lift of a grasp), ``grip_changes`` (1,) the fraction of the
        tick before the gripper command first changed (1 if never), ``steps`` (1,) = T.
    success : bool
        Whether the episode succeeded at some tick.

    Raises
    ------
    ValueError
        For ``linger < 0``.
    """
    if linger < 0:
        raise ValueError(f"linger: expected >= 0, got {linger}")
    obs, info = adapter.reset(env, task, seed, index)
    entries = adapter.read(obs)
    turns = adapter.turns(task)
    kept = (*adapter.anchors, *(HEADINGS if turns else ()))
    context = {name: entries[name] for name in kept}
    positions, grips = [commanded(entries)], []
    headings = [float(entries["ee_heading"][0])] if turns else []
    movers = {name: [entries[name]] for name in adapter.movers}
    limit = adapter.max_steps(task)
    since = 0 if adapter.success(info) else None  # ticks since the first success
    while len(grips) < limit and (since is None or since < linger):
        command = policy(entries)
        target, grip = command[0], command[1]
        grips.append(float(np.clip(grip, 0.0, 1.0)))
        obs, _, terminated, truncated, info = env.step(adapter.action(entries, *command))
        before, entries = entries, adapter.read(obs)
        positions.append(adapter.demonstrated(before, target, entries))
        if turns:
            headings.append(float(entries["ee_heading"][0]))
        for name, track in movers.items():
            track.append(entries[name])
        if since is not None:
            since += 1
        elif adapter.success(info):
            since = 0
        if truncated or (terminated and since is None):
            break
    grips.append(grips[-1] if grips else 0.0)
    path = np.column_stack([np.array(positions), np.array(grips), *[np.unwrap(headings)] * turns])
    ticks = len(positions) - 1
    for name, track in movers.items():
        onset = motion_onset(np.array(track))
        moves = 1.0 if onset is None else (onset - 1) / max(ticks, 1)
        context[f"{name}_moves"] = np.array([moves])
    changed = np.flatnonzero(np.array(grips) != grips[0])
    change = (changed[0] - 1) / max(ticks, 1) if changed.size else 1.0
    context["grip_changes"] = np.array([max(change, 0.0)])
    context["steps"] = np.array([float(ticks)])
    return path, context, since is not None


def record(
    env_name: str,
    per_task: int | None,
    seed: int,
    n_steps: int = 100,
    policy: Callable[[str], Policy] | None = None,
    progress: bool = False,
    linger: int = LINGER,
) -> Dataset:
    """Successful expert demonstrations of one environment.

    Episodes ``0, 1, ...`` of a run with seed ``seed`` (seeds ``seed, seed + 1, ...``; the
    variations of Meta-World's ``MT1(task, seed)``), each in a fresh environment unless the
    adapter reuses one, run until ``per_task`` have succeeded, at most
    ``2 * per_task + 10`` of them (at most 50 on Meta-World); failures are skipped with a
    warning that counts them.

    Parameters
    ----------
    env_name : str
        An env name of :func:`cvae_dmp.robot.adapters.resolve` (``"push"``,
        ``"panda-pick-place"``, ...).
    per_task : int or None
        Demonstrations wanted (:data:`DEFAULT_PER_TASK` for None), at least 1.
    seed : int
        The first episode's seed.
    n_steps : int
        Samples per demonstration (L), at least 2.
    policy : callable, optional
        ``policy(task)`` returns a fresh expert for one episode; by default the adapter's
        (:meth:`~cvae_dmp.robot.adapters.Adapter.expert`: the scripted teacher, or
        Meta-World's experts).
    progress : bool
        Show a progress bar.
    linger : int
        Ticks recorded after each episode's first success (:func:`run_episode`).

    Returns
    -------
    Dataset
        ``trajectories`` (B, n_steps, 4) of ``(x, y, z, grip)`` in metres and [0, 1]
        (where the hand turns, (B, n_steps, 5) with its heading in radians),
        one task named by the env's task (``"reach"``, ``"push"``, ``"pick_place"``),
        ``context`` of :func:`context_sizes` (B, k) each.
        B = ``per_task`` unless the tries ran out (then fewer, with a warning).

    Raises
    ------
    ValueError
        For an unknown env name, ``per_task < 1``, ``n_steps < 2``, ``linger < 0``, or if no
        episode succeeds.
    """
    adapter, task = resolve(env_name)
    wanted = DEFAULT_PER_TASK if per_task is None else int(per_task)
    if wanted < 1:
        raise ValueError(f"per_task: expected >= 1, got {per_task}")
    if n_steps < 2:
        raise ValueError(f"n_steps: expected >= 2, got {n_steps}")
    if linger < 0:
        raise ValueError(f"linger: expected >= 0, got {linger}")
    make_policy = adapter.expert if policy is None else policy
    tries = 2 * wanted + 10
    if adapter.max_episodes is not None:
        tries = min(tries, adapter.max_episodes)
    paths, contexts, failed = [], [], []
    bar = tqdm(total=wanted, desc=f"demos {env_name}", disable=not progress, leave=False)
    with environments(adapter, task) as environment:
        for index in range(tries):
            if len(paths) == wanted:
                break
            path, context, success = run_episode(
                adapter, task, environment(), make_policy(task), seed, index, linger
            )
            if not success:
                failed.append(index)
                continue
            paths.append(resample(path, n_steps, by="index"))
            contexts.append(context)
            bar.update()
    bar.close()
    if not paths:
        raise ValueError(
            f"{env_name}: no successful episode in episodes 0..{tries - 1} of seed {seed}: "
            "nothing to record"
        )
    if failed:
        warnings.warn(
            f"{env_name}: skipped {len(failed)} failed episodes ({failed} of seed {seed}); "
            f"recorded {len(paths)} of {wanted}",
            stacklevel=2,
        )
    context = {name: np.stack([c[name] for c in contexts]) for name in contexts[0]}
    return Dataset(np.stack(paths), np.zeros(len(paths), dtype=np.int64), (task,), context)


def record_many(
    env_names: Sequence[str],
    per_task: int | None,
    seed: int,
    n_steps: int = 100,
    policy: Callable[[str], Policy] | None = None,
    progress: bool = False,
    linger: int = LINGER,
    workers: int | None = 1,
) -> Dataset:
    """Demonstrations of several environments in one data set, one task per environment.

    Parameters
    ----------
    env_names : sequence of str
        Env names whose tasks differ (e.g. ``["reach", "push", "pick_place"]`` or
        ``["panda-reach", "panda-push"]``); each is recorded by :func:`record` from
        ``seed``.
    per_task, seed, n_steps, policy, progress, linger
        As for :func:`record`.
    workers : int, optional
        Record the environments in this many processes (:class:`~cvae_dmp.robot.episodes.
        Players`; None: the cores), with the data of a serial run; a ``policy`` given is
        run here, serially.

    Returns
    -------
    Dataset
        The demonstrations in the order of ``env_names``, tasks named by task
        (``"reach"``, ``"push"``, ``"pick_place"``), with the context entries that every
        environment's demonstrations have.

    Raises
    ------
    ValueError
        For no env names, an unknown one, two of the same task, envs where the hand turns
        beside envs where it does not, or as :func:`record`.
    """
    if isinstance(env_names, str) or not env_names:
        raise ValueError(f"env_names: expected a non-empty sequence of names, got {env_names!r}")
    resolved = [resolve(name) for name in env_names]
    tasks = [task for _, task in resolved]
    if len(set(tasks)) != len(tasks):
        raise ValueError(f"env_names: {list(env_names)} repeat a task ({tasks})")
    turning = [
        n for n, (adapter, task) in zip(env_names, resolved, strict=True) if adapter.turns(task)
    ]
    if turning and len(turning) < len(env_names):
        raise ValueError(
            f"env_names: the hand turns in {turning} and not in the others of "
            f"{list(env_names)}: pose and position demonstrations are recorded apart"
        )
    if policy is not None:
        parts = [
            record(name, per_task, seed, n_steps, policy, progress, linger) for name in env_names
        ]
    else:
        jobs = [(name, per_task, seed, n_steps, None, False, linger) for name in env_names]
        with Players(workers) as players:
            ready = players.each(record, jobs)
            parts = list(tqdm(ready, total=len(jobs), desc="demos", disable=not progress))
    shared = [name for name in parts[0].context if all(name in part.context for part in parts)]
    return Dataset(
        np.concatenate([part.trajectories for part in parts]),
        np.concatenate([np.full(len(part), k, dtype=np.int64) for k, part in enumerate(parts)]),
        tuple(tasks),
        {name: np.concatenate([part.context[name] for part in parts]) for name in shared},
    )
