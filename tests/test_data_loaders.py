"""Tests of the readers and writers: shared real data and small files written here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.io
from cvae_dmp.data import Dataset, load_npz, resample

#: The shared test data, ``../shared/data`` from the repository's root; read, never copied.
SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="module")
def smnist_path() -> Path:
    path = SHARED / "smnist_strokes_train.npz"
    if not path.is_file():
        pytest.skip(f"shared data {path} is absent")
    return path


@pytest.fixture(scope="module")
def author_directory() -> Path:
    directory = SHARED / "author_digits"
    if not directory.is_dir():
        pytest.skip(f"shared data {directory} is absent")
    return directory


def _assert_unit_box(data: Dataset) -> None:
    """Every axis of every trajectory spans [0, 1] or, if constant, sits at 0.5."""
    x = data.trajectories
    assert np.all(np.isfinite(x))
    low, high = x.min(axis=1), x.max(axis=1)
    constant = (low == 0.5) & (high == 0.5)
    assert np.all(constant | ((low == 0.0) & (high == 1.0)))
    assert constant.mean() < 0.05  # a perfectly vertical "1" is constant in x


# ------------------------------------------------------------------ MNIST strokes


def test_smnist_reads_all_sequences(smnist_path: Path) -> None:
    data = Dataset.from_smnist(smnist_path)
    assert data.trajectories.shape == (3000, 100, 2)
    assert data.task_names == tuple("0123456789")
    assert np.array_equal(np.bincount(data.labels), np.full(10, 300))
    _assert_unit_box(data)


def test_smnist_is_upright(smnist_path: Path) -> None:
    data = Dataset.from_smnist(smnist_path, digits=("1", "6", "7", "9"))
    ones = data.of_task("1")
    assert np.mean(ones[:, 0, 1] > ones[:, -1, 1]) > 0.9  # written top to bottom
    assert data.of_task("7")[..., 1].mean() > 0.55  # the bar is at the top
    assert data.of_task("9")[..., 1].mean() > 0.55  # the loop is at the top
    assert data.of_task("6")[..., 1].mean() < 0.45  # the loop is at the bottom


def test_smnist_draws_a_seeded_subset(smnist_path: Path) -> None:
    first = Dataset.from_smnist(smnist_path, digits=("7", "1"), n_per_task=10, n_steps=50)
    again = Dataset.from_smnist(smnist_path, digits=("7", "1"), n_per_task=10, n_steps=50)
    other = Dataset.from_smnist(smnist_path, digits=("7", "1"), n_per_task=10, seed=1, n_steps=50)
    assert first.trajectories.shape == (20, 50, 2)
    assert first.task_names == ("7", "1")
    assert np.array_equal(first.trajectories, again.trajectories)
    assert not np.array_equal(first.trajectories, other.trajectories)
    _assert_unit_box(first)


def test_smnist_rejects_unknown_digits_and_too_many(smnist_path: Path) -> None:
    with pytest.raises(ValueError, match=r"digits \['x'\] are not in"):
        Dataset.from_smnist(smnist_path, digits=("1", "x"))
    with pytest.raises(ValueError, match="has 300 of digit 1"):
        Dataset.from_smnist(smnist_path, digits=("1",), n_per_task=301)


def _write_smnist(path: Path) -> None:
    # Digit 4 in two strokes (pen lift after the second point), digit 1 in one.
    points = np.array(
        [[0, 0, 0, 0], [2, 0, 1, 0], [2, 2, 0, 0], [0, 2, 0, 1], [5, 0, 0, 0], [5, 4, 0, 1]],
        dtype=np.int16,
    )
    np.savez(
        path,
        points=points,
        offsets=np.array([0, 4, 6]),
        labels=np.array([4, 1], dtype=np.int16),
        mnist_index=np.array([10, 11]),
    )


def test_smnist_joins_strokes_and_flips_y(tmp_path: Path) -> None:
    path = tmp_path / "strokes.npz"
    _write_smnist(path)
    data = Dataset.from_smnist(path, n_steps=7, normalize=None, smoothing=0.0)
    assert data.task_names == ("1", "4")
    np.testing.assert_allclose(
        data.of_task("4")[0], [[0, 0], [1, 0], [2, 0], [2, -1], [2, -2], [1, -2], [0, -2]]
    )
    np.testing.assert_allclose(data.of_task("1")[0][[0, -1]], [[5, 0], [5, -4]])


def test_smnist_rejects_a_file_without_its_keys(tmp_path: Path) -> None:
    path = tmp_path / "bad.npz"
    np.savez(path, points=np.zeros((3, 4)), labels=np.zeros(1))
    with pytest.raises(ValueError, match=r"lacks \['offsets'\]"):
        Dataset.from_smnist(path)


# ------------------------------------------------------------------ the authors' digits


def test_author_digits_are_read_and_upright(author_directory: Path) -> None:
    data = Dataset.from_author_digits(author_directory)
    assert data.task_names == ("1", "2", "3", "7")
    assert data.trajectories.shape == (4, 100, 2)
    _assert_unit_box(data)
    one, two, three, seven = (data.of_task(name)[0] for name in data.task_names)
    assert one[0, 1] > 0.9 and one[-1, 1] < 0.1  # top to bottom
    assert two[0, 0] < 0.3 and two[-1, 0] > 0.7 and two[-1, 1] < 0.2  # ends bottom right
    assert three[0, 0] < 0.3 and three[-1, 0] < 0.3 and three[:, 0].max() == 1.0  # bumps right
    assert seven[0, 0] < 0.2 and seven[0, 1] > 0.9  # starts top left
    assert seven[:20, 1].min() > 0.8  # along the bar first


def test_author_digits_all_ten(author_directory: Path) -> None:
    data = Dataset.from_author_digits(author_directory, digits=tuple("0123456789"), n_steps=64)
    assert data.trajectories.shape == (10, 64, 2)
    _assert_unit_box(data)


def test_author_digits_orientation_is_x_y_swapped(tmp_path: Path) -> None:
    points = np.array([[0.0, 10.0], [1.0, 12.0], [3.0, 13.0]])
    np.savetxt(tmp_path / "5.txt", points, delimiter=",")
    data = Dataset.from_author_digits(tmp_path, digits=("5",), n_steps=3, normalize=None)
    np.testing.assert_allclose(data.trajectories[0], points[:, ::-1])


def test_author_digits_reject_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        Dataset.from_author_digits(tmp_path, digits=("1",))
    (tmp_path / "1.txt").write_text("1,2,3\n4,5,6\n")
    with pytest.raises(ValueError, match=r"must hold lines 'x,y'"):
        Dataset.from_author_digits(tmp_path, digits=("1",))


# ------------------------------------------------------------------ LASA


def _lasa_position(n: int, phase: float) -> np.ndarray:
    """A LASA-like ``pos`` of shape (2, n): x from -30 to 0 mm, y a bump."""
    s = np.linspace(0.0, 1.0, n)
    return np.vstack((30.0 * (s - 1.0), 10.0 * np.sin(np.pi * s + phase) * (1.0 - s)))


def _write_lasa(path: Path, n_demos: int, n: int = 120) -> list[np.ndarray]:
    """Write the LASA layout (a cell array ``demos`` of structs); return the positions."""
    positions = [_lasa_position(n, 0.1 * k) for k in range(n_demos)]
    demos = np.empty((1, n_demos), dtype=object)
    for k, position in enumerate(positions):
        t = np.linspace(0.0, 1.0, n)[None]
        demos[0, k] = {"pos": position, "t": t, "vel": np.gradient(position, axis=1), "dt": 0.01}
    scipy.io.savemat(path, {"demos": demos, "dt": 0.01})
    return positions


def test_lasa_reads_the_mat_layout(tmp_path: Path) -> None:
    positions = _write_lasa(tmp_path / "CShape.mat", n_demos=3)
    data = Dataset.from_lasa(tmp_path / "CShape.mat", n_steps=40, normalize=None)
    assert data.task_names == ("CShape",)
    assert data.trajectories.shape == (3, 40, 2)
    for trajectory, position in zip(data.trajectories, positions, strict=True):
        np.testing.assert_allclose(trajectory, resample(position.T, 40, by="index"))
    _assert_unit_box(Dataset.from_lasa(tmp_path / "CShape.mat"))


def test_lasa_reads_a_folder_in_name_order(tmp_path: Path) -> None:
    _write_lasa(tmp_path / "Sshape.mat", n_demos=2)
    _write_lasa(tmp_path / "Angle.mat", n_demos=1)
    (tmp_path / "notes.txt").write_text("not a demo")
    data = Dataset.from_lasa(tmp_path)
    assert data.task_names == ("Angle", "Sshape")
    assert np.array_equal(data.labels, [0, 1, 1])
    listed = Dataset.from_lasa([tmp_path / "Sshape.mat", str(tmp_path / "Angle.mat")])
    assert listed.task_names == ("Sshape", "Angle")


def test_lasa_rejects_bad_files(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"no \.mat files"):
        Dataset.from_lasa(tmp_path)
    scipy.io.savemat(tmp_path / "Other.mat", {"data": np.zeros((2, 5))})
    with pytest.raises(ValueError, match=r"has no variable 'demos'; it has \['data'\]"):
        Dataset.from_lasa(tmp_path / "Other.mat")
    demos = np.empty((1, 1), dtype=object)
    demos[0, 0] = {"t": np.zeros((1, 5))}
    scipy.io.savemat(tmp_path / "NoPos.mat", {"demos": demos})
    with pytest.raises(ValueError, match="needs a field 'pos'"):
        Dataset.from_lasa(tmp_path / "NoPos.mat")
    (tmp_path / "a").mkdir()
    _write_lasa(tmp_path / "a" / "Same.mat", n_demos=1)
    _write_lasa(tmp_path / "Same.mat", n_demos=1)
    with pytest.raises(ValueError, match="must be distinct"):
        Dataset.from_lasa([tmp_path / "a" / "Same.mat", tmp_path / "Same.mat"])


# ------------------------------------------------------------------ npz and csv


@pytest.fixture(scope="module")
def shuffled() -> Dataset:
    """Raw (unnormalised) synthetic digits with interleaved labels."""
    data = Dataset.builtin(("3", "1", "8"), n_per_task=4, n_steps=30, normalize=None)
    order = np.random.default_rng(0).permutation(len(data))
    return Dataset(data.trajectories[order], data.labels[order], data.task_names)


def test_npz_round_trip(tmp_path: Path, shuffled: Dataset) -> None:
    path = tmp_path / "data.npz"
    shuffled.to_npz(path)
    back = Dataset.from_npz(path)
    assert np.array_equal(back.trajectories, shuffled.trajectories)
    assert np.array_equal(back.labels, shuffled.labels)
    assert back.task_names == shuffled.task_names
    _assert_unit_box(Dataset.from_npz(path, normalize="per_axis"))


def test_npz_keeps_a_task_without_trajectories(tmp_path: Path) -> None:
    data = Dataset(np.zeros((2, 3, 1)), np.array([1, 1]), ("empty", "full"))
    data.to_npz(tmp_path / "d.npz")
    assert Dataset.from_npz(tmp_path / "d.npz").task_names == ("empty", "full")


def test_npz_label_conventions(tmp_path: Path) -> None:
    trajectories = np.arange(24.0).reshape(4, 3, 2)
    np.savez(tmp_path / "names.npz", trajectories=trajectories, labels=["b", "a", "b", "c"])
    loaded = load_npz(tmp_path / "names.npz")
    assert loaded.task_names == ("b", "a", "c")
    assert np.array_equal(loaded.labels, [0, 1, 0, 2])
    np.savez(
        tmp_path / "named.npz",
        trajectories=trajectories,
        labels=["b", "a", "b", "c"],
        task_names=["c", "b", "a"],
    )
    assert np.array_equal(load_npz(tmp_path / "named.npz").labels, [1, 2, 1, 0])
    np.savez(tmp_path / "ints.npz", trajectories=trajectories, labels=[2, 0, 2, 0])
    loaded = Dataset.from_npz(tmp_path / "ints.npz")
    assert loaded.task_names == ("0", "1", "2")
    assert np.array_equal(loaded.of_task("2"), trajectories[[0, 2]])


def test_npz_rejects_bad_files(tmp_path: Path) -> None:
    np.savez(tmp_path / "nolabels.npz", trajectories=np.zeros((2, 3, 2)))
    with pytest.raises(ValueError, match=r"lacks \['labels'\]"):
        Dataset.from_npz(tmp_path / "nolabels.npz")
    np.savez(
        tmp_path / "unknown.npz",
        trajectories=np.zeros((2, 3, 2)),
        labels=["a", "z"],
        task_names=["a", "b"],
    )
    with pytest.raises(ValueError, match=r"labels \['z'\] are not in task_names"):
        Dataset.from_npz(tmp_path / "unknown.npz")
    np.savez(tmp_path / "nan.npz", trajectories=np.full((2, 3, 2), np.nan), labels=[0, 0])
    with pytest.raises(ValueError, match="NaN"):
        Dataset.from_npz(tmp_path / "nan.npz")


def test_csv_round_trip_is_exact(tmp_path: Path, shuffled: Dataset) -> None:
    path = tmp_path / "data.csv"
    shuffled.to_csv(path)
    assert path.read_text().splitlines()[0] == "trajectory,task,t,x,y"
    back = Dataset.from_csv(path)
    assert np.array_equal(back.trajectories, shuffled.trajectories)
    # Tasks are numbered in order of first appearance; the names of each trajectory agree.
    assert [back.task_names[k] for k in back.labels] == [
        shuffled.task_names[k] for k in shuffled.labels
    ]


def test_csv_round_trip_of_grouped_data_keeps_labels(tmp_path: Path) -> None:
    data = Dataset.builtin(("2", "7"), n_per_task=3, n_steps=20)
    data.to_csv(tmp_path / "d.csv")
    back = Dataset.from_csv(tmp_path / "d.csv")
    assert back.task_names == data.task_names
    assert np.array_equal(back.labels, data.labels)
    assert np.array_equal(back.trajectories, data.trajectories)


def test_csv_in_three_dimensions(tmp_path: Path) -> None:
    data = Dataset(np.random.default_rng(2).random((3, 4, 3)), np.array([0, 1, 0]), ("u", "v"))
    data.to_csv(tmp_path / "d.csv")
    assert (tmp_path / "d.csv").read_text().startswith("trajectory,task,t,x,y,z\n")
    assert np.array_equal(Dataset.from_csv(tmp_path / "d.csv").trajectories, data.trajectories)


def test_csv_sorts_rows_by_time_and_resamples_on_request(tmp_path: Path) -> None:
    path = tmp_path / "d.csv"
    path.write_text(
        "trajectory,task,t,x,y\n"
        "a,reach,1.0,2.0,0.0\n"
        "a,reach,0.0,0.0,0.0\n"
        "a,reach,0.5,1.0,0.0\n"
        "b,push,0.0,0.0,0.0\n"
        "b,push,1.0,0.0,4.0\n"
    )
    with pytest.raises(ValueError, match=r"differ in length \(\[2, 3\]\); pass n_steps"):
        Dataset.from_csv(path)
    data = Dataset.from_csv(path, n_steps=5)
    assert data.task_names == ("reach", "push")
    np.testing.assert_allclose(data.of_task("reach")[0, :, 0], [0, 0.5, 1, 1.5, 2])
    np.testing.assert_allclose(data.of_task("push")[0, :, 1], [0, 1, 2, 3, 4])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "the header must be"),
        ("id,task,t,x\n0,a,0,1\n", "the header must be"),
        ("trajectory,task,t\n0,a,0\n", "the header must be"),
        ("trajectory,task,t,x\n", "has no rows"),
        ("trajectory,task,t,x\n0,a,0,1\n0,a,1\n", "line 3: expected 4 fields, got 3"),
        ("trajectory,task,t,x\n0,a,0,1\n0,a,1,one\n", "line 3: could not convert"),
        ("trajectory,task,t,x\n0,a,0,1\n0,b,1,2\n", "trajectory 0 changes task from 'a' to 'b'"),
        ("trajectory,task,t,x\n0,a,0,1\n0,a,1,nan\n", "NaN"),
    ],
)
def test_csv_rejects_bad_files(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        Dataset.from_csv(path)
