"""The :class:`Dataset` of labelled demonstrations."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from cvae_dmp.errors import DataError, UnknownTaskError

from . import loaders
from .loaders import PathLike, real_array
from .preprocessing import NormalizeMode, ResampleBy
from .synthetic import DIGITS


@dataclass(frozen=True, eq=False, repr=False)
class Dataset:
    """Demonstrations of several tasks: equally long trajectories with task labels.

    The arrays are validated and stored as read-only float64 / int64 copies.

    Parameters
    ----------
    trajectories : ndarray, shape (B, L, d)
        B trajectories of L >= 2 samples in d dimensions; finite values.
    labels : ndarray, shape (B,)
        Integer index into ``task_names`` of each trajectory.
    task_names : tuple of str, length K
        Distinct, non-empty names of the tasks; a task may have no trajectories.
    context : mapping of str to ndarray, optional
        Per-trajectory conditions by name (e.g. a robot demo's ``object`` and ``goal``
        positions): each an array of shape (B, k), finite. Stored as a dict of read-only
        float64 copies; empty by default.

    Raises
    ------
    DataError
        (a :class:`~cvae_dmp.CvaeDmpError`) if a field has the wrong shape or type
        (complex, bytes, object, masked or ragged values), the set is empty, L < 2, a value
        is not finite, a label is out of range, the task names are empty or repeated, or a
        context entry is not a finite (B, k) array with a non-empty name.
    """

    trajectories: np.ndarray
    labels: np.ndarray
    task_names: tuple[str, ...]
    context: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        trajectories = _checked_trajectories(self.trajectories)
        task_names = _checked_task_names(self.task_names)
        labels = _checked_labels(self.labels, trajectories.shape[0], len(task_names))
        context = _checked_context(self.context, trajectories.shape[0])
        object.__setattr__(self, "trajectories", trajectories)
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "task_names", task_names)
        object.__setattr__(self, "context", context)

    # ---------------------------------------------------------------- loaders

    @classmethod
    def builtin(
        cls,
        digits: Sequence[str] = DIGITS,
        n_per_task: int = 20,
        n_steps: int = 100,
        seed: int = 0,
        normalize: NormalizeMode | None = "per_axis",
    ) -> Dataset:
        """The built-in synthetic handwritten digits; see :func:`~cvae_dmp.data.load_builtin`.

        Parameters
        ----------
        digits : sequence of str
            Digits among ``"0"`` ... ``"9"`` (the tasks, in this order).
        n_per_task : int
            Demonstrations per digit.
        n_steps : int
            Time samples per trajectory (L).
        seed : int
            Seed; the same seed gives the same data.
        normalize : {"per_axis", "uniform"} or None
            Normalisation to the unit box; None keeps the generator's coordinates.

        Returns
        -------
        Dataset
            ``trajectories`` of shape (len(digits) * n_per_task, n_steps, 2).
        """
        return cls(*loaders.load_builtin(digits, n_per_task, n_steps, seed, normalize))

    @classmethod
    def from_smnist(
        cls,
        path: PathLike,
        digits: Sequence[str] | None = None,
        n_per_task: int | None = None,
        n_steps: int = 100,
        seed: int = 0,
        normalize: NormalizeMode | None = "per_axis",
        smoothing: float = 2.0,
    ) -> Dataset:
        """MNIST digit strokes (npz layout); see :func:`~cvae_dmp.data.load_smnist`.

        Returns
        -------
        Dataset
            ``trajectories`` of shape (B, n_steps, 2), tasks named by digit.
        """
        return cls(
            *loaders.load_smnist(path, digits, n_per_task, n_steps, seed, normalize, smoothing)
        )

    @classmethod
    def from_author_digits(
        cls,
        directory: PathLike,
        digits: Sequence[str] = ("1", "2", "3", "7"),
        n_steps: int = 100,
        normalize: NormalizeMode | None = "per_axis",
        by: ResampleBy = "index",
    ) -> Dataset:
        """The authors' one demonstration per digit; see :func:`~cvae_dmp.data.load_author_digits`.

        Returns
        -------
        Dataset
            ``trajectories`` of shape (len(digits), n_steps, 2).
        """
        return cls(*loaders.load_author_digits(directory, digits, n_steps, normalize, by))

    @classmethod
    def from_lasa(
        cls,
        paths: PathLike | Sequence[PathLike],
        n_steps: int = 100,
        normalize: NormalizeMode | None = "per_axis",
        by: ResampleBy = "index",
    ) -> Dataset:
        """LASA handwriting ``.mat`` files, one task each; see :func:`~cvae_dmp.data.load_lasa`.

        Returns
        -------
        Dataset
            ``trajectories`` of shape (B, n_steps, d), tasks named by file stem.
        """
        return cls(*loaders.load_lasa(paths, n_steps, normalize, by))

    @classmethod
    def from_npz(cls, path: PathLike, normalize: NormalizeMode | None = None) -> Dataset:
        """Trajectories in the npz layout; see :func:`~cvae_dmp.data.load_npz`.

        Returns
        -------
        Dataset
            ``trajectories`` of shape (B, L, d) as stored, with the stored ``context``
            (see :func:`~cvae_dmp.data.load_npz_context`).
        """
        return cls(*loaders.load_npz(path, normalize), context=loaders.load_npz_context(path))

    @classmethod
    def from_csv(
        cls,
        path: PathLike,
        n_steps: int | None = None,
        normalize: NormalizeMode | None = None,
        by: ResampleBy = "index",
    ) -> Dataset:
        """Trajectories in the csv layout; see :func:`~cvae_dmp.data.load_csv`.

        Returns
        -------
        Dataset
            ``trajectories`` of shape (B, L, d).
        """
        return cls(*loaders.load_csv(path, n_steps, normalize, by))

    def to_npz(self, path: PathLike) -> None:
        """Write the data set in the npz layout (read back by :meth:`from_npz`).

        The context is stored as ``context_<name>`` arrays.

        Parameters
        ----------
        path : str or os.PathLike
            The file to write, used as given.
        """
        loaders.save_npz(path, self.trajectories, self.labels, self.task_names, self.context)

    def to_csv(self, path: PathLike) -> None:
        """Write the data set in the csv layout (read back by :meth:`from_csv`); the
        csv layout has no context.

        Parameters
        ----------
        path : str or os.PathLike
            The file to write.
        """
        loaders.save_csv(path, self.trajectories, self.labels, self.task_names)

    # ---------------------------------------------------------------- queries

    @property
    def n_tasks(self) -> int:
        """Number of tasks K (the length of ``task_names``)."""
        return len(self.task_names)

    @property
    def n_dims(self) -> int:
        """Dimension d of a trajectory's points."""
        return self.trajectories.shape[2]

    @property
    def n_steps(self) -> int:
        """Samples per trajectory L."""
        return self.trajectories.shape[1]

    def __len__(self) -> int:
        """Number of trajectories B."""
        return self.trajectories.shape[0]

    def __repr__(self) -> str:
        return (
            f"Dataset(B={len(self)}, L={self.n_steps}, d={self.n_dims}, "
            f"task_names={self.task_names})"
        )

    def task_index(self, name: str) -> int:
        """The label of a task.

        Parameters
        ----------
        name : str
            A task name.

        Returns
        -------
        int
            Its index in ``task_names``.

        Raises
        ------
        UnknownTaskError
            (a KeyError and a ValueError) if there is no such task; the message lists the
            known tasks.
        """
        try:
            return self.task_names.index(name)
        except ValueError:
            raise UnknownTaskError(
                f"unknown task {name!r}; known tasks: {list(self.task_names)}"
            ) from None

    def of_task(self, name: str) -> np.ndarray:
        """The trajectories of one task.

        Parameters
        ----------
        name : str
            A task name.

        Returns
        -------
        ndarray, shape (n, L, d)
            Its n trajectories (a copy), in data set order; n may be 0.
        """
        return self.trajectories[self.labels == self.task_index(name)]

    def subset(self, tasks: Sequence[str]) -> Dataset:
        """The data set restricted to some tasks.

        Parameters
        ----------
        tasks : sequence of str
            Distinct task names; they become the new ``task_names``, in this order.

        Returns
        -------
        Dataset
            The trajectories of these tasks (and their context), in data set order,
            relabelled.

        Raises
        ------
        UnknownTaskError
            If a name is not a task of this data set.
        DataError
            If ``tasks`` is a bare string, empty or repeats a name, or the tasks have no
            trajectories.
        """
        if isinstance(tasks, str):
            raise DataError(f"tasks must be a sequence of names, e.g. [{tasks!r}], not a str")
        tasks = tuple(tasks)
        if not tasks or len(set(tasks)) != len(tasks):
            raise DataError(f"tasks must be non-empty and distinct, got {list(tasks)}")
        old_labels = np.array([self.task_index(name) for name in tasks], dtype=np.int64)
        relabel = np.full(self.n_tasks, -1, dtype=np.int64)
        relabel[old_labels] = np.arange(len(tasks))
        keep = relabel[self.labels] >= 0
        if not keep.any():
            raise DataError(f"tasks {list(tasks)} have no trajectories")
        context = {name: values[keep] for name, values in self.context.items()}
        return type(self)(self.trajectories[keep], relabel[self.labels[keep]], tasks, context)

    def joined(self, other: Dataset) -> Dataset:
        """This data set followed by another of other tasks.

        Parameters
        ----------
        other : Dataset
            Trajectories of the same length and dimension, of tasks this one lacks, with
            the same context entries (names and widths).

        Returns
        -------
        Dataset
            ``task_names + other.task_names``; the trajectories and context of both, in
            that order.

        Raises
        ------
        DataError
            For a task in both, trajectories of another shape, or other context entries.
        """
        shared = [name for name in other.task_names if name in self.task_names]
        if shared:
            raise DataError(f"joined: tasks {shared} are in both data sets")
        if other.trajectories.shape[1:] != self.trajectories.shape[1:]:
            raise DataError(
                f"joined: trajectories of (L, d) = {other.trajectories.shape[1:]}, this data "
                f"set's are {self.trajectories.shape[1:]}"
            )
        widths = {name: v.shape[1] for name, v in self.context.items()}
        other_widths = {name: v.shape[1] for name, v in other.context.items()}
        if widths != other_widths:
            raise DataError(
                f"joined: context entries {other_widths} differ from this data set's {widths}"
            )
        return type(self)(
            np.concatenate((self.trajectories, other.trajectories)),
            np.concatenate((self.labels, other.labels + self.n_tasks)),
            self.task_names + other.task_names,
            {name: np.concatenate((v, other.context[name])) for name, v in self.context.items()},
        )


def _read_only(array: np.ndarray) -> np.ndarray:
    """``array`` with its writeable flag cleared."""
    array.flags.writeable = False
    return array


def _checked_trajectories(trajectories: np.ndarray) -> np.ndarray:
    """A validated read-only float64 copy of ``trajectories``, shape (B, L, d)."""
    array = real_array(trajectories, "Dataset.trajectories").astype(np.float64)
    if array.ndim != 3:
        raise DataError(f"Dataset.trajectories must have shape (B, L, d), got shape {array.shape}")
    n_trajectories, n_steps, n_dims = array.shape
    if n_trajectories == 0:
        raise DataError("Dataset.trajectories is empty (B = 0): a data set needs trajectories")
    if n_steps < 2:
        raise DataError(f"Dataset.trajectories needs L >= 2 steps, got L = {n_steps}")
    if n_dims == 0:
        raise DataError("Dataset.trajectories needs d >= 1 dimensions, got d = 0")
    bad = ~np.isfinite(array)
    if bad.any():
        trajectory, step, _ = np.argwhere(bad)[0]
        raise DataError(
            f"Dataset.trajectories has {int(bad.sum())} NaN or infinite values, the first "
            f"in trajectory {trajectory} at step {step}"
        )
    return _read_only(array)


def _checked_task_names(task_names: Sequence[str]) -> tuple[str, ...]:
    """``task_names`` as a tuple of distinct non-empty strings."""
    if isinstance(task_names, str):
        raise DataError(f"Dataset.task_names must be a sequence of str, not the str {task_names!r}")
    if np.ndim(task_names) != 1:
        raise DataError(f"Dataset.task_names must be a sequence of str, got {task_names!r}")
    names = tuple(str(name) if isinstance(name, np.str_) else name for name in task_names)
    if not names:
        raise DataError("Dataset.task_names is empty: a data set needs at least one task")
    if not all(isinstance(name, str) and name for name in names):
        raise DataError(f"Dataset.task_names must be non-empty strings, got {list(names)}")
    if len(set(names)) != len(names):
        raise DataError(f"Dataset.task_names must be distinct, got {list(names)}")
    return names


def _checked_labels(labels: np.ndarray, n_trajectories: int, n_tasks: int) -> np.ndarray:
    """A validated read-only int64 copy of ``labels``, shape (n_trajectories,)."""
    array = real_array(labels, "Dataset.labels", kinds="iu")
    if array.shape != (n_trajectories,):
        raise DataError(
            f"Dataset.labels must have shape (B,) = ({n_trajectories},), got shape {array.shape}"
        )
    outside = np.flatnonzero((array < 0) | (array >= n_tasks))
    if outside.size:
        raise DataError(
            f"Dataset.labels must index task_names (0 <= label < {n_tasks}); label "
            f"{array[outside[0]]} at position {outside[0]} is out of range"
        )
    return _read_only(array.astype(np.int64))


def _checked_context(
    context: Mapping[str, np.ndarray], n_trajectories: int
) -> dict[str, np.ndarray]:
    """Validated read-only float64 copies of the ``context`` arrays, each (n_trajectories, k)."""
    if not isinstance(context, Mapping):
        raise DataError(f"Dataset.context must be a mapping of names to arrays, got {context!r}")
    checked = {}
    for name, values in context.items():
        if not isinstance(name, str) or not name:
            raise DataError(f"Dataset.context names must be non-empty strings, got {name!r}")
        array = real_array(values, f"Dataset.context[{name!r}]").astype(np.float64)
        if array.ndim != 2 or array.shape[0] != n_trajectories:
            raise DataError(
                f"Dataset.context[{name!r}] must have shape (B, k) = ({n_trajectories}, k), "
                f"got shape {array.shape}"
            )
        if not np.isfinite(array).all():
            raise DataError(f"Dataset.context[{name!r}] has NaN or infinite values")
        checked[name] = _read_only(array)
    return checked
