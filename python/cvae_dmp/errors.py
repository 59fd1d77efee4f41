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
    └── DataError              values that cannot be used as they are
        ├── NonFiniteError         an input holds NaN or an infinity
        ├── SingularError          a singular frame (a goal equal to its start)
        ├── OutOfRangeError        an integer (index, label, count) out of its range
        ├── NonFiniteResultError   finite inputs whose result overflowed
        └── UnknownTaskError       a task name that is not known (also a KeyError)
"""

from __future__ import annotations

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


class UnknownTaskError(DataError, KeyError):
    """A task name that a data set or model does not have; also a KeyError."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""
