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

    def corners(self) -> np.ndarray:
        """(4, 2) footprint corners."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * np.asarray(self.half)
        return local @ np.array([[c, s], [-s, c]]) + np.asarray(self.center)
