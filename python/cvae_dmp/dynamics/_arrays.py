"""Checking and converting the array arguments of the public functions.

Every public function accepts numpy arrays or torch tensors (float32 or float64), batched
``(B, ...)`` or single (no batch axis). These helpers turn them into one kind and dtype,
check their shapes against the configuration, and name the argument in every error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from cvae_dmp.dynamics.config import DMPConfig
from cvae_dmp.errors import ArgumentTypeError, DataError, OutOfRangeError, ShapeError

Array = np.ndarray | torch.Tensor

FLOAT_DTYPES = {np.dtype(np.float32): torch.float32, np.dtype(np.float64): torch.float64}
NUMPY_DTYPES = {v: k for k, v in FLOAT_DTYPES.items()}


def _is_tensor(value: Any) -> bool:
    # ``type(...) is`` first: isinstance against torch.Tensor is slow on the hot path.
    return value is not None and type(value) is not np.ndarray and isinstance(value, torch.Tensor)


@dataclass(frozen=True)
class Spec:
    """An argument's name and its shape without the batch axis (``None``: any size)."""

    name: str
    shape: tuple[int | None, ...]


@dataclass(frozen=True)
class Prepared:
    """Arguments of one call, converted to one kind and dtype, all with a batch axis."""

    arrays: dict[str, Any]
    batch: int
    single: bool
    use_torch: bool
    dtype: np.dtype

    def finish(self, result: Array) -> Array:
        """Removes the batch axis again for a single-trajectory call."""
        return result[0] if self.single else result


def _dtype_of(name: str, value: Any) -> np.dtype:
    if _is_tensor(value):
        dtype = NUMPY_DTYPES.get(value.dtype)
        if dtype is None:
            raise ArgumentTypeError(
                f"{name}: expected a float32 or float64 tensor, got {value.dtype}"
            )
        return dtype
    array = np.asarray(value)
    if array.dtype not in FLOAT_DTYPES:
        raise ArgumentTypeError(
            f"{name}: expected a float32 or float64 array, got dtype {array.dtype}"
        )
    return array.dtype


def _unmasked(name: str, value: Any) -> Any:
    """The data of a masked array without masked values; other values unchanged."""
    if isinstance(value, np.ma.MaskedArray):
        if np.ma.getmaskarray(value).any():
            raise DataError(f"{name}: a masked array with masked values; fill or drop them")
        return np.ma.getdata(value)
    return value


def _convert(name: str, value: Any, dtype: np.dtype, device: torch.device | None) -> Array:
    """``value`` as a ``dtype`` tensor on ``device`` (torch), or an array (``device`` None).

    Arrays and tensors must already be float32 or float64 (they are cast to ``dtype``);
    Python numbers and sequences are read as ``dtype``. A tensor on another device than
    ``device`` is an error (the result would come back on the wrong one).
    """
    value = _unmasked(name, value)
    if type(value) is np.ndarray or _is_tensor(value):
        _dtype_of(name, value)
    else:
        try:
            value = np.asarray(value, dtype=dtype)
        except (TypeError, ValueError):
            raise ArgumentTypeError(
                f"{name}: expected an array of real numbers, got {value!r}"
            ) from None
    if _is_tensor(value):
        if device is None:
            return value.detach().cpu().numpy()
        if value.device != device:
            raise ArgumentTypeError(
                f"{name}: a tensor on {value.device}, but the call's tensors are on {device}"
            )
        return value.to(FLOAT_DTYPES[dtype])
    array = value.astype(dtype, copy=False)
    if device is None:
        return array
    return torch.from_numpy(np.ascontiguousarray(array)).to(device)


def _check_trailing(spec: Spec, value: Array, expected: Sequence[int | None]) -> None:
    actual = tuple(value.shape[value.ndim - len(expected) :])
    if actual != expected and any(
        e is not None and a != e for a, e in zip(actual, expected, strict=True)
    ):
        wanted = ", ".join("*" if e is None else str(e) for e in expected)
        raise ShapeError(
            f"{spec.name}: expected trailing shape ({wanted}), got shape {tuple(value.shape)}"
        )


def prepare(main: Spec, main_value: Any, others: dict[Spec, Any]) -> Prepared:
    """Converts and checks one call's arguments.

    Parameters
    ----------
    main : Spec
        The argument that sets the dtype and the batch size, e.g. ``force`` with shape
        ``(L, d)``: it is either ``(B, L, d)`` or ``(L, d)`` (a single trajectory).
    main_value : array or tensor
    others : dict of Spec to array, tensor or None
        Further arguments, each batched ``(B, ...)`` or unbatched (broadcast to the batch);
        ``None`` stays ``None``.

    Returns
    -------
    Prepared
        The arrays by name, batched, of one kind (torch if any argument is a tensor) and the
        dtype of the main argument.
    """
    tensors = [v for v in (main_value, *others.values()) if _is_tensor(v)]
    use_torch = bool(tensors)
    device = tensors[0].device if tensors else None
    if main_value is None:
        raise ArgumentTypeError(f"{main.name}: expected an array, got None")
    main_value = _unmasked(main.name, main_value)
    if type(main_value) is not np.ndarray and not _is_tensor(main_value):
        try:
            main_value = np.asarray(main_value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ArgumentTypeError(
                f"{main.name}: expected an array of real numbers, got {main_value!r}"
            ) from None
    dtype = _dtype_of(main.name, main_value)
    head = _convert(main.name, main_value, dtype, device)
    rank = len(main.shape)
    if head.ndim not in (rank, rank + 1):
        raise ShapeError(
            f"{main.name}: expected {rank + 1} dimensions (batched) or {rank}, "
            f"got shape {tuple(head.shape)}"
        )
    single = head.ndim == rank
    if single:
        head = head[None]
    _check_trailing(main, head, main.shape)
    batch = int(head.shape[0])
    arrays: dict[str, Any] = {main.name: head}
    for spec, value in others.items():
        if value is None:
            arrays[spec.name] = None
            continue
        array = _convert(spec.name, value, dtype, device)
        rank = len(spec.shape)
        if array.ndim == rank:
            array = (
                array.expand(batch, *array.shape)
                if use_torch
                else np.broadcast_to(array, (batch, *array.shape))
            )
        elif array.ndim != rank + 1 or array.shape[0] != batch:
            raise ShapeError(
                f"{spec.name}: expected shape ({batch}, ...) to match the batch of "
                f"{main.name}, or no batch axis; got shape {tuple(array.shape)}"
            )
        _check_trailing(spec, array, spec.shape)
        arrays[spec.name] = array
    return Prepared(arrays, batch, single, use_torch, dtype)


def to_numpy(value: Array | None) -> np.ndarray | None:
    """A C-contiguous numpy view or copy of ``value`` (``None`` stays ``None``)."""
    if value is None:
        return None
    if _is_tensor(value):
        value = value.detach().cpu().numpy()
    return np.ascontiguousarray(value)


def to_tensor(value: np.ndarray, like: torch.Tensor) -> torch.Tensor:
    """``value`` as a tensor on the device of ``like``."""
    return torch.from_numpy(value).to(like.device)


#: The largest step index and step count (int64, the dtype of the returned indices).
_MAX_INDEX = 2**63 - 1


def check_step_count(n_steps: object) -> None:
    """Raise for an ``n_steps`` of :func:`step` that is not an integer in [0, 2**63 - 1]."""
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)):
        raise ArgumentTypeError(f"n_steps: expected an integer >= 0, got {n_steps!r}")
    if not 0 <= n_steps <= _MAX_INDEX:
        raise OutOfRangeError(f"n_steps: expected an integer in [0, 2**63 - 1], got {n_steps}")


def step_indices(k: Array | int, call: Prepared, required: tuple[str, ...]) -> np.ndarray:
    """The step indices ``k`` of a :func:`step` call as uint64, shape (B,), after checking
    them and that the ``required`` state arrays were given."""
    for name in required:
        if call.arrays[name] is None:
            raise ArgumentTypeError(f"{name}: expected an array, got None")
    indices = np.asarray(k.detach().cpu() if isinstance(k, torch.Tensor) else k)
    if indices.dtype.kind not in "iu":
        raise ArgumentTypeError(f"k: expected integers, got dtype {indices.dtype}")
    indices = np.broadcast_to(indices, (call.batch,)) if indices.ndim == 0 else indices
    if indices.shape != (call.batch,):
        raise ShapeError(f"k: expected shape ({call.batch},), got {indices.shape}")
    if (indices < 0).any() or (indices > _MAX_INDEX).any():
        raise OutOfRangeError("k: step indices must be in [0, 2**63 - 1]")
    return np.ascontiguousarray(indices, dtype=np.uint64)


def like(value: np.ndarray, reference: Array) -> Array:
    """``value`` as the same kind as ``reference`` (a tensor on its device, or an array)."""
    if isinstance(reference, torch.Tensor):
        return torch.from_numpy(value).to(reference.device)
    return value


def check_config(config: object) -> DMPConfig:
    """``config``, checked to be a :class:`~cvae_dmp.DMPConfig` (ArgumentTypeError)."""
    if not isinstance(config, DMPConfig):
        raise ArgumentTypeError(f"config: expected a DMPConfig, got {type(config).__name__}")
    return config


def real_number(name: str, value: object) -> float:
    """``value`` as a float, checked to be a real number (not a bool: ArgumentTypeError)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ArgumentTypeError(f"{name}: expected a real number, got {value!r}")
    return float(value)
