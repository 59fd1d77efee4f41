"""Frames of the three families (one each), GIFs written by save_animation and read back,
save_animation's errors and clean-up, and check_rendering."""

from __future__ import annotations

import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is first imported (metaworld does)

import numpy as np
import pytest
from cvae_dmp.robot.frames import FAMILIES, check_rendering, save_animation
from PIL import Image

PACKAGES = {"table": "pybullet", "panda": "panda_gym", "metaworld": "metaworld"}


def _frame(family: str) -> np.ndarray:
    """One ``render()`` of a freshly reset environment of ``family``."""
    pytest.importorskip(PACKAGES[family])
    check_rendering(family)
    if family == "metaworld":  # built directly: the adapter is being rewritten
        import metaworld

        bench = metaworld.MT1("reach-v3", seed=0)
        env = bench.train_classes["reach-v3"](render_mode="rgb_array", width=96, height=72)
        env.set_task(bench.train_tasks[0])
        env.reset(seed=0)
    else:
        from cvae_dmp.robot.adapters import resolve

        adapter, task = resolve({"table": "reach", "panda": "panda-reach"}[family])
        env = adapter.make(task, render=True)
        env.reset(seed=0)
    try:
        return env.render()
    finally:
        env.close()


@pytest.mark.parametrize("family", FAMILIES)
def test_frame_of_each_family_round_trips_through_a_gif(family, tmp_path):
    frame = _frame(family)
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8
    assert frame.ndim == 3 and frame.shape[2] in (3, 4) and np.ptp(frame) > 0
    height, width = frame.shape[:2]
    frames = [frame, 255 - frame, np.roll(frame, width // 2, axis=1)]  # three distinct
    path = save_animation(frames, tmp_path / f"{family}.gif", fps=10)
    assert path == tmp_path / f"{family}.gif" and sorted(tmp_path.iterdir()) == [path]
    with Image.open(path) as gif:
        assert gif.format == "GIF" and gif.n_frames == 3 and gif.size == (width, height)
        assert gif.info["duration"] == 100


def test_save_animation_drops_alpha_and_takes_a_str(tmp_path):
    rgba = np.zeros((6, 8, 4), np.uint8)
    rgba[:, :, 3] = 255
    rgba[2:4, 2:6, 0] = 200
    path = save_animation([rgba, 255 - rgba], str(tmp_path / "a.gif"))
    with Image.open(path) as gif:
        assert gif.n_frames == 2 and gif.size == (8, 6)
        assert np.array(gif.convert("RGB"))[3, 3, 0] == 200


@pytest.mark.parametrize(
    ("frames", "fps", "match"),
    [
        ([], 20, "frames: expected at least one frame"),
        ([np.zeros((4, 4, 3), np.uint8), np.zeros((4, 5, 3), np.uint8)], 20, "one shape"),
        ([np.zeros((4, 4, 3), np.float32)], 20, "uint8"),
        ([np.zeros((4, 4), np.uint8)], 20, "uint8"),
        ([np.zeros((4, 4, 2), np.uint8)], 20, "uint8"),
        ([np.zeros((4, 4, 3), np.uint8)], 0, "fps"),
        ([np.zeros((4, 4, 3), np.uint8)], 2.5, "fps"),
    ],
)
def test_save_animation_rejects_bad_arguments(frames, fps, match, tmp_path):
    with pytest.raises(ValueError, match=match) as info:
        save_animation(frames, tmp_path / "x.gif", fps=fps)
    assert "\n" not in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_a_failed_write_leaves_no_temporary_file(tmp_path):
    frames = [np.full((4, 4, 3), 7, np.uint8)]
    with pytest.raises(FileNotFoundError):  # no folder: nothing is created
        save_animation(frames, tmp_path / "missing" / "x.gif")
    (tmp_path / "taken.gif").mkdir()  # the GIF is written, then cannot replace a folder
    with pytest.raises(OSError):
        save_animation(frames, tmp_path / "taken.gif")
    assert list(tmp_path.iterdir()) == [tmp_path / "taken.gif"]
    assert list((tmp_path / "taken.gif").iterdir()) == []


def test_check_rendering():
    pytest.importorskip("mujoco")
    check_rendering("metaworld")
    with pytest.raises(ValueError, match=r"family: .*'table', 'panda', 'metaworld'.*'nope'"):
        check_rendering("nope")


def test_check_rendering_says_what_to_install(monkeypatch):
    pytest.importorskip("mujoco")
    monkeypatch.setenv("MUJOCO_GL", "no-such-backend")  # the probe's MuJoCo cannot render
    with pytest.raises(RuntimeError, match="apt-get install libegl1") as info:
        check_rendering("metaworld")
    assert "\n" not in str(info.value) and "no-such-backend" in str(info.value)
    monkeypatch.setitem(sys.modules, "pybullet", None)  # import pybullet raises ImportError
    with pytest.raises(RuntimeError, match=r"pip install 'cvae_dmp\[robot\]'"):
        check_rendering("table")
