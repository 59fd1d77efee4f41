"""Synthetic handwriting: single-stroke digits "0" to "9" made from templates.

Every digit has one or more styles (the "1" with or without a lead-in hook, the "2" with
a corner or a small loop at the bottom left, ...), each a template of control points for
one pen stroke in the unit square (x to the right, y up). A template is a sequence of
*pieces*; consecutive pieces share their joint, and a joint is a corner of the shape where
the pen stops (the tip of the "7", the bottom left of the "2"). A sample picks a style at
random and is drawn from its template in four steps:

1. deform the control points: correlated jitter along the stroke, then a random slant
   (shear), aspect ratio and rotation of a few degrees about the centre of the square;
2. pass an interpolating spline through each piece's control points (smooth within a
   piece, so the only kinks are the joints);
3. give each piece a duration that grows sub-linearly with its length (isochrony) and move
   the pen along it with a minimum-jerk bell-shaped speed, time-warped for asymmetry and
   slowed where the curve bends (the two-thirds power law of human handwriting, and more
   in hairpin turns); the speed is zero at the stroke's ends and at every joint, so
   position and velocity are continuous in time even through a corner;
4. sample the pen position at ``n_steps`` equally spaced times.

All randomness comes from a :class:`numpy.random.Generator` seeded from ``(seed, digit)``,
so a digit's samples do not depend on which other digits are generated with it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.interpolate import make_interp_spline
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from cvae_dmp.errors import DataError, OutOfRangeError, UnknownTaskError, checked_integer

Piece = tuple[tuple[float, float], ...]
Stroke = tuple[Piece, ...]

#: Single-stroke templates per digit: one or more styles, each a sequence of pieces whose
#: joints are corners. Coordinates in the unit square, x to the right, y up.
# fmt: off
TEMPLATES: dict[str, tuple[Stroke, ...]] = {
    "0": (
        # Counter-clockwise from the top, closing with a small overlap.
        (((0.55, 1.00), (0.30, 0.90), (0.13, 0.62), (0.14, 0.28), (0.35, 0.03), (0.65, 0.03),
          (0.86, 0.30), (0.87, 0.68), (0.70, 0.95), (0.45, 0.96)),),
    ),
    "1": (
        # A slanted down-stroke, plain or with a lead-in hook.
        (((0.58, 1.00), (0.50, 0.50), (0.42, 0.00)),),
        (((0.40, 0.82), (0.49, 0.90), (0.58, 1.00)),
         ((0.58, 1.00), (0.50, 0.50), (0.42, 0.00))),
    ),
    "2": (
        # Top arc into the diagonal; a corner or a small loop at the bottom left; the bar.
        (((0.15, 0.75), (0.30, 0.95), (0.55, 1.00), (0.80, 0.85), (0.75, 0.58), (0.45, 0.30),
          (0.10, 0.00)),
         ((0.10, 0.00), (0.50, 0.03), (0.90, 0.00))),
        (((0.15, 0.75), (0.30, 0.95), (0.55, 1.00), (0.80, 0.85), (0.75, 0.58), (0.45, 0.30),
          (0.18, 0.07), (0.11, 0.13), (0.17, 0.18), (0.26, 0.08), (0.45, 0.03), (0.90, 0.02)),),
    ),
    "3": (
        # Two bumps, meeting in a cusp or in a smooth turn at the middle.
        (((0.15, 0.85), (0.45, 1.00), (0.78, 0.88), (0.75, 0.63), (0.42, 0.52)),
         ((0.42, 0.52), (0.75, 0.45), (0.85, 0.20), (0.60, 0.01), (0.30, 0.02), (0.10, 0.15))),
        (((0.15, 0.85), (0.45, 1.00), (0.78, 0.88), (0.74, 0.65), (0.56, 0.59), (0.43, 0.52),
          (0.56, 0.46), (0.75, 0.42), (0.85, 0.20), (0.60, 0.01), (0.30, 0.02), (0.10, 0.15)),),
    ),
    "4": (
        # Open four: left arm down, bar to the right, up to the stem's top, down the stem.
        (((0.20, 1.00), (0.15, 0.65), (0.10, 0.38)),
         ((0.10, 0.38), (0.45, 0.39), (0.80, 0.40)),
         ((0.80, 0.40), (0.77, 0.70), (0.74, 1.00)),
         ((0.74, 1.00), (0.72, 0.50), (0.70, 0.00))),
    ),
    "5": (
        # Top bar right to left, down, then the belly.
        (((0.85, 1.00), (0.55, 0.99), (0.25, 0.98)),
         ((0.25, 0.98), (0.22, 0.78), (0.20, 0.58)),
         ((0.20, 0.58), (0.50, 0.66), (0.80, 0.52), (0.83, 0.22), (0.55, 0.02), (0.15, 0.10))),
    ),
    "6": (
        # Down the left from the top right, round the bottom loop, ending inside it.
        (((0.75, 1.00), (0.40, 0.82), (0.17, 0.45), (0.22, 0.10), (0.52, 0.00), (0.80, 0.18),
          (0.75, 0.45), (0.45, 0.52), (0.20, 0.32)),),
    ),
    "7": (
        # Top bar (with or without a tick at its start), then the diagonal.
        (((0.10, 1.00), (0.50, 1.00), (0.90, 1.00)),
         ((0.90, 1.00), (0.62, 0.50), (0.38, 0.00))),
        (((0.08, 0.86), (0.09, 0.93), (0.10, 1.00)),
         ((0.10, 1.00), (0.50, 1.00), (0.90, 1.00)),
         ((0.90, 1.00), (0.62, 0.50), (0.38, 0.00))),
    ),
    "8": (
        # From the top right over the top, an S down to the bottom loop, back up to the start.
        (((0.75, 0.90), (0.50, 1.00), (0.24, 0.88), (0.30, 0.64), (0.50, 0.52), (0.75, 0.35),
          (0.78, 0.12), (0.50, 0.00), (0.22, 0.12), (0.25, 0.35), (0.50, 0.52), (0.72, 0.68),
          (0.74, 0.90)),),
    ),
    "9": (
        # The head counter-clockwise from its right side, then the stem down.
        (((0.80, 0.88), (0.55, 1.00), (0.25, 0.90), (0.20, 0.68), (0.45, 0.52), (0.72, 0.60),
          (0.80, 0.88)),
         ((0.80, 0.88), (0.76, 0.45), (0.68, 0.00))),
    ),
}
# fmt: on

#: The digits the generator knows, in order.
DIGITS: tuple[str, ...] = tuple(TEMPLATES)

#: The most values (trajectories x steps x 2) one call generates: 2 GiB of float64.
MAX_VALUES = 2**28

_JITTER = 0.035  # standard deviation of the control-point jitter, in units of the square
_JITTER_CORRELATION = 0.6  # AR(1) coefficient of the jitter along the stroke
_DENSE = 400  # spline evaluations per piece for the arclength / effort tables
_CURVATURE_FLOOR = 1.0  # curvature (1 / unit) below which the pen no longer speeds up
_CURVATURE_TIGHT = 15.0  # curvature above which the pen slows down more, as at a cusp
_CURVATURE_CAP = 200.0  # curvature above which the pen no longer slows down
_SLOWDOWN_SMOOTHING = 0.06  # width of the smoothing of the slowdown, as a fraction of a piece


def synthetic_digits(
    digits: Sequence[str] = DIGITS,
    n_per_task: int = 20,
    n_steps: int = 100,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Generate handwriting-like single-stroke digits.

    Parameters
    ----------
    digits : sequence of str
        Digits to generate, each one of ``"0"`` ... ``"9"``, without repeats.
    n_per_task : int
        Samples per digit, at least 1.
    n_steps : int
        Time samples per trajectory, at least 2.
    seed : int
        Seed; the samples of a digit are a function of ``(seed, digit)`` only.

    Returns
    -------
    trajectories : ndarray, shape (len(digits) * n_per_task, n_steps, 2)
        Pen positions (x right, y up), roughly within the unit square but not normalised,
        sampled at equal time steps; grouped by digit in the order of ``digits``.
    labels : ndarray, shape (len(digits) * n_per_task,)
        Index into ``digits`` of each trajectory (int64).

    Raises
    ------
    UnknownTaskError
        If a digit is unknown (or none is given).
    DataError
        If a digit repeats.
    ArgumentTypeError
        If ``n_per_task``, ``n_steps`` or ``seed`` is not an integer.
    OutOfRangeError
        If ``n_per_task`` or ``n_steps`` is too small, ``seed`` negative, or the set would
        hold more than ``MAX_VALUES`` values.
    """
    digits = tuple(digits)
    unknown = [digit for digit in digits if digit not in TEMPLATES]
    if unknown or not digits:
        raise UnknownTaskError(f"unknown digits {unknown}; choose from {list(DIGITS)}")
    if len(set(digits)) != len(digits):
        raise DataError(f"digits must not repeat, got {list(digits)}")
    n_per_task = checked_integer("n_per_task", n_per_task, 1)
    n_steps = checked_integer("n_steps", n_steps, 2)
    seed = checked_integer("seed", seed, 0)
    if len(digits) * n_per_task * n_steps * 2 > MAX_VALUES:
        raise OutOfRangeError(
            f"n_per_task * n_steps: {len(digits)} digits x {n_per_task} x {n_steps} x 2 "
            f"values exceed {MAX_VALUES}"
        )
    trajectories = np.empty((len(digits) * n_per_task, n_steps, 2))
    for position, digit in enumerate(digits):
        rng = np.random.default_rng([seed, DIGITS.index(digit)])
        styles = TEMPLATES[digit]
        for sample in range(n_per_task):
            style = styles[rng.integers(len(styles))]
            trajectories[position * n_per_task + sample] = _write(style, n_steps, rng)
    labels = np.repeat(np.arange(len(digits), dtype=np.int64), n_per_task)
    return trajectories, labels


def _write(stroke: Stroke, n_steps: int, rng: np.random.Generator) -> np.ndarray:
    """Draw one deformed, timed sample of a stroke: shape (n_steps, 2)."""
    pieces = [_PenPiece(control) for control in _deform(stroke, rng)]
    effort = np.array([piece.effort for piece in pieces])
    duration = effort**0.6 * np.exp(0.15 * rng.standard_normal(len(pieces)))
    bounds = np.concatenate(([0.0], np.cumsum(duration))) / duration.sum()
    time = np.linspace(0.0, 1.0, n_steps)
    which = np.clip(np.searchsorted(bounds, time, side="right") - 1, 0, len(pieces) - 1)
    path = np.empty((n_steps, 2))
    for index, piece in enumerate(pieces):
        mask = which == index
        local = (time[mask] - bounds[index]) / (bounds[index + 1] - bounds[index])
        path[mask] = piece.at(_bell_progress(local, rng.uniform(-0.4, 0.4)))
    return path


def _deform(stroke: Stroke, rng: np.random.Generator) -> list[np.ndarray]:
    """Jitter and affinely distort a stroke's control points; one (m, 2) array per piece."""
    sizes = [len(piece) for piece in stroke]
    # The joint between two pieces is stored in both; keep one copy so both move together.
    unique = np.array([stroke[0][0], *(point for piece in stroke for point in piece[1:])])
    noise = rng.standard_normal(unique.shape)
    jitter = np.empty_like(noise)
    jitter[0] = noise[0]
    for i in range(1, len(noise)):
        jitter[i] = (
            _JITTER_CORRELATION * jitter[i - 1] + np.sqrt(1.0 - _JITTER_CORRELATION**2) * noise[i]
        )
    angle = np.deg2rad(rng.normal(0.0, 4.0))
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    shear = np.array([[1.0, np.clip(rng.normal(0.12, 0.1), -0.1, 0.35)], [0.0, 1.0]])
    aspect = np.diag(np.exp(rng.normal(0.0, 0.1) * np.array([1.0, -1.0])))
    affine = rotation @ shear @ aspect
    points = (unique + _JITTER * jitter - 0.5) @ affine.T + 0.5
    ends = np.cumsum([size - 1 for size in sizes])
    starts = np.concatenate(([0], ends[:-1]))
    return [points[start : end + 1] for start, end in zip(starts, ends, strict=True)]


class _PenPiece:
    """A spline through control points, with a table of the effort to travel along it.

    The effort of a stretch is its length weighted by ``(curvature + floor)^(1/3)``, times
    ``(1 + curvature / tight)^(1/2)`` for hairpin turns, with the curvature capped and the
    weight smoothed along the piece. The pen covers equal effort in equal time, so its speed
    follows the two-thirds power law of handwriting in ordinary bends, nearly stops in
    hairpins, and changes gradually.
    """

    def __init__(self, control: np.ndarray) -> None:
        chord = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(control, axis=0), axis=1))))
        self._spline = make_interp_spline(chord / chord[-1], control, k=min(3, len(control) - 1))
        self._u = np.linspace(0.0, 1.0, _DENSE)
        velocity = self._spline(self._u, 1)
        acceleration = self._spline(self._u, 2)
        speed = np.linalg.norm(velocity, axis=1)
        cross = np.abs(velocity[:, 0] * acceleration[:, 1] - velocity[:, 1] * acceleration[:, 0])
        curvature = cross / np.maximum(speed, 1e-12) ** 3
        curvature = np.minimum(curvature, _CURVATURE_CAP)
        weight = np.cbrt(curvature + _CURVATURE_FLOOR) * np.sqrt(1.0 + curvature / _CURVATURE_TIGHT)
        # A smooth upper envelope: the pen slows down before a tight bend and keeps slow
        # through it, and does not react to the small curvature changes at every knot.
        width = round(_SLOWDOWN_SMOOTHING * _DENSE)
        envelope = maximum_filter1d(weight, width, mode="nearest")
        slowdown = gaussian_filter1d(envelope, width / 2, mode="nearest")
        rate = speed * slowdown
        steps = 0.5 * (rate[1:] + rate[:-1]) * np.diff(self._u)
        self._effort = np.concatenate(([0.0], np.cumsum(steps)))

    @property
    def effort(self) -> float:
        """Total effort of the piece."""
        return float(self._effort[-1])

    def at(self, progress: np.ndarray) -> np.ndarray:
        """Points at fractions ``progress`` (shape (n,)) of the effort: shape (n, 2)."""
        return self._spline(np.interp(progress * self._effort[-1], self._effort, self._u))


def _bell_progress(tau: np.ndarray, asymmetry: float) -> np.ndarray:
    """Minimum-jerk progress 10s^3 - 15s^4 + 6s^5 of warped time s = tau + a tau (1 - tau).

    ``tau`` in [0, 1] maps monotonically onto [0, 1] for ``|asymmetry| < 1``; velocity and
    acceleration vanish at both ends, and the speed peak moves early (a > 0) or late (a < 0).
    """
    s = tau + asymmetry * tau * (1.0 - tau)
    return s**3 * (10.0 + s * (6.0 * s - 15.0))
