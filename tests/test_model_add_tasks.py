"""CVAEDMP.add_tasks: new tasks learned into a trained model, the known ones left as they were."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from cvae_dmp import CVAEDMP, Dataset
from cvae_dmp.dynamics import inverse_dynamics
from cvae_dmp.errors import ArgumentTypeError, DataError
from cvae_dmp.model import ModelConfig
from cvae_dmp.model.frame import to_canonical

CONFIG = ModelConfig(epochs=60, batch_size=64, augment_per_demo=10, max_steps=600)
OLD, NEW = ("0", "1", "2", "3", "4"), ("7", "9")


@pytest.fixture(scope="module")
def data() -> Dataset:
    return Dataset.builtin(digits=OLD + NEW, n_per_task=8)


def _trained(data: Dataset, normalise: str) -> CVAEDMP:
    config = ModelConfig(**{**CONFIG.to_dict(), "normalise_force": normalise})
    return CVAEDMP(config).fit(data.subset(OLD), progress=False)


def _error(model: CVAEDMP, data: Dataset, task: str) -> float:
    """RMS distance of the task's mean generations (the demos' starts, goals) to its demos."""
    demos = data.of_task(task)
    generated = model.generate(task, demos[:, 0], demos[:, -1], sample=False).positions
    return float(np.sqrt(((generated - demos) ** 2).mean()))


def _canonical_force(model: CVAEDMP, demos: np.ndarray) -> np.ndarray:
    """The demos' canonical forces (inverse dynamics), shape (B, L, d)."""
    y = torch.from_numpy(demos)
    return inverse_dynamics(to_canonical(y, y[:, 0], y[:, -1], model.dmp).numpy(), model.dmp)


def _reconstruction_error(model: CVAEDMP, data: Dataset, task: str) -> float:
    """RMS distance of the task's demos' forces, encoded to their posterior means and
    decoded, from those forces, in the task's force spread."""
    index = model.task_names.index(task)
    force = torch.from_numpy(_canonical_force(model, data.of_task(task)))
    tasks = torch.full((len(force),), index)
    mean, std = model.force_mean[index], model.force_std[index]
    with torch.no_grad():
        condition = model.network.condition(tasks)
        latent, _ = model.network.encoder(((force - mean) / std).float(), condition)
        decoded = model.force_decoder(latent, tasks)
    return float((((decoded - force) / std) ** 2).mean().sqrt())


#: With one force normalisation for all tasks the new columns carry the whole shape and take
#: a longer training; with the tasks' own, each new task's mean force does most of it.
BUDGETS = {"global": {"epochs": 400, "max_steps": 2000, "learning_rate": 1e-2}, "task": {}}


@pytest.mark.parametrize("normalise", ["global", "task"])
def test_added_tasks_are_learned_and_the_known_ones_kept(data: Dataset, normalise: str) -> None:
    model = _trained(data, normalise).with_config(**BUDGETS[normalise])
    start, goal = np.array([[0.0, 0.0], [0.2, 0.9]]), np.array([[1.0, 1.0], [0.8, 0.1]])
    before = {task: model.generate(task, start, goal, sample=False).positions for task in OLD}
    scale_before = model.latent_scale.clone()
    one_step = model.with_config(epochs=1, max_steps=1).add_tasks(data.subset(NEW), False)
    model.add_tasks(data.subset(NEW), progress=False)
    assert model.task_names == OLD + NEW
    assert model.demonstrations.task_names == OLD + NEW
    assert len(model.demonstrations) == len(data)
    for task in OLD:
        after = model.generate(task, start, goal, sample=False).positions
        np.testing.assert_allclose(after, before[task], atol=1e-5)
    np.testing.assert_array_equal(model.latent_scale[: len(OLD)], scale_before)
    scratch = CVAEDMP(model.config).fit(data, progress=False)
    for task in NEW:
        # the mean generation near what a model trained on every task from scratch
        # generates; the demos' own latents decoded near them, nearer than after one step
        assert _error(model, data, task) < 1.5 * _error(scratch, data, task)
        trained, started = (_reconstruction_error(m, data, task) for m in (model, one_step))
        assert trained < 0.98 * started


@pytest.mark.parametrize(("normalise", "context"), [("global", ()), ("task", ("goal",))])
def test_an_added_tasks_mean_latent_gives_its_demos_mean_force(
    data: Dataset, normalise: str, context: tuple[str, ...]
) -> None:
    """Whatever the new column learned (here one step), ``z = 0`` at the demos' contexts
    decodes to the mean of the demos' canonical forces (their inverse dynamics)."""
    goals = {"goal": data.trajectories[:, -1]}
    data = Dataset(data.trajectories, data.labels, data.task_names, goals)
    config = replace(CONFIG, normalise_force=normalise, context=context)
    model = CVAEDMP(config).fit(data.subset(OLD), progress=False)
    model = model.with_config(epochs=1, max_steps=1).add_tasks(data.subset(NEW), progress=False)
    for task in NEW:
        demos = data.of_task(task)
        wanted = _canonical_force(model, demos)
        tasks = torch.full((len(demos),), model.task_names.index(task))
        goals = torch.from_numpy(demos[:, -1]) if context else None
        with torch.no_grad():
            got = model.force_decoder(torch.zeros(len(demos), config.latent_dim), tasks, goals)
        scale = np.abs(wanted).max()
        np.testing.assert_allclose(got.mean(0).numpy(), wanted.mean(0), atol=1e-5 * scale)


def test_a_model_with_added_tasks_saves_and_loads(data: Dataset, tmp_path) -> None:
    model = _trained(data, "task").add_tasks(data.subset(NEW), progress=False)
    model.save(tmp_path / "m.pt")
    loaded = CVAEDMP.load(tmp_path / "m.pt")
    assert loaded.task_names == OLD + NEW
    for task in ("0", "9"):
        np.testing.assert_array_equal(
            loaded.generate(task, [0, 0], [1, 1], sample=False).positions,
            model.generate(task, [0, 0], [1, 1], sample=False).positions,
        )


def test_adding_tasks_refuses_bad_input_and_leaves_the_model(data: Dataset) -> None:
    model = _trained(data, "task")
    names = model.task_names
    with pytest.raises(DataError, match=r"already has the tasks \['3'\]"):
        model.add_tasks(data.subset(("3", "7")))
    with pytest.raises(ArgumentTypeError, match="Dataset"):
        model.add_tasks(data.subset(NEW).trajectories)
    longer = Dataset.builtin(digits=("7",), n_per_task=3, n_steps=50)
    with pytest.raises(DataError, match="L=50"):
        model.add_tasks(longer)
    with_context = Dataset(
        data.subset(NEW).trajectories,
        data.subset(NEW).labels,
        NEW,
        {"goal": np.zeros((len(data.subset(NEW)), 2))},
    )
    with pytest.raises(DataError, match="context entries"):
        model.add_tasks(with_context)
    assert model.task_names == names
    assert model.network.n_tasks == len(names)
    with pytest.raises(RuntimeError, match="not trained"):
        CVAEDMP(CONFIG).add_tasks(data.subset(NEW))


def test_an_interrupted_add_leaves_the_model_as_it_was(data: Dataset, monkeypatch) -> None:
    model = _trained(data, "task")
    state = (model.task_names, model.network, model.force_mean, model.demonstrations)

    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(CVAEDMP, "_train", interrupted)
    with pytest.raises(KeyboardInterrupt):
        model.add_tasks(data.subset(NEW))
    assert (model.task_names, model.network, model.force_mean, model.demonstrations) == state
    assert all(p.requires_grad for p in model.network.parameters())
    assert model.generate("0", [0, 0], [1, 1], sample=False).positions.shape == (1, 100, 2)


def test_joined_data_sets(data: Dataset) -> None:
    first, second = data.subset(OLD), data.subset(NEW)
    joined = first.joined(second)
    assert joined.task_names == OLD + NEW
    np.testing.assert_array_equal(joined.of_task("9"), data.of_task("9"))
    with pytest.raises(DataError, match="in both"):
        first.joined(data.subset(("4", "7")))
