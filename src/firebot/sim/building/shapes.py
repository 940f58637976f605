"""The one shape the building is made of: an oriented box standing on the floor."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Box:
    """An oriented box standing on the floor (or at ``z0``): footprint centre, half-sizes, yaw."""

    name: str
    kind: str
    center: tuple[float, float]
    half: tuple[float, float]
    """Half length along the box's own x, half width along its y, m."""
    height: float
    yaw: float = 0.0
    z0: float = 0.0

    def distance_to(self, point) -> float:
        """Horizontal distance from ``point`` (x, y) to the footprint (0 inside), m."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = point[0] - self.center[0], point[1] - self.center[1]
        along = abs(c * dx + s * dy) - self.half[0]
        across = abs(-s * dx + c * dy) - self.half[1]
        return math.hypot(max(along, 0.0), max(across, 0.0))

    def corners(self) -> np.ndarray:
        """(4, 2) footprint corners."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * np.asarray(self.half)
        return local @ np.array([[c, s], [-s, c]]) + np.asarray(self.center)
