"""Fit and reproduce every joint orientation track of PyBullet's humanoid mocap clips.

Each spherical joint's track of each clip (``cvae_dmp.data.mocap``) is fitted by
``cvae_dmp.orientation.fit_weights`` (its goal the last frame, at rest at the start, one
DMP per track: ``n_steps`` = the clip's frames, normalised time) and reproduced from the
fitted weights (``forcing`` then ``rollout``), in both formulations and with as many basis
functions per axis as the clip has frames (``--basis-per-frame 1``) and with fewer. The
largest angle between a reproduced track and its clip, per track, goes into
``<out>/mocap.json`` and a markdown table (median, 95th percentile and worst over the tracks
of a clip and of all clips); ``<figure>`` draws the track the log-space fit loses most and
every track's error.

    python scripts/mocap_orientation.py --out results/orientation
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from cvae_dmp import DMPConfig, orientation
from cvae_dmp.data.mocap import load_mocap, mocap_clips

FORMULATIONS = ("log", "ude")


def angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angles (degrees) between unit quaternions ``(..., 4)``, exact near zero."""
    sign = np.where((a * b).sum(-1, keepdims=True) < 0, -1.0, 1.0)
    gap, total = np.linalg.norm(a - sign * b, axis=-1), np.linalg.norm(a + sign * b, axis=-1)
    return np.degrees(4 * np.arctan2(gap, total))


def reproduce(tracks: np.ndarray, n_basis: int, formulation: str) -> np.ndarray:
    """Tracks ``(J, L, 4)`` rolled out from their fitted weights."""
    config = DMPConfig(n_dims=3, n_steps=tracks.shape[1], n_basis=n_basis, scaling="none")
    weights = orientation.fit_weights(tracks, config, formulation=formulation)
    start, goal = tracks[:, 0], tracks[:, -1]
    force = orientation.forcing(weights, config, start, goal)
    return orientation.rollout(force, start, goal, config, formulation=formulation)


def summary(errors: list[float]) -> dict[str, float]:
    values = np.asarray(errors)
    return {
        "median": float(np.median(values)),
        "p95": float(np.percentile(values, 95)),
        "worst": float(values.max()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--basis-per-frame", type=float, nargs="+", default=[1.0, 0.5])
    parser.add_argument("--out", type=Path, default=Path("results/orientation"))
    parser.add_argument("--figure", type=Path, default=Path("docs/figures/mocap_orientation.png"))
    args = parser.parse_args()
    clips = {name: load_mocap(path) for name, path in sorted(mocap_clips().items())}
    results: dict[str, dict] = {}
    for name, clip in clips.items():
        tracks = np.stack(list(clip.joints.values()))
        # how far each track gets from its goal: past 180 degrees its log-space track jumps
        farthest = angles(tracks, tracks[:, -1:]).max(1)
        entry = {
            "frames": tracks.shape[1],
            "farthest_from_goal": dict(zip(clip.joints, farthest.tolist(), strict=True)),
        }
        for ratio in args.basis_per_frame:
            n_basis = max(2, round(ratio * tracks.shape[1]))
            for formulation in FORMULATIONS:
                error = angles(reproduce(tracks, n_basis, formulation), tracks).max(1)
                entry[f"{formulation}, {ratio:g}"] = dict(
                    zip(clip.joints, error.tolist(), strict=True)
                )
        results[name] = entry
        print(name, {k: round(max(v.values()), 3) for k, v in entry.items() if "," in k})
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "mocap.json").write_text(json.dumps(results, indent=2) + "\n")
    (args.out / "mocap.md").write_text(table(results, args.basis_per_frame))
    figure(clips, results, args.figure)


def table(results: dict[str, dict], ratios: list[float]) -> str:
    columns = [f"{f}, {r:g}" for r in ratios for f in FORMULATIONS]
    head = " | ".join(
        f"{'log-space' if c.startswith('log') else 'Ude'}, {c.split(', ')[1]} basis / frame"
        for c in columns
    )
    lines = [
        "Largest angle (degrees) between each reproduced joint track and its clip: median / "
        "95th percentile / worst over the clip's 9 tracks (the last row: over all). Made by "
        "`python scripts/mocap_orientation.py`.",
        "",
        f"| clip | frames | farthest from the goal | {head} |",
        "|---|---|---|" + "---|" * len(columns),
    ]
    everything: dict[str, list[float]] = {c: [] for c in columns}
    for name, entry in results.items():
        cells = []
        for column in columns:
            errors = list(entry[column].values())
            everything[column] += errors
            s = summary(errors)
            cells.append(f"{s['median']:.2g} / {s['p95']:.2g} / {s['worst']:.2g}")
        far = max(entry["farthest_from_goal"].values())
        lines.append(f"| {name} | {entry['frames']} | {far:.0f} | " + " | ".join(cells) + " |")
    cells = []
    for column in columns:
        s = summary(everything[column])
        cells.append(f"**{s['median']:.2g} / {s['p95']:.2g} / {s['worst']:.2g}**")
    lines.append("| **all** | | | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figure(clips: dict, results: dict[str, dict], path: Path) -> None:
    """Left: the track the log-space fit with half a basis function per frame reproduces
    worst, against both formulations; right: every track's error, sorted, per setting."""
    worst = max(
        (
            (name, joint, error)
            for name, entry in results.items()
            for joint, error in entry["log, 0.5"].items()
        ),
        key=lambda item: item[2],
    )
    name, joint, _ = worst
    clip = clips[name]
    track = clip.joints[joint][None]
    time = np.concatenate(([0.0], np.cumsum(clip.durations[:-1])))
    n_basis = max(2, round(0.5 * track.shape[1]))
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 3.8))
    for c in range(4):
        left.plot(time, track[0, :, c], color=f"C{c}", lw=3, alpha=0.3)
        for formulation, style in (("log", "--"), ("ude", "-")):
            line = reproduce(track, n_basis, formulation)[0]
            # q and -q are one orientation: drawn on the clip's side
            line *= np.where((line * track[0]).sum(-1, keepdims=True) < 0, -1.0, 1.0)
            left.plot(time, line[:, c], style, color=f"C{c}", lw=1.2)
    left.plot([], [], "k", lw=3, alpha=0.3, label="clip")
    left.plot([], [], "k--", lw=1.2, label="log-space")
    left.plot([], [], "k-", lw=1.2, label="Ude")
    left.set(
        title=f"{name}, {joint}: {n_basis} basis functions for {track.shape[1]} frames",
        xlabel="time (s)",
        ylabel="w (C0), x, y, z",
    )
    left.legend(fontsize=8)
    for column in (c for c in next(iter(results.values())) if ", " in c):
        errors = np.sort([e for entry in results.values() for e in entry[column].values()])
        formulation, ratio = column.split(", ")
        label = f"{'log-space' if formulation == 'log' else 'Ude'}, {ratio} per frame"
        right.plot(errors, label=label, ls="--" if formulation == "log" else "-")
    right.axhline(1.0, color="grey", lw=0.8)
    right.set(
        yscale="log",
        title=f"all {sum(len(c.joints) for c in clips.values())} tracks, sorted",
        xlabel="track",
        ylabel="largest error (degrees)",
    )
    right.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
