"""Readers and writers of trajectory data sets.

Every reader returns :class:`LabelledTrajectories`, the three fields of a
:class:`~cvae_dmp.data.Dataset`, so that ``Dataset(*load_xxx(...))`` builds one. Readers of
external formats (MNIST strokes, the authors' digits, LASA) resample every trajectory to
``n_steps`` points and normalise it to ``[0, 1]`` (``normalize="per_axis"`` by default;
``None`` keeps the source's units). The project's own formats (npz, csv) store the
trajectories as they are and load them unchanged unless asked to normalise.

The npz layout
    ``trajectories`` float (B, L, d); ``labels`` (B,) either integers indexing
    ``task_names`` or task names (str); ``task_names`` (K,) str, optional. Without
    ``task_names``, string labels name the tasks in order of first appearance and integer
    labels ``0 .. K-1`` are named ``"0" .. "K-1"``. Optional ``context_<name>`` float
    (B, k) arrays hold per-trajectory conditions (read by :func:`load_npz_context`).

The csv layout
    A header ``trajectory,task,t,<coordinate columns>`` and one row per sample:
    ``trajectory`` an identifier, ``task`` the task name, ``t`` the sample's time, then one
    column per dimension (written as ``x,y`` for d = 2, ``x,y,z`` for d = 3, ``x0,x1,...``
    otherwise; any names are read). A trajectory's rows are ordered by ``t``; trajectories
    and tasks are numbered in order of first appearance, so a task without trajectories
    is not stored.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
import zipfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import BinaryIO, NamedTuple

import numpy as np
import scipy.io

from cvae_dmp._files import open_input, open_zip, write_atomically
from cvae_dmp.errors import CvaeDmpError, DataError, FileError, shown

from .preprocessing import NormalizeMode, ResampleBy, normalize_unit_box, resample, smooth
from .synthetic import DIGITS, synthetic_digits

PathLike = str | os.PathLike[str]

_CSV_FIXED_COLUMNS = ("trajectory", "task", "t")
#: Prefix of the npz keys that hold a data set's context arrays.
CONTEXT_PREFIX = "context_"


class LabelledTrajectories(NamedTuple):
    """Trajectories with task labels, as returned by the readers.

    Attributes
    ----------
    trajectories : ndarray, shape (B, L, d)
        The trajectories.
    labels : ndarray, shape (B,)
        Index into ``task_names`` of each trajectory (int64).
    task_names : tuple of str, length K
        The tasks' names.
    """

    trajectories: np.ndarray
    labels: np.ndarray
    task_names: tuple[str, ...]


def load_builtin(
    digits: Sequence[str] = DIGITS,
    n_per_task: int = 20,
    n_steps: int = 100,
    seed: int = 0,
    normalize: NormalizeMode | None = "per_axis",
) -> LabelledTrajectories:
    """Generate the built-in synthetic handwritten digits.

    Parameters
    ----------
    digits : sequence of str
        Digits among ``"0"`` ... ``"9"``; they name the tasks, in this order.
    n_per_task : int
        Demonstrations per digit.
    n_steps : int
        Time samples per trajectory.
    seed : int
        Seed of the generator (see :func:`~cvae_dmp.data.synthetic_digits`).
    normalize : {"per_axis", "uniform"} or None
        Normalisation (see :func:`~cvae_dmp.data.normalize_unit_box`); None keeps the
        generator's unit-square coordinates.

    Returns
    -------
    LabelledTrajectories
        ``trajectories`` of shape (len(digits) * n_per_task, n_steps, 2).
    """
    trajectories, labels = synthetic_digits(digits, n_per_task, n_steps, seed)
    return LabelledTrajectories(_normalized(trajectories, normalize), labels, tuple(digits))


def load_smnist(
    path: PathLike,
    digits: Sequence[str] | None = None,
    n_per_task: int | None = None,
    n_steps: int = 100,
    seed: int = 0,
    normalize: NormalizeMode | None = "per_axis",
    smoothing: float = 2.0,
) -> LabelledTrajectories:
    """Read MNIST pen-stroke sequences from the digit-stroke npz layout.

    The file holds ``points`` int (P, 4) rows ``x, y, eos, eod`` in the 28 x 28 MNIST
    frame (y down), ``offsets`` int (N + 1,) delimiting sequence ``i`` as
    ``points[offsets[i]:offsets[i + 1]]`` and ``labels`` int (N,) the digits. The strokes of
    a digit are joined in their order into one path (a pen lift becomes a straight
    connecting segment), y is flipped to point up, and the path is resampled at equal
    arclength (the sequences carry no timing) and smoothed.

    Parameters
    ----------
    path : str or os.PathLike
        The npz file.
    digits : sequence of str, optional
        Digits to read, in this order; default all digits in the file, ascending.
    n_per_task : int, optional
        Sequences per digit, drawn at random without replacement (kept in file order);
        default all of them.
    n_steps : int
        Points per trajectory.
    seed : int
        Seed of the draw of ``n_per_task`` sequences.
    normalize : {"per_axis", "uniform"} or None
        Normalisation of each trajectory; None keeps pixel units.
    smoothing : float
        Standard deviation, in resampled points, of a Gaussian filter along the path that
        rounds off the pixel staircase of the thinned MNIST strokes; 0 disables it.

    Returns
    -------
    LabelledTrajectories
        ``trajectories`` of shape (B, n_steps, 2), grouped by digit.

    Raises
    ------
    DataError
        If the file is not a readable npz file, lacks a key, its arrays are inconsistent
        (offsets outside the points, a label per sequence), a digit is not in the file, or
        ``n_per_task`` exceeds the sequences of a digit.
    """
    data = _read_npz(path, ("points", "offsets", "labels"))
    points = real_array(data["points"], f"{path}: points")
    offsets = real_array(data["offsets"], f"{path}: offsets", kinds="iu")
    file_labels = real_array(data["labels"], f"{path}: labels", kinds="iu")
    if points.ndim != 2 or points.shape[1] < 2:
        raise DataError(f"{path}: points must have shape (P, 4), got {points.shape}")
    if file_labels.ndim != 1 or offsets.shape != (len(file_labels) + 1,):
        raise DataError(
            f"{path}: offsets must have shape (N + 1,) for labels of shape (N,), got "
            f"{offsets.shape} and {file_labels.shape}"
        )
    if offsets[0] < 0 or offsets[-1] > len(points) or (offsets[1:] < offsets[:-1] + 2).any():
        raise DataError(
            f"{path}: offsets must increase from >= 0 to <= {len(points)} (the points) with "
            f"at least 2 points per sequence"
        )
    points = points[:, :2].astype(np.float64)
    file_labels = file_labels.astype(np.int64)
    present = tuple(str(digit) for digit in np.unique(file_labels))
    names = present if digits is None else tuple(digits)
    missing = [name for name in names if name not in present]
    if missing:
        raise DataError(f"digits {missing} are not in {path}; it has {list(present)}")
    rng = np.random.default_rng(seed)
    paths, labels = [], []
    for task, name in enumerate(names):
        chosen = np.flatnonzero(file_labels == int(name))
        if n_per_task is not None:
            if n_per_task > len(chosen):
                raise DataError(
                    f"n_per_task = {n_per_task} but {path} has {len(chosen)} of digit {name}"
                )
            chosen = np.sort(rng.choice(chosen, size=n_per_task, replace=False))
        for index in chosen:
            stroke = points[offsets[index] : offsets[index + 1]] * np.array([1.0, -1.0])
            paths.append(smooth(resample(stroke, n_steps, by="arclength"), smoothing))
        labels += [task] * len(chosen)
    return LabelledTrajectories(
        _normalized(np.stack(paths), normalize), np.array(labels, dtype=np.int64), names
    )


def load_author_digits(
    directory: PathLike,
    digits: Sequence[str] = ("1", "2", "3", "7"),
    n_steps: int = 100,
    normalize: NormalizeMode | None = "per_axis",
    by: ResampleBy = "index",
) -> LabelledTrajectories:
    """Read the paper authors' demonstrations, one ``<digit>.txt`` file per digit.

    Each line of a file is ``x,y`` in pixels. The authors' orientation is applied: rotate
    by +90 degrees, ``(x, y) -> (-y, x)``, then negate x, which together give
    ``(y, x)``; the digits then stand upright.

    Parameters
    ----------
    directory : str or os.PathLike
        Folder holding the ``.txt`` files.
    digits : sequence of str
        Digits to read (file stems), in this order; each is one task with one trajectory.
    n_steps : int
        Points per trajectory.
    normalize : {"per_axis", "uniform"} or None
        Normalisation of each trajectory; None keeps pixel units.
    by : {"index", "arclength"}
        Resampling; the files are sampled at a fixed rate, so ``"index"`` keeps the
        writer's speed.

    Returns
    -------
    LabelledTrajectories
        ``trajectories`` of shape (len(digits), n_steps, 2).

    Raises
    ------
    FileNotFoundError
        If a digit's file is missing.
    DataError
        If a file does not hold rows of two finite numbers.
    """
    paths = []
    for name in digits:
        file = Path(directory) / f"{name}.txt"
        with _text(file) as stream:
            try:
                points = np.loadtxt(stream, delimiter=",", ndmin=2)
            except ValueError as error:
                raise DataError(f"{file} must hold lines 'x,y' of numbers: {error}") from None
        if points.shape[1] != 2 or points.shape[0] == 0 or not np.isfinite(points).all():
            raise DataError(f"{file} must hold lines 'x,y'; got an array of shape {points.shape}")
        paths.append(resample(points[:, ::-1], n_steps, by=by))
    names = tuple(digits)
    labels = np.arange(len(names), dtype=np.int64)
    return LabelledTrajectories(_normalized(np.stack(paths), normalize), labels, names)


def load_lasa(
    paths: PathLike | Sequence[PathLike],
    n_steps: int = 100,
    normalize: NormalizeMode | None = "per_axis",
    by: ResampleBy = "index",
) -> LabelledTrajectories:
    """Read LASA handwriting shapes, one ``.mat`` file per task.

    A file holds a cell array ``demos`` of structs, each with a field ``pos`` of shape
    (d, n) (d = 2 in the LASA set, n samples at a fixed rate). A task is named by its file's
    stem (``CShape.mat`` -> ``"CShape"``).

    Parameters
    ----------
    paths : str or os.PathLike, or a sequence of them
        ``.mat`` files, or one folder whose ``*.mat`` files are read in name order.
    n_steps : int
        Points per trajectory.
    normalize : {"per_axis", "uniform"} or None
        Normalisation of each trajectory; None keeps the recorded units.
    by : {"index", "arclength"}
        Resampling; ``"index"`` keeps the recorded speed.

    Returns
    -------
    LabelledTrajectories
        ``trajectories`` of shape (total demos, n_steps, d), grouped by file.

    Raises
    ------
    DataError
        If no file is given or found, two files share a stem, a file is not a readable
        ``.mat`` file, lacks ``demos`` or a real demo ``pos``, or the demos differ in
        dimension.
    """
    if isinstance(paths, str | os.PathLike) and Path(paths).is_dir():
        files = sorted(Path(paths).glob("*.mat"))
    elif isinstance(paths, str | os.PathLike):
        files = [Path(paths)]
    else:
        files = [Path(path) for path in paths]
    if not files:
        raise DataError(f"no .mat files in {paths}")
    names = tuple(file.stem for file in files)
    if len(set(names)) != len(names):
        raise DataError(f"task names (file stems) must be distinct, got {list(names)}")
    trajectories, labels = [], []
    for task, file in enumerate(files):
        demos = _lasa_positions(file)
        trajectories += [resample(position, n_steps, by=by) for position in demos]
        labels += [task] * len(demos)
    if len({trajectory.shape for trajectory in trajectories}) != 1:
        raise DataError(f"demos in {[str(file) for file in files]} differ in dimension")
    return LabelledTrajectories(
        _normalized(np.stack(trajectories), normalize), np.array(labels, dtype=np.int64), names
    )


def _lasa_positions(file: Path) -> list[np.ndarray]:
    """The positions of the demos in a LASA ``.mat`` file, each of shape (n, d)."""
    try:
        with open_input(file) as stream:
            variables = scipy.io.loadmat(stream, squeeze_me=True, struct_as_record=False)
    except (FileNotFoundError, FileError):
        raise
    except Exception as error:  # scipy raises many types (MatReadError, ValueError, ...)
        raise DataError(
            f"{file}: not a readable .mat file ({type(error).__name__}: {error})"
        ) from None
    if "demos" not in variables:
        found = sorted(name for name in variables if not name.startswith("__"))
        raise DataError(f"{file} has no variable 'demos'; it has {found}")
    positions = []
    for demo in np.atleast_1d(variables["demos"]):
        position = getattr(demo, "pos", None)
        if position is None or np.ndim(position) != 2:
            raise DataError(f"every demo in {file} needs a field 'pos' of shape (d, n)")
        pos = real_array(position, f"{file}: demo pos")
        positions.append(pos.astype(np.float64).T)
    if not positions:
        raise DataError(f"{file} has no demos")
    return positions


def load_npz(path: PathLike, normalize: NormalizeMode | None = None) -> LabelledTrajectories:
    """Read trajectories in the npz layout (see the module's documentation).

    Parameters
    ----------
    path : str or os.PathLike
        The npz file.
    normalize : {"per_axis", "uniform"} or None
        Normalisation; None (default) keeps the stored values.

    Returns
    -------
    LabelledTrajectories
        ``trajectories`` of shape (B, L, d) as stored.

    Raises
    ------
    DataError
        If the file is not a readable npz file, ``trajectories`` or ``labels`` is missing,
        an array has the wrong dtype (complex, bytes, object) or rank, a string label is
        not in ``task_names``, or integer labels without ``task_names`` are negative or
        not below the number of trajectories.
    """
    data = _read_npz(path, ("trajectories", "labels"), optional=("task_names",))
    trajectories = real_array(data["trajectories"], f"{path}: trajectories")
    if trajectories.ndim != 3:
        raise DataError(f"{path}: trajectories must have shape (B, L, d), got {trajectories.shape}")
    stored = data["labels"]
    given_names = None
    if "task_names" in data:
        given_names = tuple(_strings(data["task_names"], f"{path}: task_names"))
    if stored.dtype.kind == "U":
        label_names = _strings(stored, f"{path}: labels")
        names = _names_in_order(label_names) if given_names is None else given_names
        labels = _label_indices(label_names, names, path)
    else:
        labels = real_array(stored, f"{path}: labels (integers or str)", kinds="iu")
        if given_names is not None:
            names = given_names
        else:
            # Unnamed tasks 0 .. K-1: K is bounded by the trajectories, not by a label.
            outside = (labels < 0) | (labels >= len(trajectories))
            if labels.ndim != 1 or outside.any():
                raise DataError(
                    f"{path}: without task_names, labels must be integers in [0, "
                    f"{len(trajectories)}) (one per trajectory); store task_names for others"
                )
            names = tuple(str(task) for task in range(int(labels.max(initial=-1)) + 1))
    return LabelledTrajectories(_normalized(trajectories, normalize), labels, names)


def load_npz_context(path: PathLike) -> dict[str, np.ndarray]:
    """The ``context_<name>`` arrays of an npz file, by ``name``.

    Parameters
    ----------
    path : str or os.PathLike
        The npz file.

    Returns
    -------
    dict of str to ndarray
        Each stored array (shape (B, k) as written by :func:`save_npz`); empty if there are
        none. :class:`~cvae_dmp.data.Dataset` validates them.

    Raises
    ------
    DataError
        If the file is not a readable npz file (see :func:`load_npz`).
    """
    data = _read_npz(path, (), prefix=CONTEXT_PREFIX)
    return {key[len(CONTEXT_PREFIX) :]: values for key, values in data.items()}


def save_npz(
    path: PathLike,
    trajectories: np.ndarray,
    labels: np.ndarray,
    task_names: Sequence[str],
    context: Mapping[str, np.ndarray] | None = None,
) -> None:
    """Write trajectories in the npz layout, with integer labels and ``task_names``.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write, used as given (no ``.npz`` is appended); written atomically
        (:func:`cvae_dmp._files.write_atomically`), never over a FIFO, device or folder.
    trajectories : ndarray, shape (B, L, d)
        The trajectories.
    labels : ndarray, shape (B,)
        Index into ``task_names`` of each trajectory.
    task_names : sequence of str, length K
        The tasks' names.
    context : mapping of str to ndarray, optional
        Per-trajectory arrays (B, k), stored as ``context_<name>``.
    """
    extra = {f"{CONTEXT_PREFIX}{name}": np.asarray(v) for name, v in (context or {}).items()}
    arrays = {
        "trajectories": np.asarray(trajectories),
        "labels": np.asarray(labels, dtype=np.int64),
        "task_names": np.array(list(task_names), dtype=str),
        **extra,
    }
    write_atomically(path, lambda stream: np.savez(stream, **arrays))


def load_csv(
    path: PathLike,
    n_steps: int | None = None,
    normalize: NormalizeMode | None = None,
    by: ResampleBy = "index",
) -> LabelledTrajectories:
    """Read trajectories in the csv layout (see the module's documentation).

    Parameters
    ----------
    path : str or os.PathLike
        The csv file.
    n_steps : int, optional
        Resample every trajectory to this many points; by default all trajectories must
        have the same number of rows, which becomes L.
    normalize : {"per_axis", "uniform"} or None
        Normalisation; None (default) keeps the stored values.
    by : {"index", "arclength"}
        Resampling used with ``n_steps``.

    Returns
    -------
    LabelledTrajectories
        ``trajectories`` of shape (B, L, d), in order of first appearance.

    Raises
    ------
    DataError
        If the header is not ``trajectory,task,t,...`` with at least one coordinate
        column, a row has the wrong number of fields or a non-number, a time is not finite
        or repeats within a trajectory, the file has no rows, a trajectory changes task,
        or lengths differ without ``n_steps``.
    """
    samples: dict[str, list[tuple[float, list[float]]]] = {}
    task_of: dict[str, str] = {}
    with _text(path) as file:
        reader = csv.reader(file)
        header = next(reader, [])
        if tuple(header[:3]) != _CSV_FIXED_COLUMNS or len(header) < 4:
            raise DataError(
                f"{path}: the header must be 'trajectory,task,t,' and coordinate columns, "
                f"got {header}"
            )
        for row in reader:
            if len(row) != len(header):
                raise DataError(
                    f"{path}, line {reader.line_num}: expected {len(header)} fields, got {len(row)}"
                )
            trajectory, task = row[0], row[1]
            if task_of.setdefault(trajectory, task) != task:
                raise DataError(
                    f"{path}, line {reader.line_num}: trajectory {trajectory} changes task "
                    f"from {task_of[trajectory]!r} to {task!r}"
                )
            try:
                values = [float(value) for value in row[2:]]
            except ValueError as error:
                raise DataError(f"{path}, line {reader.line_num}: {error}") from None
            if not math.isfinite(values[0]):
                raise DataError(
                    f"{path}, line {reader.line_num}: the time t must be finite, got {row[2]!r}"
                )
            samples.setdefault(trajectory, []).append((values[0], values[1:]))
    if not samples:
        raise DataError(f"{path} has no rows")
    for trajectory, rows in samples.items():
        if len({time for time, _ in rows}) != len(rows):
            raise DataError(
                f"{path}: trajectory {trajectory} has two rows at the same time t; the "
                f"order of its samples is ambiguous"
            )
    paths = [
        np.array([point for _, point in sorted(rows, key=lambda row: row[0])])
        for rows in samples.values()
    ]
    if n_steps is not None:
        paths = [resample(points, n_steps, by=by) for points in paths]
    elif len({len(points) for points in paths}) != 1:
        raise DataError(
            f"{path}: trajectories differ in length "
            f"({sorted({len(points) for points in paths})}); pass n_steps to resample them"
        )
    names = _names_in_order(list(task_of.values()))
    labels = _label_indices(list(task_of.values()), names, path)
    return LabelledTrajectories(_normalized(np.stack(paths), normalize), labels, names)


def save_csv(
    path: PathLike, trajectories: np.ndarray, labels: np.ndarray, task_names: Sequence[str]
) -> None:
    """Write trajectories in the csv layout, with times ``t = linspace(0, 1, L)``.

    Values are written at full precision (Python's shortest round-trip repr).

    Parameters
    ----------
    path : str or os.PathLike
        The file to write, atomically (:func:`cvae_dmp._files.write_atomically`), never
        over a FIFO, device or folder.
    trajectories : ndarray, shape (B, L, d)
        The trajectories.
    labels : ndarray, shape (B,)
        Index into ``task_names`` of each trajectory.
    task_names : sequence of str, length K
        The tasks' names.

    Raises
    ------
    FileError
        If ``path`` exists and is not a regular file.
    OSError
        If the file cannot be written.
    """
    trajectories = np.asarray(trajectories, dtype=np.float64)
    n_dims = trajectories.shape[2]
    if n_dims <= 3:
        coordinates = ["x", "y", "z"][:n_dims]
    else:
        coordinates = [f"x{axis}" for axis in range(n_dims)]
    times = np.linspace(0.0, 1.0, trajectories.shape[1]).tolist()

    def write(stream: BinaryIO) -> None:
        text = io.TextIOWrapper(stream, encoding="utf-8", newline="")
        writer = csv.writer(text)
        writer.writerow([*_CSV_FIXED_COLUMNS, *coordinates])
        for index, (trajectory, label) in enumerate(zip(trajectories, labels, strict=True)):
            task = task_names[int(label)]
            for time, point in zip(times, trajectory.tolist(), strict=True):
                writer.writerow([index, task, time, *point])
        text.flush()
        text.detach()  # the writer closes the stream

    write_atomically(path, write)


def real_array(values: object, name: str, kinds: str = "iuf") -> np.ndarray:
    """``values`` as an array of one of the dtype ``kinds``, never converted silently.

    Parameters
    ----------
    values : array_like
    name : str
        Named in the error.
    kinds : str
        Accepted numpy dtype kinds (``"iuf"``: integers and floats).

    Returns
    -------
    ndarray
        A view of ``values`` where possible.

    Raises
    ------
    DataError
        For masked values, ragged nested sequences, or another dtype (complex, bool,
        bytes, str, object).
    """
    if isinstance(values, np.ma.MaskedArray):
        if np.ma.getmaskarray(values).any():
            raise DataError(f"{name}: a masked array with masked values; fill or drop them")
        values = np.ma.getdata(values)
    try:
        array = np.asarray(values)
    except ValueError:
        raise DataError(f"{name}: ragged nested sequences, not a rectangular array") from None
    if array.dtype.kind not in kinds:
        wanted = "integers" if kinds == "iu" else "real numbers"
        raise DataError(f"{name}: must be {wanted}, got dtype {array.dtype}")
    return array


@contextlib.contextmanager
def _text(path: PathLike) -> Iterator[io.TextIOWrapper]:
    """A regular file (:func:`cvae_dmp._files.open_input`) read as UTF-8 text; bytes that
    are not text or a csv that cannot be parsed (a NUL byte) are a DataError."""
    with open_input(path) as stream, io.TextIOWrapper(stream, encoding="utf-8", newline="") as text:
        try:
            yield text
        except (UnicodeDecodeError, csv.Error) as error:
            raise DataError(f"{os.fspath(path)}: not a text file ({error})") from None


def _normalized(trajectories: np.ndarray, mode: NormalizeMode | None) -> np.ndarray:
    """``trajectories`` (B, L, d) normalised by ``mode``, or unchanged for None."""
    return trajectories if mode is None else normalize_unit_box(trajectories, mode)


def _read_npz(
    path: PathLike, keys: Sequence[str], optional: Sequence[str] = (), prefix: str | None = None
) -> dict[str, np.ndarray]:
    """The arrays ``keys`` (required), ``optional`` (where present) and every member whose
    name starts with ``prefix`` of an npz file, each read and checked before use.

    The file must be a regular file (a FIFO or a device is refused unread) holding a zip
    archive whose member names are distinct; a member read must be an ``.npy`` array of a
    dtype without objects (no pickles) whose declared shape matches its stored size
    (checked before anything is allocated) and whose CRC-32 matches.

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    FileError
        If ``path`` is not a regular file.
    DataError
        If the file is not a readable npz archive (empty, truncated, corrupt, an ``.npy``
        file, repeated or damaged members, a pickle or object array, a declared shape that
        does not match the data, a member larger than memory) or lacks a key of ``keys``.
    """
    name = os.fspath(path)
    with open_input(path) as stream:
        try:
            if stream.read(len(np.lib.format.MAGIC_PREFIX)) == np.lib.format.MAGIC_PREFIX:
                raise DataError(f"{name}: an .npy array, not an .npz archive")
            stream.seek(0)
            with open_zip(stream, name) as archive:
                members: dict[str, zipfile.ZipInfo] = {}
                for info in archive.infolist():
                    key = info.filename.removesuffix(".npy")
                    if key in members:
                        raise DataError(f"{name}: the array {key!r} is stored twice")
                    members[key] = info
                missing = [key for key in keys if key not in members]
                if missing:
                    raise DataError(f"{name} lacks {missing}; it has {sorted(members)}")
                wanted = [
                    key
                    for key in members
                    if key in keys
                    or key in optional
                    or (prefix is not None and key.startswith(prefix))
                ]
                return {key: _npz_member(archive, members[key], name) for key in wanted}
        except (CvaeDmpError, FileNotFoundError):
            raise
        except (OSError, ValueError, EOFError, MemoryError, zipfile.BadZipFile) as error:
            raise DataError(
                f"{name}: not a readable npz file ({type(error).__name__}: {error})"
            ) from None


def _npz_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo, name: str) -> np.ndarray:
    """The ``.npy`` array of one member, its header checked before its data is allocated."""
    key = info.filename.removesuffix(".npy")
    with archive.open(info) as member:
        version = np.lib.format.read_magic(member)
        readers = {
            (1, 0): np.lib.format.read_array_header_1_0,
            (2, 0): np.lib.format.read_array_header_2_0,
        }
        if version not in readers:
            raise DataError(f"{name}: the array {key!r} has the unsupported .npy version {version}")
        try:
            shape, fortran, dtype = readers[version](member)
        except Exception as error:  # numpy's header parser raises many types (TokenError, ...)
            raise DataError(
                f"{name}: the array {key!r} has a damaged .npy header ({type(error).__name__})"
            ) from None
        if dtype.hasobject:
            raise DataError(
                f"{name}: the array {key!r} holds Python objects (dtype {dtype}), which are "
                f"not read (they would need pickle)"
            )
        size = math.prod(shape) * dtype.itemsize
        stored = info.file_size - member.tell()
        if size != stored:
            raise DataError(
                f"{name}: the array {key!r} declares shape {shape} of {dtype} "
                f"({shown(size)} bytes) but stores {shown(stored)} bytes"
            )
        data = bytearray(size)
        if member.readinto(data) != size or member.read(1):  # reading to the end checks the CRC
            raise DataError(f"{name}: the array {key!r} is truncated")
    array = np.frombuffer(data, dtype=dtype)
    return array.reshape(shape[::-1]).T if fortran else array.reshape(shape)


def _strings(values: np.ndarray, name: str) -> list[str]:
    """A one-dimensional str array as a list; bytes and other dtypes are errors."""
    if values.dtype.kind != "U" or values.ndim != 1:
        raise DataError(
            f"{name}: expected a one-dimensional array of str, got dtype {values.dtype} and "
            f"shape {values.shape} (store names as str, not bytes)"
        )
    return values.tolist()


def _names_in_order(labels: Sequence[str]) -> tuple[str, ...]:
    """The distinct values of ``labels`` in order of first appearance."""
    return tuple(dict.fromkeys(labels))


def _label_indices(labels: Sequence[str], names: tuple[str, ...], path: PathLike) -> np.ndarray:
    """Index into ``names`` of every label, shape (len(labels),) int64."""
    index = {name: task for task, name in enumerate(names)}
    unknown = sorted(set(labels) - set(index))
    if unknown:
        raise DataError(f"{path}: labels {unknown} are not in task_names {list(names)}")
    return np.array([index[label] for label in labels], dtype=np.int64)
