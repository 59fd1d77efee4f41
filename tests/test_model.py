"""The CVAEDMP model: training, generation, fine-tune, save / load and input errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from cvae_dmp import (
    CVAEDMP,
    Box,
    Dataset,
    DMPConfig,
    box_penetration,
    fit_weights,
    forcing,
    rollout,
)
from cvae_dmp.data import UnknownTaskError
from cvae_dmp.errors import ArgumentTypeError, ConfigError
from cvae_dmp.evaluation import spread_ratio
from cvae_dmp.model import ModelConfig, ModelFileError, Trajectories, augment
from cvae_dmp.model.io import FORMAT, save_model

SMALL = ModelConfig(epochs=80, batch_size=64, augment_per_demo=10, finetune_steps=60)
TINY = ModelConfig(epochs=3, batch_size=64, augment_per_demo=2)
START, GOAL = np.array([0.0, 1.0]), np.array([1.0, 0.0])


@pytest.fixture(scope="module")
def data() -> Dataset:
    return Dataset.builtin(digits=("1", "2"), n_per_task=10)


@pytest.fixture(scope="module")
def model(data: Dataset) -> CVAEDMP:
    return CVAEDMP(SMALL).fit(data, progress=False)


def test_generate_shapes_and_ends(model: CVAEDMP) -> None:
    goals = GOAL + 0.3 * np.random.default_rng(1).standard_normal((7, 2))
    out = model.generate("2", START, goals)
    assert out.positions.shape == (7, 100, 2)
    assert out.latents.shape == (7, SMALL.latent_dim)
    assert out.tasks == ("2",) * 7
    np.testing.assert_allclose(out.positions[:, 0], np.broadcast_to(START, (7, 2)), atol=1e-12)
    np.testing.assert_allclose(out.positions[:, -1], goals, atol=1e-9)
    single = model.generate("1", START, GOAL, n=3)
    assert single.positions.shape == (3, 100, 2)


def test_end_error_without_correction_is_small_but_not_zero(model: CVAEDMP) -> None:
    plain = model.with_config(end_correction=False).generate("1", START, GOAL, n=5)
    error = np.linalg.norm(plain.positions[:, -1] - GOAL, axis=1)
    assert 0 < error.max() < 0.05


def test_mean_latent_is_deterministic_and_samples_vary(model: CVAEDMP) -> None:
    a = model.generate("1", START, GOAL, n=2, sample=False).positions
    np.testing.assert_array_equal(a[0], a[1])
    b = model.generate("1", START, GOAL, n=2, sample=True).positions
    assert np.abs(b[0] - b[1]).max() > 1e-4


def test_training_is_reproducible(data: Dataset) -> None:
    first, again = (CVAEDMP(TINY).fit(data, progress=False) for _ in range(2))
    for p, q in zip(first.network.parameters(), again.network.parameters(), strict=True):
        torch.testing.assert_close(p, q, rtol=0, atol=0)
    np.testing.assert_array_equal(
        first.generate("1", START, GOAL, n=3).positions,
        again.generate("1", START, GOAL, n=3).positions,
    )
    other = CVAEDMP(ModelConfig(**{**TINY.to_dict(), "seed": 1})).fit(data, progress=False)
    assert not torch.equal(
        other.network.decoder.layers[0].weight, first.network.decoder.layers[0].weight
    )


def test_spread_ratio_is_near_one(data: Dataset, model: CVAEDMP) -> None:
    for task in data.task_names:
        assert 0.5 <= spread_ratio(model, data, task) <= 1.5


def test_gradient_flows_through_the_rust_adjoint(model: CVAEDMP) -> None:
    tasks = torch.tensor([0, 1])
    start = torch.tensor(np.array([START, START]))
    goal = torch.tensor(np.array([GOAL, GOAL + 0.1]))
    to_trajectory = model.trajectory_map
    frame = to_trajectory.frame(start, goal)
    with torch.no_grad():
        force = model.force_decoder(torch.zeros(2, SMALL.latent_dim), tasks)
    force.requires_grad_(True)
    target = torch.tensor([[0.3, 0.4]], dtype=torch.float64)

    def loss(f: torch.Tensor) -> torch.Tensor:
        y = to_trajectory(f, tasks, start, frame)
        return (y[:, 40:60] - target).square().sum()

    loss(force).backward()
    grad = force.grad
    assert grad.abs().max() > 0
    step = 1e-6
    for index in [(0, 10, 0), (1, 55, 1), (1, 95, 0)]:
        bumped = force.detach().clone()
        bumped[index] += step
        lowered = force.detach().clone()
        lowered[index] -= step
        numeric = (loss(bumped) - loss(lowered)) / (2 * step)
        assert float(numeric) == pytest.approx(float(grad[index]), rel=1e-5, abs=1e-8)


def test_finetune_trainable_layer_gets_gradients(model: CVAEDMP) -> None:
    decoder, to_trajectory = model.force_decoder, model.trajectory_map
    tasks = torch.tensor([1])
    start, goal = torch.tensor(START[None]), torch.tensor(GOAL[None])
    h = decoder.features(torch.zeros(1, SMALL.latent_dim), tasks, 2)
    layers = decoder.layer_copies(1, 2)
    with torch.no_grad():
        plain = model.force_decoder(torch.zeros(1, SMALL.latent_dim), tasks)
    torch.testing.assert_close(decoder.head(h, tasks, layers), plain, rtol=1e-6, atol=1e-6)
    y = to_trajectory(
        decoder.head(h, tasks, layers), tasks, start, to_trajectory.frame(start, goal)
    )
    torch.nn.functional.mse_loss(y[:, 50], torch.tensor([[0.2, 0.5]])).backward()
    weight = layers[0][0]
    assert torch.isfinite(weight.grad).all() and weight.grad.abs().max() > 0


def test_finetune_reaches_via_point(model: CVAEDMP) -> None:
    goals = GOAL + 0.3 * np.random.default_rng(2).standard_normal((4, 2))
    untuned = model.generate("2", START, goals)
    via = untuned.positions[:, 50][:, None] + np.array([-0.2, 0.0])
    result = model.finetune(untuned, via_points=via)
    before = model.finetune(untuned, via_points=via).via_distance  # deterministic
    np.testing.assert_array_equal(result.via_distance, before)
    assert result.via_distance.max() < 0.01
    assert np.linalg.norm(result.trajectories.positions[:, -1] - goals, axis=1).max() < 1e-6
    shape = np.linalg.norm(result.trajectories.positions - untuned.positions, axis=2).mean()
    assert shape < 0.05
    np.testing.assert_array_equal(result.initial, untuned.positions)


def test_finetune_steps_override(model: CVAEDMP) -> None:
    untuned = model.generate("2", START, GOAL)
    via = untuned.positions[:, 50][:, None] + np.array([-0.3, 0.1])
    # The default and four times as many steps both converge; which of the two ends
    # closer is left to rounding.
    for steps in (None, 4 * SMALL.finetune_steps):
        result = model.finetune(untuned, via_points=via, steps=steps)
        assert result.converged.all()
        assert result.via_distance.max() <= model.config.finetune_tolerance
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="steps"):
            model.finetune(untuned, via_points=via, steps=bad)


def test_finetune_meets_the_targets_whatever_the_rounding(model: CVAEDMP) -> None:
    # Rounding differs between CPUs; a latent moved by 1e-6 stands for it. Every trajectory
    # of every version must still pass its via-point, end on its goal and keep its shape.
    goals = GOAL + 0.3 * np.random.default_rng(3).standard_normal((12, 2))
    rng = np.random.default_rng(4)
    for task in ("1", "2"):
        untuned = model.generate(task, START, goals)
        via = untuned.positions[:, 50][:, None] + np.array([-0.2, 0.0])
        for bump in (0.0, 1e-6, -1e-6):
            latents = untuned.latents + bump * rng.standard_normal(untuned.latents.shape)
            moved = Trajectories(
                untuned.positions, latents, untuned.tasks, untuned.start, untuned.goal
            )
            result = model.finetune(moved, via_points=via)
            tuned = result.trajectories.positions
            assert result.converged.all(), result.via_distance[~result.converged]
            assert result.via_distance.max() <= 0.002
            assert np.linalg.norm(tuned[:, -1] - goals, axis=1).max() <= 1e-6
            assert np.linalg.norm(tuned - untuned.positions, axis=2).mean() <= 0.02


def test_finetune_says_which_trajectories_miss(model: CVAEDMP) -> None:
    untuned = model.generate("1", START, GOAL, n=3)
    mid = untuned.positions[:, 50]
    # The third trajectory must be at two places 0.2 apart at the same time: no fine-tune
    # can meet both within the tolerance; the first two have reachable via-points.
    shift = np.array([-0.1, 0.0])
    points = np.stack((mid + shift, mid + shift), 1)
    points[2, 1] -= 2 * shift
    result = model.finetune(untuned, via_points=points, via_times=[0.5, 0.5])
    tolerance = model.config.finetune_tolerance
    np.testing.assert_array_equal(result.converged, [True, True, False])
    assert result.via_distance[:2].max() <= tolerance
    assert result.via_distance[2].max() >= 0.09
    assert result.restarts[2] == model.config.finetune_restarts
    assert np.isfinite(result.trajectories.positions).all()


def test_finetune_several_via_points_with_times(model: CVAEDMP) -> None:
    untuned = model.generate("1", START, GOAL, n=2, sample=False)
    points = untuned.positions[0, [30, 70]] + np.array([[-0.1, 0.0], [0.1, 0.0]])
    times = np.array([30, 70]) * model.dmp.dt
    result = model.finetune("1", START, GOAL, via_points=points, via_times=times)
    tuned = result.trajectories.positions[0]
    reached = np.linalg.norm(tuned[[30, 70]] - points, axis=1)
    initial = np.linalg.norm(untuned.positions[0, [30, 70]] - points, axis=1)
    assert (reached < 0.3 * initial).all()
    assert result.via_distance.shape == (1, 2)


def _box_across(untuned: Trajectories, half: float, margin: float) -> Box:
    """A square box about the middle sample of the first untuned trajectory."""
    return Box(tuple(untuned.positions[0, 50]), (half, half), margin)


def test_finetune_clears_a_box_across_the_path(model: CVAEDMP) -> None:
    goals = GOAL + 0.3 * np.random.default_rng(2).standard_normal((6, 2))
    for task in ("1", "2"):
        untuned = model.generate(task, START, goals)
        box = _box_across(untuned, 0.06, 0.02)
        before = box_penetration(untuned.positions, [box.centre], [[0.08, 0.08]]).max(-1)[:, 0]
        assert before[0] >= 0.07  # the path runs through the box's middle
        result = model.finetune(untuned, avoid=[box])
        tuned = result.trajectories.positions
        assert result.converged.all(), result.penetration
        assert result.penetration.shape == (6, 1) and result.via_distance.shape == (6, 0)
        assert result.penetration.max() <= model.config.finetune_tolerance
        # Clear of the box itself by the margin, less the tolerance.
        inner = box_penetration(tuned, [box.centre], [[0.06 + 0.02 - 0.0011] * 2])
        assert inner.max() == 0
        assert np.linalg.norm(tuned[:, -1] - goals, axis=1).max() <= 1e-6
        # A trajectory clear of the box from the start is left as it was.
        clear = before == 0
        assert clear.any()
        np.testing.assert_array_equal(tuned[clear], untuned.positions[clear])
        assert np.linalg.norm(tuned[0] - untuned.positions[0], axis=1).mean() < 0.05


def test_finetune_with_a_box_and_a_via_point(model: CVAEDMP) -> None:
    untuned = model.generate("2", START, GOAL)
    via = untuned.positions[:, 30][:, None] + np.array([-0.1, 0.0])
    box = _box_across(untuned, 0.05, 0.01)
    result = model.finetune(untuned, via_points=via, avoid=[box])
    assert result.converged.all()
    assert result.via_distance.max() <= model.config.finetune_tolerance
    assert result.penetration.max() <= model.config.finetune_tolerance


def test_finetune_flags_a_trajectory_still_in_a_box(model: CVAEDMP) -> None:
    untuned = model.generate("1", START, GOAL)
    box = Box((0.5, 0.5), (0.4, 0.4))  # between the start (0, 1) and the goal (1, 0)
    hurried = model.with_config(finetune_steps=1, finetune_restarts=0)
    result = hurried.finetune(untuned, avoid=[box])
    assert not result.converged[0]
    assert result.penetration[0, 0] > 0.1


def test_finetune_boxes_that_cannot_be_used(model: CVAEDMP) -> None:
    untuned = model.generate("1", START, GOAL)
    with pytest.raises(ValueError, match=r"avoid\[0\].*contains the start of trajectory 0"):
        model.finetune(untuned, avoid=[Box(tuple(START), (0.1, 0.1))])
    with pytest.raises(ValueError, match=r"avoid\[1\].*contains the goal"):
        model.finetune(
            untuned, avoid=[Box((5.0, 5.0), (0.1, 0.1)), Box((1.05, 0.0), (0.0, 0.0), 0.1)]
        )
    with pytest.raises(ValueError, match="widths"):
        model.finetune(untuned, avoid=[Box((0.5, 0.5, 0.5), (0.1, 0.1, 0.1))])
    with pytest.raises(TypeError, match=r"avoid\[0\]: expected a Box"):
        model.finetune(untuned, avoid=[((0.5, 0.5), (0.1, 0.1))])
    for bad, message in (
        ({"half_extents": (0.1, -0.1)}, ">= 0"),
        ({"margin": -0.01}, ">= 0"),
        ({"centre": (0.5, np.nan)}, "NaN"),
        ({"half_extents": (0.1, np.inf)}, "infinite"),
        ({"centre": (0.5, 0.5, 0.5)}, "one length"),
    ):
        fields = {"centre": (0.5, 0.5), "half_extents": (0.1, 0.1)} | bad
        with pytest.raises(ValueError, match=message):
            Box(**fields)


def test_finetune_chooses_the_task(model: CVAEDMP) -> None:
    for task in ("1", "2"):
        mean = model.generate(task, START, GOAL, sample=False).positions[0]
        via = mean[[35, 65]]
        result = model.finetune(None, START, GOAL, via_points=via)
        assert result.trajectories.tasks == (task,)


def test_save_load_round_trip(model: CVAEDMP, tmp_path) -> None:
    path = tmp_path / "model.pt"
    model.save(path)
    loaded = CVAEDMP.load(path)
    assert loaded.task_names == model.task_names
    assert loaded.config == model.config and loaded.dmp == model.dmp
    np.testing.assert_array_equal(
        loaded.generate("2", START, GOAL, sample=False).positions,
        model.generate("2", START, GOAL, sample=False).positions,
    )
    assert [p.name for p in tmp_path.iterdir()] == ["model.pt"]


def test_load_rejects_bad_files(model: CVAEDMP, tmp_path) -> None:
    good = tmp_path / "good.pt"
    model.save(good)
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(good.read_bytes()[:500])
    with pytest.raises(ModelFileError, match="not a readable"):
        CVAEDMP.load(truncated)
    text = tmp_path / "text.pt"
    text.write_text("hello")
    with pytest.raises(ModelFileError, match="not a readable"):
        CVAEDMP.load(text)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(ModelFileError, match="not a cvae_dmp model"):
        CVAEDMP.load(other)
    future = tmp_path / "future.pt"
    content = torch.load(good, weights_only=True)
    torch.save({**content, "version": 99}, future)
    with pytest.raises(ModelFileError, match="version 99"):
        CVAEDMP.load(future)
    broken = tmp_path / "broken.pt"
    save_model(broken, {"format": FORMAT, "task_names": ["1"]})
    with pytest.raises(ModelFileError, match="inconsistent"):
        CVAEDMP.load(broken)
    with pytest.raises(ModelFileError, match="no such model file"):
        CVAEDMP.load(tmp_path / "missing.pt")


def test_bad_inputs(model: CVAEDMP, data: Dataset) -> None:
    with pytest.raises(UnknownTaskError, match=r"unknown task '9'.*known tasks"):
        model.generate("9", START, GOAL)
    with pytest.raises(ValueError, match=r"start: expected shape \(2,\)"):
        model.generate("1", [0.0, 1.0, 2.0], GOAL)
    with pytest.raises(ValueError, match="goal: contains NaN"):
        model.generate("1", START, [np.nan, 0.0])
    with pytest.raises(ValueError, match="singular"):
        model.generate("1", START, START)
    with pytest.raises(ValueError, match="out of reach"):
        model.finetune("1", START, GOAL, via_points=[[5.0, 5.0]])
    with pytest.raises(ValueError, match="at least one via-point"):
        model.finetune("1", START, GOAL, via_points=np.zeros((0, 2)))
    with pytest.raises(ValueError, match="via_times"):
        model.finetune("1", START, GOAL, via_points=[[0.5, 0.5]], via_times=[2.0])
    with pytest.raises(TypeError, match="Dataset"):
        CVAEDMP(SMALL).fit(data.trajectories)
    with pytest.raises(RuntimeError, match="not trained"):
        CVAEDMP().generate("1", START, GOAL)


def test_bad_data() -> None:
    demos = Dataset.builtin(digits=("1",), n_per_task=3).trajectories.copy()
    demos[1, 4, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        CVAEDMP(SMALL).fit(Dataset(demos, np.zeros(3, dtype=int), ("1",)))
    with pytest.raises(ValueError, match="empty"):
        CVAEDMP(SMALL).fit(Dataset(np.zeros((0, 100, 2)), np.zeros(0, dtype=int), ("1",)))
    good = np.nan_to_num(demos)
    with pytest.raises(ValueError, match=r"tasks \['7'\] have no trajectories"):
        CVAEDMP(SMALL).fit(Dataset(good, np.zeros(3, dtype=int), ("1", "7")))
    with pytest.raises(ValueError, match="do not fit the DMPConfig"):
        CVAEDMP(SMALL, DMPConfig(n_steps=50)).fit(Dataset(good, np.zeros(3, dtype=int), ("1",)))
    with pytest.raises(ValueError, match="finetune_frozen"):
        ModelConfig(finetune_frozen=3)


def test_augment(data: Dataset) -> None:
    config = DMPConfig()
    demos = data.trajectories[:4]
    samples, source = augment(demos, config, 3, k=0.1, rng=np.random.default_rng(0))
    assert samples.shape == (12, 100, 2)
    np.testing.assert_array_equal(source, np.repeat(np.arange(4), 3))
    np.testing.assert_allclose(samples[:, 0], demos[source, 0], atol=1e-12)
    assert np.abs(samples[0] - samples[1]).max() > 1e-4
    plain, _ = augment(demos, config, 1, k=0.0)
    fitted = rollout(
        forcing(fit_weights(demos, config), config, demos[:, 0], demos[:, -1]),
        demos[:, 0],
        demos[:, -1],
        config,
    )
    np.testing.assert_allclose(plain, fitted, atol=1e-12)


def test_augment_follows_the_demos_variety(data: Dataset) -> None:
    config = DMPConfig()
    demo = data.of_task("1")[:1]
    bend = 1e-4 * np.sin(np.pi * np.linspace(0.0, 1.0, 100))[:, None]
    near = np.concatenate((demo, demo + bend, demo - bend))

    def deviation(demos: np.ndarray, **spread: object) -> float:
        draw = lambda k: augment(demos, config, 4, k, np.random.default_rng(0), **spread)[0]  # noqa: E731
        return float(np.abs(draw(0.1) - draw(0.0)).max())

    # Near-identical demos: samples as close to their demo as the demos to each other.
    scaled = deviation(near, labels=np.zeros(3, dtype=np.int64), spread=0.5)
    assert scaled < 1e-3 < deviation(near)
    # One demo has no variety to follow: it keeps k.
    one = deviation(demo, labels=np.zeros(1, dtype=np.int64), spread=0.5)
    assert one == pytest.approx(deviation(demo), rel=1e-9)
    with pytest.raises(ValueError, match="labels"):
        augment(near, config, 2, 0.1, spread=0.5)


def test_a_restart_starts_from_perturbed_layers(model: CVAEDMP) -> None:
    from cvae_dmp.model.finetune import _RESTART_NOISE, _perturbed

    untuned = model.force_decoder.layer_copies(3, model.config.finetune_frozen)
    first = _perturbed(untuned, torch.Generator().manual_seed(1))
    again = _perturbed(untuned, torch.Generator().manual_seed(1))
    other = _perturbed(untuned, torch.Generator().manual_seed(2))
    for (w, b), (w1, b1), (w2, b2), (w3, _) in zip(untuned, first, again, other, strict=True):
        torch.testing.assert_close(b1, b2, rtol=0, atol=0)
        assert w1.shape == w.shape and b1.shape == b.shape and w1.requires_grad
        torch.testing.assert_close(w1, w2, rtol=0, atol=0)  # seeded: reproducible
        assert not torch.equal(w1, w3)
        moved = (w1 - w).detach().std(correction=0) / w.detach().std(correction=0)
        assert 0.8 * _RESTART_NOISE < float(moved) < 1.2 * _RESTART_NOISE


# --- force normalisation ---------------------------------------------------------------------


@pytest.mark.parametrize("how", ["global", "task"])
def test_force_statistics_match_a_numpy_reference(how: str) -> None:
    from cvae_dmp.model.parts import force_statistics

    rng = np.random.default_rng(3)
    labels = np.array([0, 0, 0, 1, 1, 2, 2, 2, 2])
    force = rng.standard_normal((9, 6, 3)) * np.array([1.0, 10.0, 0.1])[labels, None, None]
    mean, spread = force_statistics(torch.from_numpy(force), torch.from_numpy(labels), 3, how)
    assert mean.shape == spread.shape == (3, 6, 3)
    if how == "global":
        want_mean = np.broadcast_to(force.mean(0), (3, 6, 3))
        want_spread = np.broadcast_to(force.std(0, ddof=1), (3, 6, 3))
    else:
        want_mean = np.stack([force[labels == k].mean(0) for k in range(3)])
        rms = [np.sqrt(((force[labels == k] - want_mean[k]) ** 2).mean((0, 1))) for k in range(3)]
        want_spread = np.broadcast_to(np.array(rms)[:, None], (3, 6, 3))
    np.testing.assert_allclose(mean.numpy(), want_mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(spread.numpy(), want_spread, rtol=1e-5, atol=1e-6)


def test_task_normalisation_fits_a_small_task_beside_a_large_one(data: Dataset) -> None:
    # Without a frame that scales (``"none"``), a digit drawn at 2% of the size has forces 50
    # times smaller: one normalisation for all tasks leaves it to the decoder's error on the
    # large one, per-task normalisation fits both alike (measured: 1.5 and 0.38 of its size).
    small = data.labels == data.task_index("2")
    y = data.trajectories.copy()
    y[small] = y[small, :1] + 0.02 * (y[small] - y[small, :1])
    sizes = Dataset(y, data.labels, data.task_names)
    dmp = DMPConfig(n_dims=2, scaling="none")
    errors = {}
    for how in ("global", "task"):
        config = ModelConfig(**{**SMALL.to_dict(), "normalise_force": how})
        model = CVAEDMP(config, dmp).fit(sizes, progress=False)
        for task, rows in (("2", small), ("1", ~small)):
            demos = y[rows]
            mean = model.generate(task, demos[:, 0], demos[:, -1], sample=False).positions
            relative = np.abs(mean - demos).max((1, 2)) / np.ptp(demos, axis=1).max()
            errors[how, task] = np.median(relative)
    assert errors["task", "2"] < 0.5 * errors["global", "2"]
    assert errors["task", "1"] < 1.5 * errors["global", "1"]


def test_version_1_files_share_one_normalisation(model: CVAEDMP, tmp_path) -> None:
    path = tmp_path / "model.pt"
    model.save(path)
    content = torch.load(path, weights_only=True)
    assert content["version"] == 2 and content["force_mean"].dim() == 3
    old = tmp_path / "v1.pt"
    stats = {key: content[key][0] for key in ("force_mean", "force_std")}
    torch.save({**content, **stats, "version": 1}, old)
    loaded = CVAEDMP.load(old)
    np.testing.assert_array_equal(
        loaded.generate("2", START, GOAL, sample=False).positions,
        model.generate("2", START, GOAL, sample=False).positions,
    )


@pytest.mark.parametrize(("value", "error"), [("per-task", ConfigError), (None, ArgumentTypeError)])
def test_normalise_force_is_checked(value: object, error: type) -> None:
    with pytest.raises(error, match="normalise_force"):
        ModelConfig(normalise_force=value)
