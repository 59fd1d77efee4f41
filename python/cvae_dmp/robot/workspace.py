"""Where an arm can send its hand: a disc in the table plane around its base.

The Panda of our environments and of panda-gym stands at ``(-0.6, 0)`` and, with the hand
pointing down, reaches push height up to about 0.79 m from its base in the plane
(:data:`PANDA`); past it the hand crawls towards a target it cannot reach. The adapters
declare their arm's workspace, the teacher keeps its push start within it, and the
executor keeps the hand's targets within it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PANDA", "Workspace"]


@dataclass(frozen=True)
class Workspace:
    """The plane disc of radius ``reach`` (m) about ``base`` ``(x, y)`` that the hand reaches."""

    base: tuple[float, float]
    reach: float

    def clamp(self, point: np.ndarray) -> np.ndarray:
        """``point`` (2,) or (3,) moved towards the base in the plane to within reach
        (heights kept); a copy."""
        point = np.array(point, dtype=np.float64)
        base = np.asarray(self.base, dtype=np.float64)
        distance = float(np.linalg.norm(point[:2] - base))
        if distance > self.reach:
            point[:2] = base + (point[:2] - base) * (self.reach / distance)
        return point


#: The Panda arm of our environments and panda-gym's.
PANDA = Workspace(base=(-0.6, 0.0), reach=0.79)
