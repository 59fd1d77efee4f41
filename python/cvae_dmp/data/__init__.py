"""Demonstration data: the built-in synthetic digits, loaders and preprocessing.

>>> from cvae_dmp.data import Dataset
>>> data = Dataset.builtin(digits=("1", "2", "3", "7"))
>>> data.trajectories.shape
(80, 100, 2)
"""

from .dataset import Dataset, UnknownTaskError
from .loaders import (
    LabelledTrajectories,
    load_author_digits,
    load_builtin,
    load_csv,
    load_lasa,
    load_npz,
    load_npz_context,
    load_smnist,
    save_csv,
    save_npz,
)
from .preprocessing import NormalizeMode, ResampleBy, normalize_unit_box, resample, smooth
from .synthetic import DIGITS, TEMPLATES, synthetic_digits

__all__ = [
    "DIGITS",
    "TEMPLATES",
    "Dataset",
    "LabelledTrajectories",
    "NormalizeMode",
    "ResampleBy",
    "UnknownTaskError",
    "load_author_digits",
    "load_builtin",
    "load_csv",
    "load_lasa",
    "load_npz",
    "load_npz_context",
    "load_smnist",
    "normalize_unit_box",
    "resample",
    "save_csv",
    "save_npz",
    "smooth",
    "synthetic_digits",
]
