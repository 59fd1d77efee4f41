"""The exceptions of cvae_dmp: one hierarchy, rooted at :class:`CvaeDmpError`.

Every error that bad input causes is a :class:`CvaeDmpError`, a ``ValueError`` (so callers
that catch ``ValueError`` keep working); its message names the argument, field, option or
file at fault. The classes of the core (one per error variant of the Rust crate) are defined
in the extension and re-exported here::

    CvaeDmpError (ValueError)
    ├── ConfigError            a configuration field or option out of its domain
    ├── ShapeError             an array of the wrong shape, length or layout
    ├── ArgumentTypeError      an argument of the wrong type or dtype (also a TypeError)
    ├── ModelFileError         a model file that is missing, damaged or inconsistent
    ├── FileError              a path that is not a regular file where one is read or
    │                          written (a FIFO, a device, a folder), or that cannot be
    │                          written (also an OSError)
    └── DataError              values that cannot be used as they are
        ├── NonFiniteError         an input holds NaN or an infinity
        ├── SingularError          a singular frame (a goal equal to its start)
        ├── OutOfRangeError        an integer (index, label, count) out of its range
        ├── NonFiniteResultError   finite inputs whose result overflowed
        └── UnknownTaskError       a task name that is not known (also a KeyError)
"""

from __future__ import annotations

import numpy as np

from cvae_dmp._core import (
    ConfigError,
    CvaeDmpError,
    DataError,
    ModelFileError,
    NonFiniteError,
    NonFiniteResultError,
    OutOfRangeError,
    ShapeError,
    SingularError,
)

__all__ = [
    "ArgumentTypeError",
    "ConfigError",
    "CvaeDmpError",
    "DataError",
    "FileError",
    "ModelFileError",
    "NonFiniteError",
    "NonFiniteResultError",
    "OutOfRangeError",
    "ShapeError",
    "SingularError",
    "UnknownTaskError",
]


class ArgumentTypeError(CvaeDmpError, TypeError):
    """An argument of the wrong type or dtype; both a CvaeDmpError and a TypeError."""


class FileError(CvaeDmpError, OSError):
    """A path that cannot be used as the file it is given for: a FIFO, a device or a folder
    where a regular file is read or written, or an output folder that cannot be written in;
    both a CvaeDmpError and an OSError."""


class UnknownTaskError(DataError, KeyError):
    """A task name that a data set or model does not have; also a KeyError."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def shown(value: object) -> str:
    """``value`` as an error message shows it: a real number with ``%.3g`` (never hundreds
    of digits), anything else by its ``repr``, cut to 80 characters.

    Parameters
    ----------
    value : object

    Returns
    -------
    str
    """
    if isinstance(value, bool):
        return repr(value)
    if isinstance(value, int | float | np.integer | np.floating):
        if isinstance(value, int | np.integer) and abs(int(value)) < 10**6:
            return str(int(value))
        try:
            return f"{float(value):.3g}"
        except OverflowError:  # an int beyond the float range
            return f"an integer of {int(value).bit_length()} bits"
    text = repr(value)
    return text if len(text) <= 80 else f"{text[:77]}..."


def checked_integer(
    name: str, value: object, low: int | None = None, high: int | None = None
) -> int:
    """``value`` as an int in ``[low, high]``, for an argument named ``name``.

    Parameters
    ----------
    name : str
        The argument named in the error.
    value : object
        An int or a numpy integer (bool is refused).
    low, high : int, optional
        The bounds (inclusive); None for no bound.

    Returns
    -------
    int

    Raises
    ------
    ArgumentTypeError
        If ``value`` is not an integer.
    OutOfRangeError
        If it lies outside ``[low, high]``.
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ArgumentTypeError(f"{name}: expected an integer, got {shown(value)}")
    number = int(value)
    if (low is not None and number < low) or (high is not None and number > high):
        bounds = f">= {shown(low)}" if high is None else f"in [{shown(low)}, {shown(high)}]"
        raise OutOfRangeError(f"{name}: expected an integer {bounds}, got {shown(number)}")
    return number
