"""cvae_dmp: multi-task imitation learning with a conditional VAE over Dynamic Movement
Primitives, on a batched Rust core.

The dynamical system (``docs/dynamics.md``) runs in the Rust extension ``cvae_dmp._core``;
this package is its public face.
"""

from cvae_dmp.data import Dataset
from cvae_dmp.dynamics import (
    DMPConfig,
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
from cvae_dmp.model import CVAEDMP

__version__ = "0.1.0"

__all__ = [
    "CVAEDMP",
    "ArgumentTypeError",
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
    "fit_weights",
    "forcing",
    "inverse_dynamics",
    "rollout",
    "step",
    "via_point_distance",
]
