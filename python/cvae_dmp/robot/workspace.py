"""Where and how fast an arm can send its hand: a disc in the table plane around its base,
and a top speed.

The Panda of our environments and of panda-gym stands at ``(-0.6, 0)`` and, with the hand
pointing down, reaches push height up to about 0.79 m from its base in the plane
(:data:`PANDA`); past it the hand crawls towards a target it cannot reach. Its action moves
the hand at most 5 cm per tick; a stroke played that fast leaves the arm no margin to keep
up or to brake, so the executor plays strokes at most at :attr:`Workspace.speed`. The
adapters declare their arm's workspace, the teacher keeps its push start within it, and the
executor keeps the hand's targets within it and its strokes below its speed. The hand is more
than its end effector: :attr:`Workspace.hand` says which boxes about the end effector it
fills, so that the strokes planned around an obstacle keep the whole hand out of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PANDA", "PANDA_HAND", "Workspace", "meeting_box"]

#: A box about the end effector: its lowest and its highest corner (m, world axes).
Part = tuple[tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class Workspace:
    """The plane disc of radius ``reach`` (m) about ``base`` ``(x, y)`` that the hand reaches,
    and the fastest the executor moves it.

    Attributes
    ----------
    base : (float, float)
        The arm's base in the table plane (m).
    reach : float
        Radius of the disc (m).
    speed : float or None
        The fastest (m per control tick) the executor plays a stroke that keeps its grip;
        None: as fast as the demonstrations.
    hand : tuple of ((float, float, float), (float, float, float))
        The boxes the hand (and an object it holds) fills, each as its lowest and highest
        corner relative to the end effector (m, world axes, the hand pointing down at its
        rest heading); empty: the end effector alone.
    """

    base: tuple[float, float]
    reach: float
    speed: float | None = None
    hand: tuple[Part, ...] = ()

    def __post_init__(self) -> None:
        if not self.reach > 0:
            raise ValueError(f"reach: expected a radius > 0 (m), got {self.reach}")
        if self.speed is not None and not self.speed > 0:
            raise ValueError(f"speed: expected None or > 0 (m per tick), got {self.speed}")
        for low, high in self.hand:
            if len(low) != 3 or len(high) != 3 or not np.all(np.less_equal(low, high)):
                raise ValueError(
                    f"hand: expected boxes as (low, high) corners of 3 coordinates each, "
                    f"low <= high, got {(low, high)}"
                )

    def clamp(self, point: np.ndarray) -> np.ndarray:
        """``point`` (2,) or (3,) moved towards the base in the plane to within reach
        (heights kept); a copy."""
        point = np.array(point, dtype=np.float64)
        base = np.asarray(self.base, dtype=np.float64)
        distance = float(np.linalg.norm(point[:2] - base))
        if distance > self.reach:
            point[:2] = base + (point[:2] - base) * (self.reach / distance)
        return point


def meeting_box(part: Part, centre: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the end effector puts a part of the hand in a box: the centre and half extents
    (3,) of the places of the end effector at which ``part`` (its corners about the end
    effector) overlaps the box ``centre``, ``half`` (3,) each: the box grown by the part,
    moved against the part's offset."""
    low, high = (np.asarray(corner, dtype=np.float64) for corner in part)
    return np.asarray(centre) - (low + high) / 2.0, np.asarray(half) + (high - low) / 2.0


#: The Panda hand pointing down, as PyBullet's bounding boxes of its links measure it about
#: the end effector (the grasp point between the finger tips): the fingers with a held 4 cm
#: cube, and the hand (22 cm across along the fingers' travel, y).
PANDA_HAND: tuple[Part, ...] = (
    ((-0.02, -0.03, -0.02), (0.02, 0.03, 0.05)),
    ((-0.036, -0.105, 0.035), (0.036, 0.108, 0.135)),
)

#: The Panda arm of our environments and panda-gym's. Its speed, 3.5 cm per tick (0.7 of the
#: action's 5 cm), was chosen among none / 4.5 / 4 / 3.5 cm on tuning seeds: the fastest at
#: which no reach was lost (docs/robot.md, "Choices, measured").
PANDA = Workspace(base=(-0.6, 0.0), reach=0.79, speed=0.035, hand=PANDA_HAND)
