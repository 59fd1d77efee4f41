"""Where and how fast an arm can send its hand: a disc in the table plane around its base,
and a top speed.

The Panda of our environments and of panda-gym stands at ``(-0.6, 0)`` and, with the hand
pointing down, reaches push height up to about 0.79 m from its base in the plane
(:data:`PANDA`); past it the hand crawls towards a target it cannot reach. Its action moves
the hand at most 5 cm per tick; a stroke played that fast leaves the arm no margin to keep
up or to brake, so the executor plays strokes at most at :attr:`Workspace.speed`. The
adapters declare their arm's workspace, the teacher keeps its push start within it, and the
executor keeps the hand's targets within it and its strokes below its speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PANDA", "Workspace"]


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
    """

    base: tuple[float, float]
    reach: float
    speed: float | None = None

    def __post_init__(self) -> None:
        if not self.reach > 0:
            raise ValueError(f"reach: expected a radius > 0 (m), got {self.reach}")
        if self.speed is not None and not self.speed > 0:
            raise ValueError(f"speed: expected None or > 0 (m per tick), got {self.speed}")

    def clamp(self, point: np.ndarray) -> np.ndarray:
        """``point`` (2,) or (3,) moved towards the base in the plane to within reach
        (heights kept); a copy."""
        point = np.array(point, dtype=np.float64)
        base = np.asarray(self.base, dtype=np.float64)
        distance = float(np.linalg.norm(point[:2] - base))
        if distance > self.reach:
            point[:2] = base + (point[:2] - base) * (self.reach / distance)
        return point


#: The Panda arm of our environments and panda-gym's. Its speed, 3.5 cm per tick (0.7 of the
#: action's 5 cm), was chosen among none / 4.5 / 4 / 3.5 cm on tuning seeds: the fastest at
#: which no reach was lost (docs/robot.md, "Choices, measured").
PANDA = Workspace(base=(-0.6, 0.0), reach=0.79, speed=0.035)
