"""Camera frames of robot episodes, rendered headless and written as animated GIFs.

:func:`check_rendering` checks, before any long work, that a family's renderer works here
(PyBullet's TinyRenderer for ``table`` and ``panda``, MuJoCo's EGL backend for
``metaworld``). :func:`save_animation` writes ``(H, W, 3)`` uint8 frames, such as those of
an environment's ``render()``, to a GIF with Pillow, atomically.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image

from cvae_dmp._files import write_atomically

__all__ = ["FAMILIES", "check_rendering", "save_animation"]

#: The families :func:`check_rendering` knows.
FAMILIES: tuple[str, ...] = ("table", "panda", "metaworld")

#: Renders an 8 x 8 image of a one-geom model offscreen with MuJoCo.
_PROBE = (
    "import mujoco; m = mujoco.MjModel.from_xml_string("
    "'<mujoco><worldbody><geom size=\"1\"/></worldbody></mujoco>'); "
    "r = mujoco.Renderer(m, 8, 8); r.update_scene(mujoco.MjData(m)); r.render(); r.close()"
)
_EGL_HELP = (
    "frames of Meta-World need MuJoCo's EGL backend (MUJOCO_GL=egl, set before mujoco is "
    "imported): apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri (Mesa's software EGL), "
    "or set MUJOCO_GL=osmesa with libosmesa6"
)


def check_rendering(family: str) -> None:
    """Check that the renderer of ``family`` works, before any long work.

    ``"table"`` and ``"panda"`` render with PyBullet's TinyRenderer (no GL needed), so
    PyBullet being importable is enough. ``"metaworld"`` renders with MuJoCo: this sets
    ``MUJOCO_GL=egl`` unless it is set (it must be, before mujoco is first imported) and
    renders an 8 x 8 image of a one-geom model offscreen, in a child interpreter: a process
    that has loaded EGL crashes as torch imports triton later, so episodes are rendered in
    worker processes too (:class:`~cvae_dmp.robot.episodes.Players`).

    Parameters
    ----------
    family : str
        One of :data:`FAMILIES`.

    Raises
    ------
    ValueError
        For an unknown family; the message lists the known ones.
    RuntimeError
        Where the renderer does not work; the one-line message says what to install.
    """
    if family not in FAMILIES:
        raise ValueError(f"family: expected one of {list(FAMILIES)}, got {family!r}")
    if family in ("table", "panda"):
        try:
            importlib.import_module("pybullet")
        except ImportError as err:
            raise RuntimeError(
                f"frames of {family} need PyBullet: pip install 'cvae_dmp[robot]' ({err})"
            ) from err
        return
    os.environ.setdefault("MUJOCO_GL", "egl")
    if importlib.util.find_spec("mujoco") is None:
        raise RuntimeError("frames of Meta-World need MuJoCo: pip install 'cvae_dmp[metaworld]'")
    probe = subprocess.run(
        [sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=120, check=False
    )
    if probe.returncode != 0:
        lines = probe.stderr.strip().splitlines() or [f"exit status {probe.returncode}"]
        raise RuntimeError(f"{_EGL_HELP} (MUJOCO_GL={os.environ['MUJOCO_GL']}: {lines[-1]})")


def save_animation(frames: Sequence[np.ndarray], path: str | Path, fps: int = 20) -> Path:
    """Write frames to an animated GIF (looping), atomically.

    ``path`` is either left as it was or holds the whole animation
    (:func:`cvae_dmp._files.write_atomically`). Pillow merges identical consecutive frames
    into one (adding their durations).

    Parameters
    ----------
    frames : sequence of ndarray (uint8), shape (H, W, 3) or (H, W, 4)
        RGB or RGBA images, all of one shape; an alpha channel is dropped.
    path : str or Path
        The GIF to write (its folder must exist).
    fps : int
        Frames per second (GIF delays are in hundredths of a second).

    Returns
    -------
    Path
        ``path`` (as a Path).

    Raises
    ------
    ValueError
        For no frames, frames of different shapes or a wrong dtype or shape, or fps < 1.
    """
    if isinstance(fps, bool) or not isinstance(fps, int | np.integer) or fps < 1:
        raise ValueError(f"fps: expected a positive int, got {fps!r}")
    arrays = [np.asarray(frame) for frame in frames]
    if not arrays:
        raise ValueError("frames: expected at least one frame, got none")
    for i, array in enumerate(arrays):
        if array.dtype != np.uint8 or array.ndim != 3 or array.shape[2] not in (3, 4):
            raise ValueError(
                f"frames: expected uint8 (H, W, 3) or (H, W, 4), got {array.dtype} "
                f"{array.shape} at frame {i}"
            )
        if array.shape != arrays[0].shape:
            raise ValueError(f"frames: expected one shape, got {arrays[0].shape} and {array.shape}")
    images = [Image.fromarray(np.ascontiguousarray(array[:, :, :3])) for array in arrays]
    options = {"save_all": True, "append_images": images[1:], "loop": 0}
    duration = round(1000 / fps)
    write_atomically(
        path, lambda stream: images[0].save(stream, "GIF", duration=duration, **options)
    )
    return Path(path)
