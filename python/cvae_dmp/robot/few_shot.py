"""New skills from a few demonstrations: Meta-World's held-out tasks (ML45, ML10).

A model trained on a benchmark's train tasks (:data:`TRAIN_PER_TASK` demonstrations each,
recorded from :data:`~cvae_dmp.robot.runner.DEMO_SEED`) takes each held-out task from
``shots`` demonstrations of its own (recorded from the same seed: other tasks, so never an
evaluated variation): their outlines are found in them
(:func:`~cvae_dmp.robot.outline.infer_specs`), their strokes cut, and the model learns them
with :meth:`~cvae_dmp.model.CVAEDMP.add_tasks`, which leaves the train tasks' generations as
they were. The held-out tasks are then run on the benchmark's protocol (the variations of
``metaworld.MT1(task, seed=S)``, as MT50's), by the same executor.

:func:`few_shot_models` also trains the two references of the comparison: a model from
scratch on the few demonstrations alone, and one from scratch on everything (the train
tasks' demonstrations and the few). ``single-demo``, run on the extended model, replays the
same few demonstrations.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from cvae_dmp.data import Dataset
from cvae_dmp.model import CVAEDMP
from cvae_dmp.robot.adapters import FEW_SHOT, MT50_TASKS, resolve
from cvae_dmp.robot.adapters.metaworld import VARIATIONS
from cvae_dmp.robot.demos import record_many
from cvae_dmp.robot.outline import infer_specs
from cvae_dmp.robot.runner import DEMO_SEED, _check_run, fit_skills, run_tasks, skill_scaling
from cvae_dmp.robot.skills import split_strokes

__all__ = ["TRAIN_PER_TASK", "few_shot_models", "run_few_shot", "strokes_of"]

#: Demonstrations per train task.
TRAIN_PER_TASK = 10


def _check(benchmark: str, shots: int, tasks: Sequence[str] | None) -> tuple[str, ...]:
    """The tasks to evaluate (the held-out ones, then the train tasks of ``tasks``); raise
    ValueError for an unknown benchmark, bad ``shots`` or a task not in the benchmark."""
    if benchmark not in FEW_SHOT:
        raise ValueError(f"benchmark: expected one of {list(FEW_SHOT)}, got {benchmark!r}")
    if isinstance(shots, bool) or not isinstance(shots, int) or not 1 <= shots <= VARIATIONS:
        raise ValueError(
            f"shots: expected an integer in [1, {VARIATIONS}] (the variations a task's "
            f"demonstrations are recorded from), got {shots!r}"
        )
    train, test = FEW_SHOT[benchmark]["train"], FEW_SHOT[benchmark]["test"]
    extra = tuple(dict.fromkeys(tasks or ()))
    unknown = [task for task in extra if task not in train + test]
    if unknown:
        raise ValueError(
            f"tasks: {unknown} not in {benchmark}; its train tasks are {list(train)}, its "
            f"held-out ones {list(test)}"
        )
    return tuple(task for task in MT50_TASKS if task in test or task in extra)


def strokes_of(
    tasks: Sequence[str],
    per_task: int,
    n_steps: int = 100,
    progress: bool = False,
    workers: int | None = None,
) -> Dataset:
    """The strokes (``n_steps`` samples each) of ``per_task`` expert demonstrations of each
    task (from :data:`~cvae_dmp.robot.runner.DEMO_SEED`), cut by the outlines found in them."""
    demos = record_many(tasks, per_task, DEMO_SEED, n_steps, progress=progress, workers=workers)
    return split_strokes(demos, infer_specs(demos))


def few_shot_models(
    benchmark: str,
    shots: int,
    model: CVAEDMP | None = None,
    model_seed: int = 0,
    references: bool = False,
    progress: bool = False,
    workers: int | None = None,
) -> tuple[dict[str, CVAEDMP], dict[str, float]]:
    """The train tasks' model extended by the held-out tasks (and the references).

    Parameters
    ----------
    benchmark : {"ml45", "ml10"}
    shots : int
        Demonstrations per held-out task, 1 to 50.
    model : CVAEDMP, optional
        A model of the train tasks' strokes (not of a held-out task); the held-out tasks'
        are recorded at its length. Trained here on :data:`TRAIN_PER_TASK` demonstrations
        of each by default.
    model_seed : int
        Seed of every model trained here.
    references : bool
        Also train the models from scratch on the few demonstrations alone and on
        everything.
    progress : bool
    workers : int, optional
        Processes that record the demonstrations (None: the cores).

    Returns
    -------
    models : dict of str to CVAEDMP
        ``"extended"``, and with ``references`` ``"scratch-shots"`` and ``"scratch-all"``.
    timing : dict of str to float
        ``train_s`` (the train tasks' model; 0 where given), ``add_s`` (adding the held-out
        tasks), seconds.

    Raises
    ------
    ValueError
        For an unknown benchmark, bad ``shots``, a model that already holds strokes of a
        held-out task, or demonstrations of a held-out task from which no outline is found.
    """
    _check(benchmark, shots, None)
    train, test = FEW_SHOT[benchmark]["train"], FEW_SHOT[benchmark]["test"]
    if model is not None:
        held = [name for name in model.task_names if name.split(":")[0] in test]
        if held:
            raise ValueError(f"model: it already holds strokes of held-out tasks {held}")
    fit = {"scaling": skill_scaling("mt50"), "model_seed": model_seed, "progress": progress}
    timing = {"train_s": 0.0}
    length = 100 if model is None else model.dmp.n_steps
    new = strokes_of(test, shots, length, progress, workers)
    old = model.demonstrations if model is not None else None
    if old is None and (model is None or references):
        old = strokes_of(train, TRAIN_PER_TASK, length, progress, workers)
    if model is None:
        begin = time.perf_counter()
        model = fit_skills(old, **fit)
        timing["train_s"] = time.perf_counter() - begin
    begin = time.perf_counter()
    models = {"extended": model.with_config().add_tasks(new, progress=progress)}
    timing["add_s"] = time.perf_counter() - begin
    if references:
        models["scratch-shots"] = fit_skills(new, **fit)
        models["scratch-all"] = fit_skills(old.joined(new), **fit)
    return models, timing


def run_few_shot(
    benchmark: str,
    methods: Sequence[str],
    shots: int,
    episodes: int,
    seed: int = 0,
    model: CVAEDMP | None = None,
    tasks: Sequence[str] | None = None,
    progress: bool = False,
    model_seed: int = 0,
    workers: int | None = None,
) -> dict[str, dict[str, Any]]:
    """The held-out tasks (and ``tasks`` of the train tasks) run with the extended model.

    Parameters
    ----------
    benchmark : {"ml45", "ml10"}
    methods : sequence of str
        As for :func:`~cvae_dmp.robot.runner.run_group` (``single-demo`` replays the few
        demonstrations on the held-out tasks).
    shots : int
        Demonstrations per held-out task.
    episodes, seed, progress, workers
        As for :func:`~cvae_dmp.robot.runner.run_group`.
    model : CVAEDMP, optional
        The train tasks' model (:func:`few_shot_models`).
    tasks : sequence of str, optional
        Train tasks evaluated too (nothing forgotten), or held-out ones.
    model_seed : int

    Returns
    -------
    dict of str to dict
        Per method, :func:`~cvae_dmp.robot.runner.run_group`'s result with ``env`` the
        benchmark, ``shots`` and the ``train_s`` and ``add_s`` of :func:`few_shot_models`.

    Raises
    ------
    ValueError
        As :func:`few_shot_models`, and for a task not in the benchmark; before any long
        work.
    """
    chosen = _check(benchmark, shots, tasks)
    _check_run(resolve(chosen[0])[0], chosen[0], methods, episodes, seed, None)
    models, timing = few_shot_models(
        benchmark, shots, model, model_seed, progress=progress, workers=workers
    )
    results = run_tasks(
        benchmark,
        chosen,
        methods,
        episodes,
        seed,
        models["extended"],
        None,
        None,
        progress,
        workers,
    )
    return {m: {**r, "shots": shots, **timing} for m, r in results.items()}
