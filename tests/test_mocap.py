"""The humanoid motion-capture clips of pybullet_data: read, and reproduced by orientation DMPs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cvae_dmp import DMPConfig, orientation
from cvae_dmp.data.mocap import HUMANOID_JOINTS, load_mocap, mocap_clips
from cvae_dmp.errors import DataError

pytest.importorskip("pybullet_data")


def test_the_clips_are_read_with_unit_joint_quaternions() -> None:
    clips = mocap_clips()
    assert {"walk", "run", "backflip", "spin"} <= set(clips)
    clip = load_mocap(clips["walk"])
    spherical = [name for name, width in HUMANOID_JOINTS if width == 4]
    assert list(clip.joints) == spherical and len(clip.angles) == 4
    frames = len(clip.durations)
    assert clip.root_position.shape == (frames, 3)
    for track in clip.joints.values():
        assert track.shape == (frames, 4)
        np.testing.assert_allclose(np.linalg.norm(track, axis=1), 1.0, atol=1e-12)
    raw = np.array(json.loads(clips["walk"].read_text())["Frames"])
    np.testing.assert_allclose(clip.joints["root"], raw[:, 4:8], atol=1e-3)


def test_a_clips_tracks_are_reproduced_by_their_fitted_weights() -> None:
    clip = load_mocap(mocap_clips()["run"])
    tracks = np.stack(list(clip.joints.values()))
    config = DMPConfig(n_dims=3, n_steps=tracks.shape[1], n_basis=tracks.shape[1], scaling="none")
    for formulation in ("log", "ude"):
        weights = orientation.fit_weights(tracks, config, formulation=formulation)
        force = orientation.forcing(weights, config, tracks[:, 0], tracks[:, -1])
        out = orientation.rollout(
            force, tracks[:, 0], tracks[:, -1], config, formulation=formulation
        )
        sign = np.where((out * tracks).sum(-1, keepdims=True) < 0, -1.0, 1.0)
        gap, total = (np.linalg.norm(out + s * sign * tracks, axis=-1) for s in (-1, 1))
        assert 4 * np.arctan2(gap, total).max() < np.radians(0.1), formulation


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("not json", "not a motion clip"),
        ('{"Loop": "wrap"}', "not a motion clip"),
        ('{"Frames": [[1, 2, 3]]}', "at least 2 rows of 44 numbers"),
        ('{"Frames": [' + ",".join(["[" + ",".join(["1"] * 44) + "]"] * 2) + "]}", None),
    ],
)
def test_bad_files_are_one_line_errors(tmp_path, content: str, match: str | None) -> None:
    path = tmp_path / "clip.txt"
    path.write_text(content)
    if match is None:  # 44 ones: readable, every quaternion normalised
        assert load_mocap(path).joints["root"][0] == pytest.approx([0.5] * 4)
        return
    with pytest.raises(DataError, match=match):
        load_mocap(path)


def test_a_zero_quaternion_or_nan_is_named(tmp_path) -> None:
    row = [1.0] * 44
    zero = [*row[:4], 0.0, 0.0, 0.0, 0.0, *row[8:]]
    path = tmp_path / "clip.txt"
    path.write_text(json.dumps({"Frames": [row, zero]}))
    with pytest.raises(DataError, match="frame 1, joint root: a quaternion of zero norm"):
        load_mocap(path)
    path.write_text(json.dumps({"Frames": [row, row]}).replace("1.0", "NaN", 3))
    with pytest.raises(DataError, match="frame 0 holds NaN"):
        load_mocap(path)
