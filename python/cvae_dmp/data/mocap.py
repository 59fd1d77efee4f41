"""Human motion capture: the humanoid clips that ship with ``pybullet_data``.

``pybullet_data/data/motions/humanoid3d_*.txt`` (DeepMimic's format) is JSON with
``"Frames"``: one row of 44 numbers per frame, the frame's duration, the root's position (3),
then per joint either a unit quaternion ``(w, x, y, z)`` (a spherical joint) or an angle in
radians (a revolute one), in the order of :data:`HUMANOID_JOINTS`.

>>> clip = load_mocap(mocap_clips()["walk"])  # doctest: +SKIP
>>> clip.joints["right_hip"].shape
(39, 4)
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from cvae_dmp._files import open_input
from cvae_dmp.errors import DataError

#: The humanoid's joints in frame order, with the width of each (4: a quaternion, 1: an angle).
HUMANOID_JOINTS: tuple[tuple[str, int], ...] = (
    ("root", 4),
    ("chest", 4),
    ("neck", 4),
    ("right_hip", 4),
    ("right_knee", 1),
    ("right_ankle", 4),
    ("right_shoulder", 4),
    ("right_elbow", 1),
    ("left_hip", 4),
    ("left_knee", 1),
    ("left_ankle", 4),
    ("left_shoulder", 4),
    ("left_elbow", 1),
)
_FRAME_WIDTH = 4 + sum(width for _, width in HUMANOID_JOINTS)


class MocapClip(NamedTuple):
    """One clip: frame durations, the root's path, and each joint's track.

    Attributes
    ----------
    durations : ndarray, shape (L,)
        Seconds from each frame to the next (the last one's as the file gives it).
    root_position : ndarray, shape (L, 3)
    joints : dict of str to ndarray, shape (L, 4)
        The spherical joints' orientations, unit quaternions ``(w, x, y, z)``: normalised,
        since the clips' are not all of unit norm (kick's right hip is 42% off).
    angles : dict of str to ndarray, shape (L,)
        The revolute joints' angles, radians.
    """

    durations: np.ndarray
    root_position: np.ndarray
    joints: dict[str, np.ndarray]
    angles: dict[str, np.ndarray]


def mocap_clips() -> dict[str, Path]:
    """The humanoid clips of ``pybullet_data`` by name (``"walk"``, ``"backflip"``, ...).

    Raises
    ------
    ModuleNotFoundError
        Without PyBullet (``pip install 'cvae_dmp[robot]'``).
    """
    try:
        import pybullet_data
    except ModuleNotFoundError as error:
        raise ModuleNotFoundError(
            "the motion-capture clips ship with PyBullet: pip install 'cvae_dmp[robot]'"
        ) from error
    folder = Path(pybullet_data.getDataPath()) / "data" / "motions"
    return {path.stem.removeprefix("humanoid3d_"): path for path in folder.glob("humanoid3d_*.txt")}


def load_mocap(path: str | os.PathLike) -> MocapClip:
    """Read a humanoid clip of DeepMimic's format.

    Parameters
    ----------
    path : str or os.PathLike
        A ``humanoid3d_*.txt`` file (:func:`mocap_clips` lists those of ``pybullet_data``).

    Returns
    -------
    MocapClip

    Raises
    ------
    DataError
        For a file that is not JSON with ``"Frames"`` of rows of 44 finite numbers, at least
        two, or a joint quaternion of zero norm (the frame and joint are named).
    FileError, FileNotFoundError
        For a path that is not a readable regular file.
    """
    name = os.fspath(path)
    with open_input(path) as stream:
        try:
            content = json.loads(stream.read().decode("utf-8"))
            frames = np.asarray(content["Frames"], dtype=np.float64)
        except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError, ValueError) as err:
            raise DataError(f"{name}: not a motion clip (JSON with 'Frames'): {err}") from None
    if frames.ndim != 2 or frames.shape[1] != _FRAME_WIDTH or len(frames) < 2:
        raise DataError(
            f"{name}: 'Frames' must be at least 2 rows of {_FRAME_WIDTH} numbers, got shape "
            f"{frames.shape}"
        )
    if not np.isfinite(frames).all():
        row = int(np.flatnonzero(~np.isfinite(frames).all(1))[0])
        raise DataError(f"{name}: frame {row} holds NaN or an infinity")
    joints, angles, column = {}, {}, 4
    for joint, width in HUMANOID_JOINTS:
        values = frames[:, column : column + width]
        column += width
        if width == 1:
            angles[joint] = values[:, 0].copy()
            continue
        norm = np.linalg.norm(values, axis=1)
        if (norm == 0).any():
            frame = int(np.flatnonzero(norm == 0)[0])
            raise DataError(f"{name}: frame {frame}, joint {joint}: a quaternion of zero norm")
        joints[joint] = values / norm[:, None]
    return MocapClip(frames[:, 0].copy(), frames[:, 1:4].copy(), joints, angles)
