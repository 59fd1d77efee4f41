"""A CVAEDMP conditioned on a context besides the task (``ModelConfig.context``)."""

from __future__ import annotations

import numpy as np
import pytest
from cvae_dmp import CVAEDMP, Dataset
from cvae_dmp.errors import ArgumentTypeError, ConfigError, DataError, ShapeError
from cvae_dmp.model import ModelConfig, Trajectories

CONTEXT = ModelConfig(
    epochs=80, batch_size=64, augment_per_demo=10, finetune_steps=60, context=("side",)
)
START, GOAL = np.array([0.0, 0.0]), np.array([1.0, 0.0])
HEIGHT = 0.3


def _arcs() -> Dataset:
    """Ten arcs from START to GOAL, (10, 100, 2): half bulge up, half down, as their
    context ``side`` (10, 1) says; the heights vary by 10%."""
    t = np.linspace(0.0, 1.0, 100)
    side = np.repeat([1.0, -1.0], 5)
    height = HEIGHT * (1.0 + 0.1 * np.random.default_rng(0).uniform(-1, 1, 10))
    y = np.stack(
        [np.stack([t, s * h * np.sin(np.pi * t)], 1) for s, h in zip(side, height, strict=True)]
    )
    return Dataset(y, np.zeros(10, dtype=np.int64), ("arc",), {"side": side[:, None]})


@pytest.fixture(scope="module")
def arcs() -> Dataset:
    return _arcs()


@pytest.fixture(scope="module")
def model(arcs: Dataset) -> CVAEDMP:
    return CVAEDMP(CONTEXT).fit(arcs, progress=False)


def _bulge(positions: np.ndarray) -> np.ndarray:
    """The height of each trajectory (n, L, 2) halfway, (n,)."""
    return positions[:, 50, 1]


def test_the_context_chooses_the_shape(model: CVAEDMP) -> None:
    out = model.generate("arc", START, GOAL, n=2, sample=False, context={"side": [[1.0], [-1.0]]})
    up, down = _bulge(out.positions)
    assert up > HEIGHT / 2 and down < -HEIGHT / 2
    np.testing.assert_array_equal(out.context, [[1.0], [-1.0]])
    np.testing.assert_allclose(out.positions[:, -1], [GOAL, GOAL], atol=1e-9)


def test_a_shared_context_row_serves_the_batch(model: CVAEDMP) -> None:
    out = model.generate("arc", START, GOAL, n=3, sample=False, context={"side": [-1.0]})
    assert out.context.shape == (3, 1)
    assert (_bulge(out.positions) < -HEIGHT / 2).all()


def test_finetune_keeps_the_context(model: CVAEDMP) -> None:
    via = np.array([[0.5, -0.2]])
    result = model.finetune("arc", START, GOAL, via, context={"side": [-1.0]})
    assert result.converged.all()
    np.testing.assert_array_equal(result.trajectories.context, [[-1.0]])
    again = model.finetune(result.trajectories, via_points=via)
    assert again.converged.all()


def test_save_load_keeps_the_context(model: CVAEDMP, tmp_path) -> None:
    model.save(tmp_path / "m.pt")
    loaded = CVAEDMP.load(tmp_path / "m.pt")
    assert loaded.config.context == ("side",) and loaded.context_widths == {"side": 1}
    context = {"side": [[1.0], [-1.0]]}
    np.testing.assert_array_equal(
        loaded.generate("arc", START, GOAL, n=2, sample=False, context=context).positions,
        model.generate("arc", START, GOAL, n=2, sample=False, context=context).positions,
    )


def test_a_model_without_context_keeps_the_file_layout(arcs: Dataset) -> None:
    plain = CVAEDMP(ModelConfig(epochs=2, augment_per_demo=1)).fit(arcs, progress=False)
    assert not [key for key in plain.network.state_dict() if "context" in key]
    assert plain.context_widths == {} and plain.generate("arc", START, GOAL).context is None


def test_context_errors(model: CVAEDMP, arcs: Dataset) -> None:
    with pytest.raises(DataError, match=r"missing entries \['side'\]"):
        model.generate("arc", START, GOAL, context={"other": [1.0]})
    with pytest.raises(ArgumentTypeError, match=r"conditioned on the entries \['side'\]"):
        model.generate("arc", START, GOAL)
    with pytest.raises(ArgumentTypeError, match="expected a mapping"):
        model.generate("arc", START, GOAL, context=[1.0])
    with pytest.raises(ShapeError, match=r"context\['side'\]: expected shape \(1,\) or \(2, 1\)"):
        model.generate("arc", START, GOAL, n=2, context={"side": [1.0, 2.0]})
    with pytest.raises(DataError, match="NaN"):
        model.generate("arc", START, GOAL, context={"side": [np.nan]})
    with pytest.raises(ConfigError, match="context is fixed"):
        model.with_config(context=())
    plain = CVAEDMP(ModelConfig(epochs=2, augment_per_demo=1)).fit(arcs, progress=False)
    with pytest.raises(ArgumentTypeError, match="not conditioned on a context"):
        plain.generate("arc", START, GOAL, context={"side": [1.0]})
    carried = plain.generate("arc", START, GOAL)
    with_context = Trajectories(
        *(getattr(carried, f) for f in ("positions", "latents", "tasks")),
        carried.start,
        carried.goal,
        np.ones((1, 1)),
    )
    with pytest.raises(ArgumentTypeError, match=r"source\.context"):
        plain.finetune(with_context, via_points=[[0.5, 0.1]])
    with pytest.raises(DataError, match=r"no context entries \['size'\]"):
        CVAEDMP(ModelConfig(epochs=2, context=("size",))).fit(arcs, progress=False)


@pytest.mark.parametrize("context", ["side", ("side", "side"), ("",)])
def test_config_rejects_bad_context_names(context: object) -> None:
    with pytest.raises((ConfigError, ArgumentTypeError), match=r"ModelConfig\.context"):
        ModelConfig(context=context)


def test_the_cli_trains_and_generates_with_a_context(arcs: Dataset, tmp_path, capsys) -> None:
    from cvae_dmp.cli import main

    data, model_file, out = tmp_path / "arcs.npz", str(tmp_path / "m.pt"), tmp_path / "g.npz"
    arcs.to_npz(data)
    train = ["train", "--format", "npz", "--data", str(data), "--context", "side"]
    assert main([*train, "--epochs", "80", "--batch-size", "64", "--out", model_file]) == 0
    generate = ["generate", "arc", "--model", model_file, "--start", "0", "0", "--goal", "1", "0"]
    assert main([*generate, "--mean", "--context", "side=-1", "--out", str(out)]) == 0
    assert Dataset.from_npz(out).trajectories[0, 50, 1] < -HEIGHT / 2
    capsys.readouterr()
    assert main([*generate, "--out", str(tmp_path / "none.npz")]) == 2
    assert "conditioned on the entries ['side']" in capsys.readouterr().err
    assert not (tmp_path / "none.npz").exists()
    finetune = ["finetune", "arc", *generate[2:], "--via", "0.5", "0.2", "--context", "side=1"]
    assert main([*finetune, "--out", str(out)]) == 0
    assert "converged" in capsys.readouterr().out
    assert main([*train, "--context", "size", "--epochs", "2", "--out", model_file]) == 2
    assert "no context entries ['size']" in capsys.readouterr().err
