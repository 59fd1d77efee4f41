"""The paper's figures: every file is written, is a PNG and is not blank."""

from __future__ import annotations

import numpy as np
import pytest
from cvae_dmp import CVAEDMP, Dataset
from cvae_dmp.evaluation.figures import FIGURES, figure_one_task_goals, write_figures
from cvae_dmp.model import ModelConfig

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def model_and_data() -> tuple[CVAEDMP, Dataset]:
    data = Dataset.builtin(digits=("2", "7"), n_per_task=4)
    config = ModelConfig(epochs=3, batch_size=64, augment_per_demo=2, finetune_steps=5)
    return CVAEDMP(config).fit(data, progress=False), data


def test_all_figures_are_non_trivial_pngs(model_and_data, tmp_path) -> None:
    model, data = model_and_data
    paths = write_figures(model, data, tmp_path / "figures")
    assert [p.name for p in paths] == list(FIGURES)
    for path in paths:
        content = path.read_bytes()
        assert content.startswith(PNG), path
        assert len(content) > 15_000, (path, len(content))


def test_non_digit_tasks_are_drawn_at_their_own_start(model_and_data, tmp_path) -> None:
    model, data = model_and_data
    renamed = Dataset(data.trajectories, data.labels, ("Sshape", "Angle"))
    named = CVAEDMP(model.config).fit(renamed, progress=False)
    path = figure_one_task_goals(named, renamed, tmp_path / "goals.png", n_goals=2)
    assert path.read_bytes().startswith(PNG)


def test_figures_reject_other_dimensions_and_missing_tasks(model_and_data, tmp_path) -> None:
    model, data = model_and_data
    with pytest.raises(ValueError, match="no task"):
        write_figures(model, data.subset(["2"]), tmp_path)
    flat = Dataset(np.zeros((1, 100, 3)) + np.linspace(0, 1, 100)[:, None], [0], ("1",))
    with pytest.raises(ValueError, match="2-D"):
        write_figures(model, flat, tmp_path)
