"""Occupancy grids of a floor and room connectivity (reused by mission planning).

Grid convention: ``grid[row, col]`` is the cell whose centre is
``(x0 + (col + 0.5) · resolution, y0 + (row + 0.5) · resolution)``, rows along +y, with
``(x0, y0)`` = :attr:`OccupancyGrid.origin`. A cell is occupied when its centre lies within
``inflate`` of an included footprint (the robot's radius: a free cell is where the robot's centre
may go).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from firebot.sim.building.shapes import Box

if TYPE_CHECKING:
    from firebot.sim.building.layout import Layout

LAYERS = ("walls", "furniture", "debris_tall", "debris_low", "survivors", "decoys", "fires")
"""What :func:`occupancy_grid` can include."""


@dataclass(frozen=True)
class OccupancyGrid:
    occupied: np.ndarray
    """(rows, cols) bool."""
    origin: tuple[float, float]
    resolution: float

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) int (row, col) of world points (N, 2); may fall outside the grid."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        col = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(int)
        row = np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(int)
        return np.stack([row, col], axis=1)

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """(x (cols,), y (rows,)) of the cell centres."""
        rows, cols = self.occupied.shape
        xs = self.origin[0] + (np.arange(cols) + 0.5) * self.resolution
        ys = self.origin[1] + (np.arange(rows) + 0.5) * self.resolution
        return xs, ys


def _boxes(layout: Layout, include: Iterable[str]) -> list[Box]:
    include = tuple(include)
    unknown = sorted(set(include) - set(LAYERS))
    if unknown:
        raise ValueError(f"unknown occupancy layer(s) {unknown}; choose from {list(LAYERS)}")
    boxes: list[Box] = []
    if "walls" in include:
        boxes += layout.walls
    if "furniture" in include:
        boxes += layout.furniture
    for kind in ("debris_tall", "debris_low"):
        if kind in include:
            boxes += [d for d in layout.debris if d.kind == kind]
    if "survivors" in include:
        boxes += [s.footprint for s in layout.survivors]
    if "decoys" in include:
        boxes += [d.footprint for d in layout.decoys if d.kind != "poster"]
    if "fires" in include:
        boxes += [Box(f.name, "fire", f.center[:2], (f.radius, f.radius), 0.3) for f in layout.fires]
    return boxes


def occupancy_grid(
    layout: Layout,
    resolution: float = 0.05,
    inflate: float = 0.2,
    include: Iterable[str] = ("walls", "furniture", "debris_tall"),
) -> OccupancyGrid:
    """Cells (``resolution`` m) within ``inflate`` m of the included footprints, over the floor.

    ``layout`` may be a :class:`Layout` or a built ``Building`` (its ``.layout`` is used).
    """
    layout = getattr(layout, "layout", layout)
    if not resolution > 0 or inflate < 0:
        raise ValueError(f"need resolution > 0 and inflate >= 0, got {resolution}, {inflate}")
    x0, y0, x1, y1 = layout.extent
    margin = 0.5
    origin = (x0 - margin, y0 - margin)
    cols = int(np.ceil((x1 - x0 + 2 * margin) / resolution))
    rows = int(np.ceil((y1 - y0 + 2 * margin) / resolution))
    occupied = np.zeros((rows, cols), dtype=bool)
    xs = origin[0] + (np.arange(cols) + 0.5) * resolution
    ys = origin[1] + (np.arange(rows) + 0.5) * resolution
    for box in _boxes(layout, include):
        reach = float(np.hypot(*box.half)) + inflate
        c0, c1 = np.searchsorted(xs, [box.center[0] - reach, box.center[0] + reach])
        r0, r1 = np.searchsorted(ys, [box.center[1] - reach, box.center[1] + reach])
        if c0 >= c1 or r0 >= r1:
            continue
        dx = xs[c0:c1][None, :] - box.center[0]  # (1, w)
        dy = ys[r0:r1][:, None] - box.center[1]  # (h, 1)
        cos, sin = np.cos(box.yaw), np.sin(box.yaw)
        local_x = np.abs(cos * dx + sin * dy) - box.half[0]  # (h, w) beyond the box's half length
        local_y = np.abs(-sin * dx + cos * dy) - box.half[1]
        # distance from the cell centre to the box (0 inside)
        distance = np.hypot(np.maximum(local_x, 0.0), np.maximum(local_y, 0.0))
        occupied[r0:r1, c0:c1] |= distance <= inflate
    # outside the building is not free space the robot can use
    outside_x = (xs < x0) | (xs > x1)
    outside_y = (ys < y0) | (ys > y1)
    occupied[:, outside_x] = True
    occupied[outside_y, :] = True
    return OccupancyGrid(occupied, origin, resolution)


def rooms_reachable(
    layout: Layout,
    resolution: float = 0.05,
    inflate: float = 0.2,
    include: Iterable[str] = ("walls", "furniture", "debris_tall"),
) -> dict[str, bool]:
    """Room name (and ``corridor``) → whether the robot's centre can get there from the start.

    Free cells of :func:`occupancy_grid` connected (4-neighbour) to the start's cell; a room counts
    as reached when any free cell inside its rectangle is connected. Fires are ignored unless
    ``include`` has ``fires``.
    """
    layout = getattr(layout, "layout", layout)
    grid = occupancy_grid(layout, resolution, inflate, include)
    labels, _ = ndimage.label(~grid.occupied)
    row, col = grid.cell_of(np.array([layout.start[:2]]))[0]
    start_label = labels[row, col]
    if start_label == 0:
        raise ValueError(f"the start {layout.start[:2]} is inside an obstacle on the occupancy grid")
    xs, ys = grid.cell_centres()
    result = {}
    for room in (layout.corridor, *layout.rooms):
        rx0, ry0, rx1, ry1 = room.rect
        cols = (xs > rx0) & (xs < rx1)
        rows = (ys > ry0) & (ys < ry1)
        result[room.name] = bool((labels[np.ix_(rows, cols)] == start_label).any())
    return result
