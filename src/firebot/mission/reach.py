"""What the rules let any robot see: which survivors lie within reach of the heat keep-out.

Evaluation only, from the simulator's ground truth (the robot never gets it). Issue 13 asks the
robot to keep at least ``heat_keepout_m`` (1 m) from anything above ``heat_threshold_c``
(100 °C), and a fire in a corridor or in a doorway can close rooms to it. A survivor in such a
room cannot be found by any robot that keeps the rule, however well it sees and thinks, so a
sweep's count is read against what was *possible*: :func:`survivors_within_reach`.

The test is generous to the robot, so that "out of reach" is a safe claim:

- heat is what the heat model (``sim.building.heat``) puts above the threshold on the floor and
  on the plan's walls, and the flames' own disc, at sim time 0 (flicker moves the edge by
  centimetres);
- the robot's centre may stand on any cell of the occupancy grid (walls, furniture and tall
  debris inflated by the robot's radius) that is at least the keep-out from every hot cell and
  8-connected to the start through such cells;
- a survivor is within reach when her head or torso centre lies within ``sight_range_m`` of such
  a cell with no wall of the plan on the straight line between them. Furniture, posture and
  smoke are ignored: they can hide her, never bring her nearer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from firebot.mission.navigation import NavigationConfig


@dataclass(frozen=True)
class ReachConfig:
    """The keep-out rule and the generous sight test (see the module docstring)."""

    heat_threshold_c: float = NavigationConfig.heat_threshold_c
    """Readings above this are heat to keep away from, °C (issue 13; the navigator's own)."""
    heat_keepout_m: float = NavigationConfig.heat_keepout_m
    """The robot's centre keeps at least this far from heat, m (issue 13; the navigator's own)."""
    robot_radius_m: float = NavigationConfig.robot_radius_m
    """Free cells are this far from walls and furniture (the navigator's own), m."""
    sight_range_m: float = 5.0
    """A survivor this near a free cell, with no wall between, counts as seeable, m: beyond the
    mission's own reach (its depth is mapped to 4 m, its viewpoints cover floor to 3 m)."""
    escape_margin_m: float = 0.8
    """A robot that starts inside a keep-out may cross this much beyond it to leave (the
    navigator's escape searches the keep-out + 0.8 m), m."""
    resolution_m: float = 0.05
    """Grid cell, m."""

    def __post_init__(self) -> None:
        for name in ("heat_keepout_m", "robot_radius_m", "sight_range_m", "resolution_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ReachConfig.{name} must be positive, got {getattr(self, name)}")
        if self.escape_margin_m < 0:
            raise ValueError(f"ReachConfig.escape_margin_m must be >= 0, got {self.escape_margin_m}")


def _free_of_heat(layout, config: ReachConfig):
    """(grid, free bool (rows, cols), walls bool (rows, cols)): where the robot's centre may
    stand under the keep-out, and the plan's walls on the same grid."""
    from firebot.sim.building.heat import surface_temperature_c
    from firebot.sim.building.occupancy import occupancy_grid

    res = config.resolution_m
    grid = occupancy_grid(layout, res, config.robot_radius_m)
    walls = occupancy_grid(layout, res, 0.0, include=("walls",)).occupied
    xs, ys = grid.cell_centres()
    gx, gy = np.meshgrid(xs, ys)
    hot = np.zeros(grid.occupied.shape, bool)
    if layout.fires:
        for z, where in ((0.0, ~walls), (0.35, walls), (1.0, walls)):  # floor; wall faces
            rows, cols = np.nonzero(where)
            points = np.stack([gx[rows, cols], gy[rows, cols], np.full(len(rows), z)], axis=1)
            above = surface_temperature_c(points, layout, 0.0) > config.heat_threshold_c
            hot[rows[above], cols[above]] = True
        for fire in layout.fires:
            hot |= np.hypot(gx - fire.center[0], gy - fire.center[1]) <= fire.radius
    near_heat = (
        ndimage.distance_transform_edt(~hot) * res < config.heat_keepout_m if hot.any() else hot
    )
    standable = ~grid.occupied & ~near_heat
    eight = np.ones((3, 3), bool)
    labels, _ = ndimage.label(standable, structure=eight)
    # A robot that starts inside a keep-out walks out of it first (NavigationConfig's escape):
    # every standable area its free floor joins within the keep-out's reach counts.
    start = np.zeros_like(standable)
    row, col = grid.cell_of(np.array([layout.start[:2]]))[0]
    start[row, col] = True
    escape = (
        ndimage.distance_transform_edt(~start) * res
        <= config.heat_keepout_m + config.escape_margin_m
    )
    walkable, _ = ndimage.label(~grid.occupied & escape, structure=eight)
    leaving = walkable == walkable[row, col] if walkable[row, col] else start
    free = np.isin(labels, np.unique(labels[leaving & standable])) & standable
    return grid, free, walls


def _seen_from(target_xy: np.ndarray, free_xy: np.ndarray, grid, walls: np.ndarray,
               config: ReachConfig) -> float | None:  # fmt: skip
    """The distance, m, from ``target_xy`` to the nearest of the free cells ``free_xy`` (N, 2)
    with no wall cell on the line between them, within ``sight_range_m``; None when there is none."""
    distance = np.hypot(*(free_xy - target_xy).T)
    near = distance <= config.sight_range_m
    if not near.any():
        return None
    order = np.argsort(distance[near], kind="stable")
    spots, distance = free_xy[near][order], distance[near][order]
    steps = int(np.ceil(config.sight_range_m / (config.resolution_m / 2))) + 1
    fraction = np.linspace(0.0, 1.0, steps)
    rows, cols = walls.shape
    for start in range(0, len(spots), 4096):
        block, length = spots[start : start + 4096], distance[start : start + 4096]
        line = block[:, None, :] + fraction[None, :, None] * (target_xy - block)[:, None, :]
        cell = grid.cell_of(line.reshape(-1, 2))
        r = np.clip(cell[:, 0], 0, rows - 1).reshape(line.shape[:2])
        c = np.clip(cell[:, 1], 0, cols - 1).reshape(line.shape[:2])
        # the last 0.1 m is the survivor's own place (a back against a wall)
        clear = ~(walls[r, c] & (length[:, None] * (1.0 - fraction[None, :]) > 0.1)).any(axis=1)
        if clear.any():
            return float(length[np.argmax(clear)])
    return None


def survivors_within_reach(layout, config: ReachConfig | None = None) -> list[dict]:
    """For each true survivor of ``layout`` (a ``Layout`` or a built ``Building``):
    ``{name, room, within_reach, seen_from_m}``, where ``seen_from_m`` is the distance from her
    head or torso to the nearest spot the rule allows that sees her (None when out of reach)."""
    config = config or ReachConfig()
    layout = getattr(layout, "layout", layout)
    grid, free, walls = _free_of_heat(layout, config)
    xs, ys = grid.cell_centres()
    rows, cols = np.nonzero(free)
    free_xy = np.stack([xs[cols], ys[rows]], axis=1)
    out = []
    for survivor in layout.survivors:
        seen = [_seen_from(np.asarray(part[:2], float), free_xy, grid, walls, config)
                for part in (survivor.head, survivor.torso)]  # fmt: skip
        seen = [s for s in seen if s is not None]
        out.append({"name": survivor.name, "room": survivor.room, "within_reach": bool(seen),
                    "seen_from_m": round(min(seen), 3) if seen else None})  # fmt: skip
    return out
