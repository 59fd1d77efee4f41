"""cvae_dmp: multi-task imitation learning with a conditional VAE over Dynamic Movement
Primitives, on a batched Rust core.

The dynamical system (``docs/dynamics.md``) runs in the Rust extension ``cvae_dmp._core``;
this package is its public face.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from cvae_dmp import orientation
    from cvae_dmp.data import Dataset
    from cvae_dmp.dynamics import (
        DMPConfig,
        box_penetration,
        fit_weights,
        forcing,
        inverse_dynamics,
        rollout,
        step,
        via_point_distance,
    )
    from cvae_dmp.errors import (
        ArgumentTypeError,
        ConfigError,
        CvaeDmpError,
        DataError,
        FileError,
        ModelFileError,
        NonFiniteError,
        NonFiniteResultError,
        OutOfRangeError,
        ShapeError,
        SingularError,
        UnknownTaskError,
    )
    from cvae_dmp.model import CVAEDMP, Box

__version__ = "0.1.0"

#: The public names of each module, imported on first use: ``import cvae_dmp`` imports
#: nothing (the command line handles Ctrl-C from its first import of numpy and torch on).
_MODULES = {
    "cvae_dmp.data": ["Dataset"],
    "cvae_dmp.dynamics": ["DMPConfig", "box_penetration", "fit_weights", "forcing",
                          "inverse_dynamics", "rollout", "step", "via_point_distance"],
    "cvae_dmp.errors": ["ArgumentTypeError", "ConfigError", "CvaeDmpError", "DataError",
                        "FileError", "ModelFileError", "NonFiniteError", "NonFiniteResultError",
                        "OutOfRangeError", "ShapeError", "SingularError", "UnknownTaskError"],
    "cvae_dmp.model": ["CVAEDMP", "Box"],
}  # fmt: skip
_LAZY = {name: module for module, names in _MODULES.items() for name in names}
#: Public submodules, also imported on first use.
_SUBMODULES = ("orientation",)


def __getattr__(name: str) -> object:
    """The public name ``name``, imported from its module on first use."""
    if name in _SUBMODULES:
        return importlib.import_module(f"cvae_dmp.{name}")
    if name not in _LAZY:
        raise AttributeError(f"module 'cvae_dmp' has no attribute {name!r}")
    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | set(_SUBMODULES))


__all__ = [
    "CVAEDMP",
    "ArgumentTypeError",
    "Box",
    "ConfigError",
    "CvaeDmpError",
    "DMPConfig",
    "DataError",
    "Dataset",
    "FileError",
    "ModelFileError",
    "NonFiniteError",
    "NonFiniteResultError",
    "OutOfRangeError",
    "ShapeError",
    "SingularError",
    "UnknownTaskError",
    "__version__",
    "box_penetration",
    "fit_weights",
    "forcing",
    "inverse_dynamics",
    "orientation",
    "rollout",
    "step",
    "via_point_distance",
]
