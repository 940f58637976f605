"""Moving through the building: viewpoints from the floor plan, A* on a mapped grid, heat keep-out.

The robot knows the floor plan only (walls, doorways, room rectangles). :class:`OccupancyMap`
starts from the plan's walls and adds, from every depth scan (:class:`~firebot.mission.robot.Scan`):

* **obstacles**: points between ``obstacle_min_height_m`` (above the 3 cm debris the tripod steps
  over) and ``obstacle_max_height_m`` that are not the plan's walls, counted per cell; a cell is
  an obstacle once it has ``obstacle_min_hits`` such points and they outnumber a fraction of
  the floor points seen in it (which clears cells where a misplaced point once fell);
* **heat**: every point whose registered thermal reading exceeds ``heat_threshold_c``; cells
  within ``heat_keepout_m`` of one are forbidden.

Grid convention as ``firebot.sim.building.occupancy``: ``grid[row, col]``, rows along +y, 5 cm
cells over the plan's extent plus 0.5 m. Obstacles are inflated by the robot's radius plus a
margin (a free cell is where the robot's centre may go); the step cost rises near obstacles so
paths keep to the middle of doorways. :func:`astar` is a heap-based A* on the 8-connected grid.

:class:`Navigator` walks to a viewpoint: plan, follow (the robot's pure pursuit), map as it goes,
re-plan when the way ahead becomes blocked or the robot is stranded, and explain a failure
(heat, mapped obstacles, or the plan itself) so that a room it cannot reach is reported
unsearched with the reason.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from firebot.mission.events import EventLog
from firebot.mission.localisation import plan_grid_frame, rasterise_boxes
from firebot.mission.robot import Robot, Scan


@dataclass(frozen=True)
class NavigationConfig:
    """Grid, mapping, heat keep-out, planning and viewpoints."""

    resolution_m: float = 0.05
    """Grid cell, m."""
    robot_radius_m: float = 0.2
    """Half the diagonal of the footprint with legs out (BuildingConfig.robot_radius_m), m."""
    clearance_margin_m: float = 0.04
    """Added to the radius when inflating: pose error and sway, m (doorways leave ≥ 0.32 m)."""
    squeeze_radius_m: float = 0.17
    """Half the hexapod's width across its direction of travel, legs out, m: where no path keeps
    ``robot_radius_m`` + ``clearance_margin_m`` from every wall and mapped obstacle (a passage
    the building leaves 0.5 m wide, mapped a cell narrower), the path may squeeze to this."""
    proximity_cost: float = 3.0
    """Extra step cost next to an inflated obstacle, falling to 0 at ``proximity_range_m``."""
    proximity_range_m: float = 0.35
    obstacle_min_height_m: float = 0.08
    """Points below are floor or low debris (≤ 3 cm, stepped over; depth noise ~1.5 cm at 2 m)."""
    obstacle_max_height_m: float = 1.0
    """Points above do not block the robot (mast top ≈ 0.5 m; table tops count), m."""
    obstacle_max_range_m: float = 4.0
    """Farther points are too noisy to map, m."""
    obstacle_min_hits: int = 3
    floor_clear_fraction: float = 0.3
    """A cell stays an obstacle only while its obstacle points ≥ this × its floor points."""
    wall_ignore_m: float = 0.15
    """Points this close to a plan wall are that wall (not mapped as obstacles), m."""
    heat_threshold_c: float = 100.0
    """Thermal readings above this are heat to keep away from, °C (issue 13)."""
    heat_keepout_m: float = 1.0
    """The robot's centre keeps at least this far from any hot point, m (issue 13)."""
    heat_min_points: int = 2
    """Hot points per cell to count (one noisy thermal pixel is not a fire)."""
    heat_min_cells: int = 4
    """Hot cells count only in 8-connected groups of at least this many (0.01 m² at 5 cm): a fire
    or a hob covers tens of cells, while a door jamb in front of a fire, where the thermal camera
    3 cm beside the depth camera sees the flames past the jamb's edge (parallax up to 6 thermal
    pixels at 0.6 m), is a vertical edge that falls into one or two cells."""
    blocked_check_m: float = 3.0
    """After each scan the next this-many metres of the path are checked against the map, m."""
    max_go_to_s: float = 300.0
    """Simulated walking time one ``go_to`` may spend before the viewpoint is given up, s (the
    floor is ≤ 13 × 9 m: 60 m of walking at the tripod's 0.12 m/s; seed 14 once walked 230 m
    back and forth between two re-plans)."""
    max_replans: int = 12
    """Re-plans per go_to before the viewpoint is given up."""
    reach_tolerance_m: float = 0.2
    """A viewpoint (or its substitute) is reached within this, m."""
    max_walk_s: float = 150.0
    """Sim time per planned walk before it counts as a failure, s."""
    viewpoint_inset_m: float = 0.75
    """Viewpoints stand this far inside a room from its doorway's centre, m."""
    viewpoint_pans: tuple[float, ...] = (1.0, 0.0, -1.0)
    """Head pans at a viewpoint, rad (+ = left): with the 69° colour view, ±1 rad covers ±92°."""
    viewpoint_tilt: float = 0.35
    """Head tilt at a viewpoint, rad down (the camera at 0.42 m sees the floor from 0.6 m on)."""
    second_viewpoint_depth_m: float = 4.0
    """Rooms deeper than this (from the doorway) get a second viewpoint half-way in, m."""
    goal_search_m: float = 0.8
    """If a viewpoint's cell is blocked (furniture), the nearest free cell within this is used."""
    stuck_obstacle_radius_m: float = 0.15
    """Where the robot got stranded, a disc this size ahead of it is marked blocked, m."""
    stuck_repeat_m: float = 0.3
    """A stranding this close to an earlier one marks its obstacle blocked even when re-learning
    freed the robot: the path follower walks the tripod again, which sticks there again (seed 7
    with the packaged faces: stranded eight times in one 0.41 m gap between a wall and a table,
    each time freed by re-learning and led back into it), m."""
    trapped_after: int = 3
    """Freed this many times in a row at one spot (``stuck_repeat_m``) after walks that stalled
    there, and still there: the robot is trapped, and every later goal fails at once with that
    reason (dense seed 1: wedged between a sofa and two walls, 2,400 s of sim time re-planning),
    so the rooms left are reported unsearched and the report comes out."""
    stranded_trapped_after: int = 12
    """Stranded this many times within ``stranded_trap_radius_m`` of the first, each time
    re-learning failed and it backed off, with no goal reached in between: the robot is trapped
    as well (dense seed 8, after the heading fix changed its path: 99 such strandings along one
    2 m stretch of corridor, 3,385 s of sim time and 11 minutes of wall time). Over every
    mission on disk before it, no robot was stranded more than 9 times in a row within 1 m."""
    stranded_trap_radius_m: float = 1.0
    """… m (wider than ``stuck_repeat_m``: a pose estimate drifts while its feet slip)."""
    coverage_target: float = 0.8
    """A room whose floor is seen less than this after its viewpoints gets a follow-up one (at
    0.6, a survivor sitting against the wall beside the doorway, behind the first viewpoint's
    pans, went unseen on seed 4)."""
    coverage_view_range_m: tuple[float, float] = (0.6, 3.0)
    """Floor cells this far from a candidate spot count as what it would see, m (the head at
    0.42 m tilted 0.35 rad sees the floor from 0.6 m; depth is mapped to 4 m)."""
    coverage_candidate_step_m: float = 0.25
    """Spacing of the candidate spots for a follow-up viewpoint, m."""
    walked_corridor_m: float = 0.1
    """Cells this near the path walked so far count as walked: the robot may go back along
    them through heat or obstacles mapped after it passed (``Navigator.plan``), m."""
    look_back_min_area_m2: float = 0.3
    """After a viewpoint's pans, unseen floor of its room at least this big within
    ``coverage_view_range_m`` but outside the pans' view gets one more look, the body turned to
    it: the strip inside a doorway, beside it, is behind a viewpoint that looks into the room,
    and people sit against that wall (seed 31: sitting 0.8 m from the doorway, never in view;
    a seated person covers ~0.3 m² of floor), m²."""
    door_look_distances_m: tuple[float, ...] = (0.8, 1.2, 1.7, 2.3)
    """A room the robot cannot enter is looked into from outside its doorway, from the nearest
    of these distances to the doorway's centre (along its normal, or up to
    ``door_look_offset_m`` aside) that is free, reachable and has a clear sight line through
    the gap: at 0.8 m the 0.8-1.0 m gap shows a 58-64° wedge of the room, m."""
    door_look_offset_m: float = 0.3
    """Sideways offsets tried for a look through a doorway, m (either side)."""
    look_back_view_half_rad: float = 0.45
    """Half the view a pan covers for the look-back test, rad (the thermal camera's 57° view,
    less a margin at its edges)."""

    def __post_init__(self) -> None:
        for name in ("resolution_m", "robot_radius_m", "squeeze_radius_m", "heat_keepout_m",
                     "reach_tolerance_m", "stranded_trap_radius_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"NavigationConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.trapped_after < 1 or self.stranded_trapped_after < 1:
            raise ValueError(f"trapped_after and stranded_trapped_after must be >= 1, got "
                             f"{self.trapped_after}, {self.stranded_trapped_after}")  # fmt: skip
        if not self.viewpoint_pans:
            raise ValueError("viewpoint_pans needs at least one pan")
        if self.heat_min_points < 1 or self.heat_min_cells < 1:
            raise ValueError(f"heat_min_points and heat_min_cells must be >= 1, got "
                             f"{self.heat_min_points}, {self.heat_min_cells}")  # fmt: skip


@dataclass(frozen=True)
class Viewpoint:
    """Where to stand and look: position (m), heading (rad), the room, head pans and tilt (rad)."""

    x: float
    y: float
    yaw: float
    room: str
    pans: tuple[float, ...]
    tilt: float
    follow_up: bool = False
    """A coverage follow-up: ``go_to`` walks there only if the room's floor coverage is still
    below ``coverage_target``, to a spot chosen from the plan and the map then (x, y, yaw here
    are the room's centre, a placeholder); otherwise it returns ``not needed``."""
    through_door: bool = False
    """A look into ``room`` from outside it, through its doorway (:meth:`Navigator.doorway_viewpoint`):
    reaching it does not make the room searched, and failing it does not change the room's status."""


NOT_NEEDED = "not needed"
"""How the reason of a follow-up viewpoint the navigator skips begins (the room is already seen,
or its first viewpoint failed): skipped, not missed."""


@dataclass(frozen=True)
class GoResult:
    reached: bool
    reason: str | None = None
    """Why not, for the report (e.g. the way is within 1 m of heat above 100 °C)."""
    look_from_here: bool = False
    """Not reached, but the robot stands inside the viewpoint's room, turned to its unseen floor:
    look from where it stopped rather than leave the room unseen."""


# ---------------------------------------------------------------------- A*
_MOVES = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def astar(blocked: np.ndarray, cost: np.ndarray, start: tuple[int, int], goal: tuple[int, int]):
    """Cheapest 8-connected path from ``start`` to ``goal`` (row, col) over free cells, or None.

    A step costs its length (1 or √2 cells) times the mean ``cost`` (≥ 1) of its two cells; a
    diagonal step may not cut a blocked corner. The octile distance is admissible since cost ≥ 1.
    Returns the (row, col) cells from start to goal.
    """
    rows, cols = blocked.shape
    if blocked[start] or blocked[goal]:
        return None
    free = (~blocked).ravel().tolist()  # Python lists: per-item access is ~10× numpy's
    cell_cost = cost.ravel().tolist()
    start_i, goal_i = start[0] * cols + start[1], goal[0] * cols + goal[1]
    goal_r, goal_c = goal
    g = {start_i: 0.0}
    parent = {start_i: -1}
    closed = set()
    root2 = math.sqrt(2.0)
    heap = [(0.0, 0.0, start_i)]
    while heap:
        _, g_here, here = heapq.heappop(heap)
        if here == goal_i:
            break
        if here in closed:
            continue
        closed.add(here)
        r, c = divmod(here, cols)
        for dr, dc in _MOVES:
            nr, nc = r + dr, c + dc
            if not (0 <= nr < rows and 0 <= nc < cols):
                continue
            there = nr * cols + nc
            if not free[there] or there in closed:
                continue
            if dr and dc and not (free[r * cols + nc] and free[nr * cols + c]):
                continue
            step = (root2 if dr and dc else 1.0) * 0.5 * (cell_cost[here] + cell_cost[there])
            g_there = g_here + step
            if g_there < g.get(there, math.inf):
                g[there] = g_there
                parent[there] = here
                dy, dx = abs(nr - goal_r), abs(nc - goal_c)
                h = max(dx, dy) + (root2 - 1.0) * min(dx, dy)
                heapq.heappush(heap, (g_there + h, g_there, there))
    if goal_i not in parent:
        return None
    cells = []
    node = goal_i
    while node != -1:
        cells.append(divmod(node, cols))
        node = parent[node]
    return cells[::-1]


# ---------------------------------------------------------------------- the map
class OccupancyMap:
    """Plan walls + obstacles and heat mapped from depth; planning grids derived on demand."""

    def __init__(self, floor_plan: dict, config: NavigationConfig):
        self.config = config
        self.origin, self.shape = plan_grid_frame(floor_plan, config.resolution_m)
        res = config.resolution_m
        self.walls = rasterise_boxes(floor_plan["walls"], self.origin, res, self.shape)
        x0, y0, x1, y1 = floor_plan["extent"]
        xs, ys = self.cell_centres()
        self.outside = (xs[None, :] < x0) | (xs[None, :] > x1) | (ys[:, None] < y0) | (ys[:, None] > y1)
        self.wall_distance = ndimage.distance_transform_edt(~self.walls) * res
        self.obstacle_hits = np.zeros(self.shape, np.int32)
        self.floor_hits = np.zeros(self.shape, np.int32)
        self.hot_hits = np.zeros(self.shape, np.int32)
        self.hot_peak_c = np.full(self.shape, -np.inf)
        """(rows, cols) hottest reading of a hot point placed in each cell, °C (-inf: none)."""
        self.room_cells = {
            room["name"]: rasterise_boxes([_rect_box(room["rect"])], self.origin, res, self.shape)
            & ~(self.wall_distance < res)
            for room in floor_plan["rooms"]
        }
        """Room → (rows, cols) bool cells of its rectangle off the plan's walls."""
        self.virtual = np.zeros(self.shape, bool)
        """Cells marked blocked where the robot was stranded (an obstacle depth did not show)."""
        self._cache: dict | None = None

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        rows, cols = self.shape
        res = self.config.resolution_m
        return (self.origin[0] + (np.arange(cols) + 0.5) * res,
                self.origin[1] + (np.arange(rows) + 0.5) * res)  # fmt: skip

    def cells_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rows, cols, inside) of world points (N, 2)."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        res = self.config.resolution_m
        col = np.floor((xy[:, 0] - self.origin[0]) / res).astype(int)
        row = np.floor((xy[:, 1] - self.origin[1]) / res).astype(int)
        inside = (row >= 0) & (row < self.shape[0]) & (col >= 0) & (col < self.shape[1])
        return row, col, inside

    def centre_of(self, cell: tuple[int, int]) -> np.ndarray:
        res = self.config.resolution_m
        return np.array([self.origin[0] + (cell[1] + 0.5) * res, self.origin[1] + (cell[0] + 0.5) * res])

    def _count(self, grid: np.ndarray, xy: np.ndarray) -> None:
        row, col, inside = self.cells_of(xy)
        flat = np.bincount(row[inside] * self.shape[1] + col[inside], minlength=grid.size)
        grid += flat.reshape(self.shape).astype(np.int32)

    def add_scan(self, scan: Scan) -> None:
        """Map one scan's obstacles, floor and heat (placed with the scan's pose estimate)."""
        c = self.config
        world = scan.world_points()  # (N, 3)
        horizontal = np.hypot(scan.points[:, 0], scan.points[:, 1])
        near = (horizontal < c.obstacle_max_range_m) & (horizontal > c.robot_radius_m + 0.05)
        z = world[:, 2]
        row, col, inside = self.cells_of(world[:, :2])
        by_wall = np.zeros(len(world), bool)
        by_wall[inside] = self.wall_distance[row[inside], col[inside]] < c.wall_ignore_m
        obstacle = near & (z > c.obstacle_min_height_m) & (z < c.obstacle_max_height_m) & ~by_wall
        floor = near & (np.abs(z) < 0.04)
        self._count(self.obstacle_hits, world[obstacle, :2])
        self._count(self.floor_hits, world[floor, :2])
        hot = np.nan_to_num(scan.temperature_c, nan=-np.inf) > c.heat_threshold_c
        if hot.any():
            hot_xy = self._onto_near_face(world[hot, :2], np.array([scan.pose.x, scan.pose.y]))
            self._count(self.hot_hits, hot_xy)
            row, col, inside = self.cells_of(hot_xy)
            np.maximum.at(self.hot_peak_c, (row[inside], col[inside]), scan.temperature_c[hot][inside])
        self._cache = None

    def cells_along(self, start_xy, end_xy, step_m: float = 0.05):
        """The cells of the straight line from ``start_xy`` to ``end_xy`` sampled every ~``step_m``
        (both ends included): rows, cols, inside (as :meth:`cells_of`) and each sample's
        distance from the start, m. What a sight line crosses."""
        start, end = np.asarray(start_xy, float), np.asarray(end_xy, float)
        samples = max(2, int(float(np.hypot(*(end - start))) / step_m))
        row, col, inside, along = self.sight_lines(start, end, samples)
        return row[0], col[0], inside[0], along[0]

    def sight_lines(self, starts_xy, end_xy, samples: int):
        """:meth:`cells_along` for many lines at once, each from one of ``starts_xy`` (N, 2) to
        ``end_xy`` in ``samples`` samples: rows, cols, inside and distances from the start, each
        (N, samples)."""
        starts, end = np.asarray(starts_xy, float).reshape(-1, 2), np.asarray(end_xy, float)
        steps = np.linspace(0.0, 1.0, samples)
        line = starts[:, None, :] + steps[None, :, None] * (end - starts)[:, None, :]
        row, col, inside = self.cells_of(line.reshape(-1, 2))
        along = steps[None, :] * np.hypot(*(end - starts).T)[:, None]
        return row.reshape(line.shape[:2]), col.reshape(line.shape[:2]), inside.reshape(line.shape[:2]), along

    def _onto_near_face(self, xy: np.ndarray, camera_xy: np.ndarray) -> np.ndarray:
        """(N, 2) ``xy`` with each point that falls inside a wall of the plan moved back along its
        ray to where the ray enters the wall: the camera sees a wall's near face, and a hot
        reading placed inside the wall (depth noise, registration, pose error) is that face.
        Left inside, its keep-out reached through the wall: a wall heated by a fire in the
        room beside a corridor closed the corridor, mapped 0.1 m into the wall (seed 159)."""
        row, col, inside = self.cells_of(xy)
        in_wall = np.zeros(len(xy), bool)
        in_wall[inside] = self.walls[row[inside], col[inside]]
        if not in_wall.any():
            return xy
        xy = xy.copy()
        points = xy[in_wall]
        towards = camera_xy[None, :] - points
        length = np.maximum(np.hypot(*towards.T), 1e-9)
        unit = towards / length[:, None]
        placed, moving = points.copy(), np.ones(len(points), bool)
        step = self.config.resolution_m / 2
        for t in np.arange(step, 0.4 + 1e-9, step):  # walls are 0.1-0.2 m thick
            q = points + unit * np.minimum(t, length)[:, None]
            r, c, ok = self.cells_of(q)
            still = np.zeros(len(q), bool)
            still[ok] = self.walls[r[ok], c[ok]]
            out = moving & ~still
            placed[out] = q[out]
            moving &= still
            if not moving.any():
                break
        xy[in_wall] = placed
        return xy

    @property
    def floor_seen(self) -> np.ndarray:
        """(rows, cols) bool cells where depth has seen the floor."""
        return self.floor_hits > 0

    def floor_coverage(self) -> dict[str, float]:
        """Room → fraction of its floor cells (less those under mapped furniture) seen as floor
        by depth; ``overall`` over all rooms but the corridor."""
        seen, obstacles = self.floor_seen, self.obstacles
        out, total, hit = {}, 0, 0
        for name, cells in self.room_cells.items():
            floor = cells & ~obstacles
            n, k = int(floor.sum()), int((floor & seen).sum())
            out[name] = round(k / n, 4) if n else 0.0
            if name != "corridor":
                total, hit = total + n, hit + k
        out["overall"] = round(hit / total, 4) if total else 0.0
        return out

    def mark_blocked(self, xy, radius_m: float) -> None:
        xs, ys = self.cell_centres()
        disc = np.hypot(xs[None, :] - xy[0], ys[:, None] - xy[1]) <= radius_m
        self.virtual |= disc
        self._cache = None

    # -------------------------------------------------------------- derived grids
    @property
    def obstacles(self) -> np.ndarray:
        """(rows, cols) bool mapped obstacle cells (not the plan's walls)."""
        c = self.config
        return (self.obstacle_hits >= c.obstacle_min_hits) & (
            self.obstacle_hits >= c.floor_clear_fraction * self.floor_hits
        )

    @property
    def hot(self) -> np.ndarray:
        """(rows, cols) bool cells of heat above ``heat_threshold_c`` (see ``heat_min_cells``)."""
        hot = self.hot_hits >= self.config.heat_min_points
        if not hot.any():
            return hot
        labels, n = ndimage.label(hot, structure=np.ones((3, 3), bool))
        sizes = np.bincount(labels.ravel(), minlength=n + 1)
        keep = sizes >= self.config.heat_min_cells
        keep[0] = False
        return keep[labels]

    def heat_sources(self) -> list[tuple[np.ndarray, float]]:
        """Each 8-connected patch of :attr:`hot` as (xy of its hottest cell, its peak °C).

        The walking scans map heat a capture may never see (a fire behind a wall heats the wall's
        near face): the report lists these too, so no heat the robot kept away from goes unreported.
        """
        hot = self.hot
        if not hot.any():
            return []
        labels, n = ndimage.label(hot, structure=np.ones((3, 3), bool))
        cells = ndimage.maximum_position(self.hot_peak_c, labels, np.arange(1, n + 1))
        return [(self.centre_of((int(r), int(c))), float(self.hot_peak_c[r, c])) for r, c in cells]

    def grids(self) -> dict:
        """``blocked_walls`` (plan only), ``blocked_map`` (+ obstacles), ``heat`` (keep-out),
        ``blocked`` (all), ``cost``; cached until the next scan."""
        if self._cache is not None:
            return self._cache
        c, res = self.config, self.config.resolution_m
        reach = c.robot_radius_m + c.clearance_margin_m
        wall_clear = ndimage.distance_transform_edt(~self.walls) * res
        solid = self.walls | self.obstacles | self.virtual
        clear = ndimage.distance_transform_edt(~solid) * res if solid.any() else wall_clear
        hot = self.hot
        # one cell more than the keep-out: a hot point may lie anywhere in its cell
        keepout = c.heat_keepout_m + res
        heat = (ndimage.distance_transform_edt(~hot) * res <= keepout) if hot.any() else np.zeros(self.shape, bool)
        blocked_walls = (wall_clear <= reach) | self.outside
        blocked_map = (clear <= reach) | self.outside
        blocked_squeeze = (clear <= c.squeeze_radius_m) | self.outside
        cost = 1.0 + c.proximity_cost * np.clip(1.0 - (clear - reach) / c.proximity_range_m, 0.0, 1.0)
        self._cache = {"blocked_walls": blocked_walls, "blocked_map": blocked_map, "heat": heat,
                       "blocked": blocked_map | heat, "blocked_squeeze": blocked_squeeze,
                       "squeeze": blocked_squeeze | heat,
                       "cost": cost}  # fmt: skip
        return self._cache


def _rect_box(rect) -> dict:
    x0, y0, x1, y1 = rect
    return {"center": ((x0 + x1) / 2, (y0 + y1) / 2), "half": ((x1 - x0) / 2, (y1 - y0) / 2), "yaw": 0.0}


# ---------------------------------------------------------------------- the navigator
class Navigator:
    """Viewpoints from the floor plan; walks the robot to them over a mapped grid.

    Attributes: ``occupancy`` (:class:`OccupancyMap`, for the report), ``path`` (the robot's
    recorded samples ``{t, true: [x, y], estimate: [x, y]}``), ``planned_path`` ((N, 2) of the
    last plan), ``timing`` (``planning`` wall s), ``room_status`` (room → ``searched`` or a reason).
    """

    def __init__(self, robot: Robot, floor_plan: dict, config: NavigationConfig | None = None,
                 events: EventLog | None = None):  # fmt: skip
        self.robot = robot
        self.floor_plan = floor_plan
        self.config = config or NavigationConfig()
        self.events = events if events is not None else robot.events
        self.occupancy = OccupancyMap(floor_plan, self.config)
        self.planned_path = np.zeros((0, 2))
        self.timing = {"planning": 0.0, "mapping": 0.0}
        self.room_status: dict[str, str] = {}
        self.looked_from_here: set[str] = set()
        """Rooms the robot looked at from where it stopped (:class:`GoResult` ``look_from_here``)."""
        self.looked_through_door: dict[str, list[float]] = {}
        """Rooms it could not enter and looked into through a doorway → where it stood (x, y)."""
        self.replans = 0
        self.stranded_at: list[np.ndarray] = []
        """Where the robot got stranded so far (estimated x, y), m."""
        self.freed_at: list[np.ndarray] = []
        """Where the robot was freed after stalled walks, since it last got away (x, y), m."""
        self.backed_off_at: list[np.ndarray] = []
        """Where walks stranded and re-learning failed, since a goal was last reached (x, y), m."""
        self.trapped: str | None = None
        """Why the robot can go nowhere any more (``trapped_after``, ``stranded_trapped_after``), or None."""
        self.last_plan_retraced = False
        """The last plan went back along the walked way through heat or obstacles mapped since."""
        self.escape_cells = np.zeros(self.occupancy.shape, bool)
        """Cells of the heat keep-out the last plan crosses to leave it (:meth:`_escape_through_heat`)."""
        self._walked: tuple[np.ndarray | None, int] = (None, -1)
        self._viewpoints: list[Viewpoint] | None = None
        robot.scan_listeners.append(self._on_scan)

    @property
    def path(self) -> list[dict]:
        return self.robot.path

    def _emit(self, kind: str, **fields) -> None:
        if self.events is not None:
            self.events.emit(kind, self.robot.sim_time, **fields)

    def _on_scan(self, scan: Scan) -> None:
        started = time.perf_counter()
        self.occupancy.add_scan(scan)
        self.timing["mapping"] += time.perf_counter() - started

    # -------------------------------------------------------------- viewpoints
    def viewpoints(self) -> list[Viewpoint]:
        """One viewpoint per room (two in deep rooms), inside its doorway looking in, ordered as
        a nearest-neighbour tour from the start. Only the plan is used."""
        if self._viewpoints is not None:
            return self._viewpoints
        c = self.config
        rooms = {r["name"]: r for r in self.floor_plan["rooms"]}
        found: list[Viewpoint] = []
        for name, room in rooms.items():
            if name == "corridor":
                continue
            doors = [d for d in self.floor_plan["doorways"] if name in d["rooms"]]
            if not doors:
                self.room_status[name] = "no doorway on the floor plan"
                continue
            # the corridor's door first: that is the way the robot comes in
            door = sorted(doors, key=lambda d: "corridor" not in d["rooms"])[0]
            x0, y0, x1, y1 = room["rect"]
            centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
            door_xy = np.asarray(door["center"], float)
            if door["axis"] == "x":  # the door is in a wall along x: step in along ±y
                inward = np.array([0.0, math.copysign(1.0, centre[1] - door_xy[1])])
                depth = (y1 - y0)
            else:
                inward = np.array([math.copysign(1.0, centre[0] - door_xy[0]), 0.0])
                depth = (x1 - x0)
            inset = min(c.viewpoint_inset_m, 0.4 * depth)
            yaw = math.atan2(inward[1], inward[0])
            spots = [door_xy + inward * inset]
            if depth > c.second_viewpoint_depth_m:
                spots.append(door_xy + inward * (0.55 * depth))
            for spot in spots:
                found.append(Viewpoint(float(spot[0]), float(spot[1]), yaw, name,
                                       tuple(c.viewpoint_pans), c.viewpoint_tilt))  # fmt: skip
        ordered, here = [], self.robot.pose().xy
        remaining = list(found)
        while remaining:
            k = int(np.argmin([np.hypot(v.x - here[0], v.y - here[1]) for v in remaining]))
            ordered.append(remaining.pop(k))
            here = np.array([ordered[-1].x, ordered[-1].y])
        # a coverage follow-up after each room's last viewpoint (used only if still needed)
        with_follow_ups = []
        for k, v in enumerate(ordered):
            with_follow_ups.append(v)
            if not any(w.room == v.room for w in ordered[k + 1 :]):
                x0, y0, x1, y1 = rooms[v.room]["rect"]
                with_follow_ups.append(Viewpoint((x0 + x1) / 2, (y0 + y1) / 2, v.yaw, v.room,
                                                 v.pans, v.tilt, follow_up=True))  # fmt: skip
        self._viewpoints = with_follow_ups
        return with_follow_ups

    # -------------------------------------------------------------- coverage
    def floor_coverage(self) -> dict[str, float]:
        """Room → fraction of its floor seen by depth so far, and ``overall`` (rooms only)."""
        return self.occupancy.floor_coverage()

    def follow_up_spot(self, room: str) -> tuple[np.ndarray, float] | None:
        """((x, y), yaw) of the free spot in ``room`` from which the most of its unseen floor
        lies within ``coverage_view_range_m``, facing their centroid; None if no free spot.
        Uses the plan's room rectangle and the map only."""
        c, occupancy = self.config, self.occupancy
        cells = occupancy.room_cells[room]
        unseen = cells & ~occupancy.floor_seen & ~occupancy.obstacles
        if not unseen.any():
            return None
        xs, ys = occupancy.cell_centres()
        rows, cols = np.nonzero(unseen)
        targets = np.stack([xs[cols], ys[rows]], axis=1)  # (U, 2)
        step = max(1, int(round(c.coverage_candidate_step_m / c.resolution_m)))
        free = cells & ~occupancy.grids()["blocked"]
        free_sub = np.zeros_like(free)
        free_sub[::step, ::step] = free[::step, ::step]
        rows, cols = np.nonzero(free_sub)
        if not len(rows):
            return None
        candidates = np.stack([xs[cols], ys[rows]], axis=1)  # (C, 2)
        distance = np.hypot(*(candidates[:, None, :] - targets[None, :, :]).transpose(2, 0, 1))  # (C, U)
        near, far = c.coverage_view_range_m
        seen = (distance >= near) & (distance <= far)
        k = int(np.argmax(seen.sum(axis=1)))
        centroid = targets[seen[k]].mean(axis=0) if seen[k].any() else targets.mean(axis=0)
        spot = candidates[k]
        return spot, float(math.atan2(centroid[1] - spot[1], centroid[0] - spot[0]))

    def look_back_yaw(self, room: str, pans) -> float | None:
        """The heading of the unseen floor of ``room`` outside the view of ``pans`` (rad, head
        pans from the body's heading), when there is at least ``look_back_min_area_m2`` of it
        within ``coverage_view_range_m`` of the robot; None otherwise. The map and the estimated
        pose only."""
        c, occupancy = self.config, self.occupancy
        cells = occupancy.room_cells.get(room)
        if cells is None:
            return None
        pose = self.robot.pose()
        dx, dy, ranged = self._unseen_floor(cells & ~occupancy.grids()["heat"], pose)
        if not len(dx):
            return None
        bearing = np.arctan2(dy, dx)
        relative = np.angle(np.exp(1j * (bearing[:, None] - pose.yaw - np.asarray(pans, float)[None, :])))
        outside = ranged & (np.abs(relative).min(axis=1) > c.look_back_view_half_rad)
        if outside.sum() * c.resolution_m**2 < c.look_back_min_area_m2:
            return None
        return float(np.angle(np.exp(1j * bearing[outside]).mean()))

    # -------------------------------------------------------------- planning
    def _nearest_free(self, blocked: np.ndarray, xy: np.ndarray, within_m: float):
        row, col, inside = self.occupancy.cells_of(xy)
        if not inside[0]:
            return None
        cell = (int(row[0]), int(col[0]))
        if not blocked[cell]:
            return cell
        r = int(math.ceil(within_m / self.config.resolution_m))
        r0, c0 = max(cell[0] - r, 0), max(cell[1] - r, 0)
        window = ~blocked[r0 : cell[0] + r + 1, c0 : cell[1] + r + 1]
        if not window.any():
            return None
        rr, cc = np.nonzero(window)
        d = np.hypot(rr + r0 - cell[0], cc + c0 - cell[1])
        k = int(np.argmin(d))
        if d[k] * self.config.resolution_m > within_m:
            return None
        return (int(rr[k] + r0), int(cc[k] + c0))

    def _escape_heat(self, grids: dict, xy: np.ndarray):
        """The nearest cell out of the heat keep-out that the robot can walk to without crossing
        a wall or a mapped obstacle, within the keep-out + 0.8 m; None if there is none. A fire
        that came into view late (behind furniture) can leave the robot deep in its keep-out,
        where every plan would otherwise fail and every room be reported unsearched."""
        row, col, inside = self.occupancy.cells_of(xy)
        if not inside[0]:
            return None
        passable = ~grids["blocked_map"]
        cell = (int(row[0]), int(col[0]))
        if not passable[cell]:
            cell = self._nearest_free(grids["blocked_map"], xy, 1.0)
            if cell is None:
                return None
        labels, _ = ndimage.label(passable)
        reach = labels == labels[cell]
        out = reach & ~grids["blocked"]
        r = int(math.ceil((self.config.heat_keepout_m + 0.8) / self.config.resolution_m))
        r0, c0 = max(cell[0] - r, 0), max(cell[1] - r, 0)
        rr, cc = np.nonzero(out[r0 : cell[0] + r + 1, c0 : cell[1] + r + 1])
        if not len(rr):
            return None
        k = int(np.argmin(np.hypot(rr + r0 - cell[0], cc + c0 - cell[1])))
        return (int(rr[k] + r0), int(cc[k] + c0))

    def _escape_through_heat(self, grids: dict, xy: np.ndarray, goal: tuple[int, int]):
        """Grid cells of a way out of the heat keep-out the robot stands in, to free floor from
        which the goal can be reached: the shortest walk (no wall, no mapped obstacle) to the
        nearest such cell within the keep-out + 0.8 m, then the ordinary plan on. None when
        there is none. The free cell nearest the robot may be a pocket of the keep-out with no
        way on (seed 148: it walked into a room, saw the fire, and its way back through the
        doorway lay in the keep-out, as did the start it came from); the cells it crosses are
        ``escape_cells``, which the abort check lets it walk."""
        blocked, passable = grids["blocked"], ~grids["blocked_map"]
        row, col, inside = self.occupancy.cells_of(xy[None, :])
        if not inside[0] or blocked[goal]:
            return None
        own = (int(row[0]), int(col[0]))
        if not grids["heat"][own]:
            return None  # standing out of the keep-out, it never crosses it
        if not passable[own]:
            own = self._nearest_free(grids["blocked_map"], xy, 1.0)
            if own is None:
                return None
        free_labels, _ = ndimage.label(~blocked)
        target = free_labels[goal]
        reach_labels, _ = ndimage.label(passable)
        r = int(math.ceil((self.config.heat_keepout_m + 0.8) / self.config.resolution_m))
        r0, c0 = max(own[0] - r, 0), max(own[1] - r, 0)
        window = (slice(r0, own[0] + r + 1), slice(c0, own[1] + r + 1))
        ok = (free_labels[window] == target) & (reach_labels[window] == reach_labels[own])
        rr, cc = np.nonzero(ok)
        if target == 0 or not len(rr):
            return None
        order = np.argsort(np.hypot(rr + r0 - own[0], cc + c0 - own[1]))
        for k in order[:5]:  # the nearest few: a wall between may make the nearest a long way round
            exit_cell = (int(rr[k] + r0), int(cc[k] + c0))
            hop = astar(grids["blocked_map"], grids["cost"], own, exit_cell)
            if hop is None or len(hop) > 2.5 * r:  # a detour, not a way out
                continue
            rest = astar(blocked, grids["cost"], exit_cell, goal)
            if rest is None:
                continue
            hop_rows, hop_cols = np.array(hop).T
            self.escape_cells[hop_rows, hop_cols] = True
            self.escape_cells = ndimage.binary_dilation(self.escape_cells, iterations=2)
            return [*hop, *rest[1:]]
        return None

    def plan(self, start_xy, goal_xy, layer: str = "blocked") -> np.ndarray | None:
        """(N, 2) world path from ``start_xy`` to (the free cell nearest) ``goal_xy`` on the
        grid ``layer`` (``blocked``, or ``blocked_map`` / ``blocked_walls`` to explain a failure)."""
        started = time.perf_counter()
        self.last_plan_retraced = False
        self.escape_cells = np.zeros(self.occupancy.shape, bool)
        try:
            grids = self.occupancy.grids()
            blocked = grids[layer]
            # the robot may stand in an inflated margin (or heat, on entering the keep-out as the
            # fire comes into view): leave by the nearest free cell
            start = self._nearest_free(blocked, np.asarray(start_xy), 1.0)
            if start is None and layer == "blocked":
                start = self._escape_heat(grids, np.asarray(start_xy))
            goal = self._nearest_free(blocked, np.asarray(goal_xy), self.config.goal_search_m)
            if start is None or goal is None:
                return None
            cells = astar(blocked, grids["cost"], start, goal)
            if cells is None and layer == "blocked":
                squeeze = grids["squeeze"]
                if not squeeze[start] and not squeeze[goal]:
                    cells = astar(squeeze, grids["cost"], start, goal)
            if cells is None and layer == "blocked":
                # heat mapped after the robot walked in can close the keep-out over its way
                # out (seed 30: every room left unsearched), and obstacles mapped from a new
                # angle can narrow it below the robot's clearance. The way it walked is no
                # nearer the heat than it already went, and it fitted: it may go back along it
                # (never through the plan's walls).
                cells = self._retrace(grids, start_xy, goal, self.walked_cells(), start)
                self.last_plan_retraced = cells is not None
            if cells is None and layer == "blocked":
                cells = self._escape_through_heat(grids, np.asarray(start_xy, float), goal)
            if cells is None and layer == "blocked":
                cells = self._retrace_a_cell_wider(grids, np.asarray(start_xy, float), goal)
            if cells is None:
                return None
            points = np.array([self.occupancy.centre_of(cell) for cell in cells])
            keep = np.unique(np.r_[np.arange(0, len(points), 3), len(points) - 1])  # 15 cm apart
            return np.vstack([np.asarray(start_xy, float)[None], points[keep]])
        finally:
            self.timing["planning"] += time.perf_counter() - started

    def _retrace(self, grids: dict, start_xy, goal: tuple[int, int], walked: np.ndarray, fallback):
        """Grid cells of a plan over ``walked`` cells and free ones (never through the plan's
        walls), or None. It starts where the robot stands, on its own way, rather than from the
        nearest cell out of the heat: that one may lie across heat it never walked (seed 148: it
        walked into a room, saw the fire, and every plan out failed from a cell beside it);
        ``fallback`` (a cell, or None: no plan) when that cell is not passable either."""
        retrace = grids["blocked_walls"] | (grids["blocked"] & ~walked)
        row, col, inside = self.occupancy.cells_of(np.asarray(start_xy, float)[None, :])
        own = (int(row[0]), int(col[0])) if inside[0] else fallback
        if own is None or retrace[own]:
            own = fallback
        if own is None or retrace[own] or retrace[goal]:
            return None
        return astar(retrace, grids["cost"], own, goal)

    def _retrace_a_cell_wider(self, grids: dict, xy: np.ndarray, goal: tuple[int, int]):
        """Grid cells of the way back along the path walked, allowed one cell off it, or None.

        The keep-out is drawn one cell beyond the heat (a hot point may lie anywhere in its
        cell), so where its edge runs a cell or two from the way walked, that way may meet free
        floor nowhere (seed 330, a building no session had tuned on: the robot walked from its
        start into a room, saw a fire beside the doorway, and the keep-out's edge passed 0.1 m
        from its start; every plan out failed and four rooms were reported unsearched). The
        cell is spared from the keep-out and from the clearance round mapped obstacles alike;
        the cells it crosses in either are ``escape_cells``, which the abort check lets it
        walk."""
        walked = ndimage.binary_dilation(self.walked_cells(), iterations=1)
        cells = self._retrace(grids, xy, goal, walked, None)
        if cells is None:
            return None
        rows, cols = np.array(cells).T
        crossed = grids["blocked"][rows, cols]
        self.escape_cells[rows[crossed], cols[crossed]] = True
        self.escape_cells = ndimage.binary_dilation(self.escape_cells, iterations=2)
        self.last_plan_retraced = True
        return cells

    def walked_cells(self) -> np.ndarray:
        """(rows, cols) bool: cells within ``walked_corridor_m`` of the path walked so far, by
        the robot's own estimate."""
        path = getattr(getattr(self, "robot", None), "path", None) or []
        occupancy, n = self.occupancy, len(path)
        cached = getattr(self, "_walked", (None, -1))
        if cached[1] == n:
            return cached[0]
        walked = np.zeros(occupancy.shape, bool)
        if n:
            row, col, inside = occupancy.cells_of(np.array([p["estimate"] for p in path], float))
            walked[row[inside], col[inside]] = True
            r = int(round(self.config.walked_corridor_m / self.config.resolution_m))
            if r > 0:
                walked = ndimage.binary_dilation(walked, iterations=r)
        self._walked = (walked, n)
        return walked

    def _why_unreachable(self, start_xy, goal_xy) -> str:
        if self.plan(start_xy, goal_xy, "blocked_map") is not None:
            return (f"the way is within {self.config.heat_keepout_m:g} m of heat above "
                    f"{self.config.heat_threshold_c:g} °C (fire)")  # fmt: skip
        if self.plan(start_xy, goal_xy, "blocked_walls") is not None:
            return "the way is blocked by obstacles mapped on the way (furniture or debris)"
        return "not reachable on the floor plan"

    def _path_blocked(self, robot: Robot) -> str | None:
        """The abort check after each scan: is the path ahead now blocked on the map?"""
        path = self.planned_path
        if len(path) < 2:
            return None
        here = robot.pose().xy
        ahead = np.hypot(*(path - here).T)
        k = int(np.argmin(ahead))
        along = np.r_[0.0, np.cumsum(np.hypot(*np.diff(path[k:], axis=0).T))]
        window = path[k:][(along > 0.3) & (along < self.config.blocked_check_m)]
        if not len(window):
            return None
        grids = self.occupancy.grids()
        row, col, inside = self.occupancy.cells_of(window)
        row, col = row[inside], col[inside]
        heat = grids["heat"][row, col]
        # a path may squeeze past obstacles (``squeeze_radius_m``): abort only when it cannot
        squeeze = grids["blocked_squeeze"][row, col]
        if heat.any() or (squeeze.any() and self.last_plan_retraced):
            walked = self.walked_cells()[row, col]  # only when needed: it grows with the path
            heat = heat & ~walked & ~self.escape_cells[row, col]
            if self.last_plan_retraced:  # going back the way it came, which it fitted through
                squeeze = squeeze & ~walked
        if heat.any():
            return "heat ahead"
        if squeeze.any():
            return "obstacle ahead"
        return None

    # -------------------------------------------------------------- walking
    def go_to(self, viewpoint: Viewpoint) -> GoResult:
        """Walk to ``viewpoint`` (or the nearest free spot to it) and face its heading."""
        c, robot = self.config, self.robot
        goal, yaw = np.array([viewpoint.x, viewpoint.y]), viewpoint.yaw
        if viewpoint.follow_up:
            coverage = self.floor_coverage().get(viewpoint.room, 0.0)
            if self.room_status.get(viewpoint.room) != "searched":
                return GoResult(False, f"{NOT_NEEDED}: the room's first viewpoint was not reached")
            if coverage >= c.coverage_target:
                return GoResult(False, f"{NOT_NEEDED}: floor coverage {coverage:.2f} >= {c.coverage_target:g}")
            spot = self.follow_up_spot(viewpoint.room)
            if spot is None:
                return GoResult(False, "no free spot left that sees the room's unseen floor")
            goal, yaw = spot
            self._emit("replan", room=viewpoint.room, reason="coverage follow-up", coverage=coverage,
                       spot=[round(float(goal[0]), 3), round(float(goal[1]), 3)], yaw=round(yaw, 4))  # fmt: skip
        if self.trapped:
            return self._fail(viewpoint, self.trapped)
        reason = "too many re-plans"
        started = robot.sim_time
        stalled_at = None
        for attempt in range(c.max_replans + 1):
            if robot.sim_time - started > c.max_go_to_s:
                reason = f"not reached in {c.max_go_to_s:g} s of walking (re-planned {attempt}x)"
                break
            here = robot.pose().xy
            path = self.plan(here, goal)
            if path is None:
                reason = self._why_unreachable(here, goal)
                self._emit("blocked", room=viewpoint.room, viewpoint=[viewpoint.x, viewpoint.y],
                           reason=reason)  # fmt: skip
                return self._fail(viewpoint, reason)
            self.planned_path = path
            if self.last_plan_retraced:
                self._emit("replan", room=viewpoint.room, reason="retracing its own way through "
                           "heat or obstacles mapped after it walked there",
                           pose=robot.pose().as_dict())  # fmt: skip
            if float(np.hypot(*(path[-1] - here))) <= c.reach_tolerance_m:
                break
            walk = robot.follow_path(path, stop_within_m=c.reach_tolerance_m * 0.75,
                                     max_time_s=c.max_walk_s, abort=self._path_blocked)  # fmt: skip
            if walk.reached:
                self.backed_off_at = []
                break
            if walk.reason == "stranded":
                reason = f"stranded ({robot.stranded_count}x) on the way"
            if walk.reason == "stranded" and walk.recovered_by == "backed off" and walk.stuck_at is not None:
                spot = np.asarray(walk.stuck_at, float)
                if self.backed_off_at and np.hypot(*(spot - self.backed_off_at[0])) >= c.stranded_trap_radius_m:
                    self.backed_off_at = []  # it got away from there since
                self.backed_off_at.append(spot)
                if len(self.backed_off_at) >= c.stranded_trapped_after:
                    self.trapped = (f"the robot is trapped near ({spot[0]:.2f}, {spot[1]:.2f}): stranded "
                                    f"{len(self.backed_off_at)} times there, re-learning failed each time")
                    self._emit("trapped", pose=robot.pose().as_dict(), reason=self.trapped)
                    return self._fail(viewpoint, self.trapped)
            again = False
            if walk.reason == "stranded" and walk.stuck_at is not None:
                spot = np.asarray(walk.stuck_at, float)
                again = any(np.hypot(*(spot - earlier)) < c.stuck_repeat_m for earlier in self.stranded_at)
                self.stranded_at.append(spot)
            stuck = walk.reason == "no progress" or (
                walk.reason == "stranded" and (walk.recovered_by != "re-learned" or again))
            stall = (np.asarray(walk.stuck_at, float)
                     if walk.reason == "no progress" and walk.stuck_at is not None else None)  # fmt: skip
            stalled_again = (stall is not None and stalled_at is not None
                             and np.hypot(*(stall - stalled_at)) < c.stuck_repeat_m)  # fmt: skip
            stalled_at = stall
            if stuck and walk.stuck_at is not None:
                # an obstacle the depth camera missed (low, dark or thin): block it and go round
                # (its own name: ``yaw`` is the heading to face at the goal)
                facing = robot.pose().yaw if walk.stuck_heading is None else walk.stuck_heading
                ahead = np.asarray(walk.stuck_at) + 0.3 * np.array([math.cos(facing), math.sin(facing)])
                self.occupancy.mark_blocked(ahead, c.stuck_obstacle_radius_m)
            self.replans += 1
            self._emit("replan", room=viewpoint.room, reason=walk.reason, attempt=attempt + 1,
                       pose=robot.pose().as_dict())  # fmt: skip
            if stalled_again:
                # two walks in a row stalled on one spot: wedged where it cannot turn, and each
                # re-plan turns it into the same corner (dense seed 1: 2400 s in a pocket between
                # a sofa and two walls, never stranded by the stuck monitor, which turning resets)
                if self.freed_at and np.hypot(*(stall - self.freed_at[0])) >= c.stuck_repeat_m:
                    self.freed_at = []  # it got away from there since
                self.freed_at.append(stall)
                if len(self.freed_at) > c.trapped_after:
                    self.trapped = (f"the robot is trapped at ({stall[0]:.2f}, {stall[1]:.2f}): freed "
                                    f"{c.trapped_after} times there, it stalls there again")
                    self._emit("trapped", pose=robot.pose().as_dict(), reason=self.trapped)
                    return self._fail(viewpoint, self.trapped)
                robot.free_itself(cause="no progress twice at one spot")
                self.stranded_at.append(stall)
                stalled_at = None
        else:
            return self._fail(viewpoint, reason)
        if reason.startswith("not reached in"):
            return self._fail(viewpoint, reason)
        robot.turn_to(yaw)
        if viewpoint.through_door:
            self.looked_through_door[viewpoint.room] = [round(float(goal[0]), 3), round(float(goal[1]), 3)]
        else:
            self.room_status[viewpoint.room] = "searched"
        return GoResult(True, None)

    def _fail(self, viewpoint: Viewpoint, reason: str) -> GoResult:
        if viewpoint.follow_up or viewpoint.through_door:
            return GoResult(False, reason)
        yaw = self._stopped_in_room(viewpoint)
        if yaw is not None:
            self.looked_from_here.add(viewpoint.room)
            self._emit("look_from_here", room=viewpoint.room, reason=reason, yaw=round(yaw, 4),
                       pose=self.robot.pose().as_dict())  # fmt: skip
            self.robot.turn_to(yaw)
            self.room_status[viewpoint.room] = "searched"
            return GoResult(False, reason, look_from_here=True)
        if self.room_status.get(viewpoint.room) != "searched":
            self.room_status[viewpoint.room] = reason
            of_room = [v for v in self.viewpoints() if v.room == viewpoint.room and not v.follow_up]
            if not of_room or of_room[-1] == viewpoint:  # the room's last chance has gone
                self._emit("unsearched", room=viewpoint.room, reason=reason)
        return GoResult(False, reason)

    def _stopped_in_room(self, viewpoint: Viewpoint) -> float | None:
        """The heading to look along from where the robot stopped, when it stopped inside the
        room of a viewpoint it could not reach and has not looked from inside that room yet:
        towards the room's unseen floor within view range (else towards the viewpoint). None
        otherwise. A room whose viewpoints lie beyond debris it already stands in is seen from
        its edge, not reported unsearched (seed 91: stranded in a room, no look taken)."""
        if viewpoint.room in self.looked_from_here:
            return None
        occupancy = self.occupancy
        cells = occupancy.room_cells.get(viewpoint.room)
        pose = self.robot.pose()
        row, col, inside = occupancy.cells_of(np.array([[pose.x, pose.y]]))
        if cells is None or not inside[0] or not cells[row[0], col[0]]:
            return None
        dx, dy, ranged = self._unseen_floor(cells, pose)
        if ranged.any():
            return float(math.atan2(dy[ranged].mean(), dx[ranged].mean()))
        return float(math.atan2(viewpoint.y - pose.y, viewpoint.x - pose.x))

    def doorway_viewpoint(self, room: str) -> Viewpoint | None:
        """Where to look into ``room`` from outside, when it cannot be entered (its way lies in a
        fire's keep-out, or behind debris): a spot outside one of its doorways, at the nearest of
        ``door_look_distances_m`` from the doorway's centre, that is free on the map, reachable
        from where the robot stands, and sees through the gap with no wall of the plan on the
        line; facing into the room. None when there is no such spot (a fire in the doorway
        itself keeps every one within its keep-out). The plan and the map only."""
        c, occupancy = self.config, self.occupancy
        rooms = {r["name"]: r for r in self.floor_plan["rooms"]}
        if room not in rooms:
            return None
        x0, y0, x1, y1 = rooms[room]["rect"]
        centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        blocked, walls = occupancy.grids()["blocked"], occupancy.walls
        here = self.robot.pose().xy
        candidates = []  # (distance, door index, spot, door centre, inward)
        for k, door in enumerate(d for d in self.floor_plan["doorways"] if room in d["rooms"]):
            door_xy = np.asarray(door["center"], float)
            axis = 1 if door["axis"] == "x" else 0  # the door's normal runs along y for an x-axis door
            inward = np.zeros(2)
            inward[axis] = math.copysign(1.0, centre[axis] - door_xy[axis])
            aside = np.array([inward[1], -inward[0]])
            for distance in c.door_look_distances_m:
                for offset in (0.0, -c.door_look_offset_m, c.door_look_offset_m):
                    candidates.append((distance + abs(offset) / 10, k,
                                       door_xy - inward * distance + aside * offset, door_xy, inward))  # fmt: skip
        for _, _, spot, door_xy, inward in sorted(candidates, key=lambda item: (item[0], item[1])):
            row, col, inside = occupancy.cells_of(spot[None, :])
            if not inside[0] or blocked[row[0], col[0]]:
                continue
            # the sight line through the gap's centre and half a metre into the room, with no
            # mapped obstacle before the gap (what lies beyond it is what closed the room)
            end = door_xy + 0.5 * inward
            lr, lc, lin, along = occupancy.cells_along(spot, end)
            if not lin.all() or walls[lr, lc].any():
                continue
            before = along < along[-1] - 0.5 - 0.1
            if occupancy.obstacles[lr[before], lc[before]].any():
                continue
            path = self.plan(here, spot)
            if path is None or float(np.hypot(*(path[-1] - spot))) > c.reach_tolerance_m:
                continue
            yaw = math.atan2(*(door_xy - spot)[::-1])
            return Viewpoint(float(spot[0]), float(spot[1]), yaw, room, (0.0,), c.viewpoint_tilt,
                             through_door=True)  # fmt: skip
        return None

    def _unseen_floor(self, cells: np.ndarray, pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The map's unseen, unobstructed floor among ``cells`` (a room's, bool grid): each
        cell's offset (dx, dy) from ``pose``, m, and whether it lies within
        ``coverage_view_range_m`` of it."""
        occupancy = self.occupancy
        xs, ys = occupancy.cell_centres()
        rows, cols = np.nonzero(cells & ~occupancy.floor_seen & ~occupancy.obstacles)
        dx, dy = xs[cols] - pose.x, ys[rows] - pose.y
        distance = np.hypot(dx, dy)
        near, far = self.config.coverage_view_range_m
        return dx, dy, (distance >= near) & (distance <= far)

    def unsearched(self) -> list[dict]:
        """Rooms not searched, each ``{room, reason}`` (never visited: ``not attempted``)."""
        rooms = [r["name"] for r in self.floor_plan["rooms"] if r["name"] != "corridor"]
        out = []
        for name in rooms:
            status = self.room_status.get(name, "not attempted")
            if status != "searched":
                entry = {"room": name, "reason": status}
                if name in self.looked_through_door:
                    entry["looked_in_from"] = self.looked_through_door[name]  # through a doorway
                out.append(entry)
        return out

    def pose_error_summary(self) -> dict:
        errors = np.asarray(self.robot.pose_errors, float)
        if not errors.size:
            return {"mean": None, "max": None, "n": 0}
        return {"mean": float(errors.mean()), "max": float(errors.max()), "n": int(errors.size)}

    def path_length_m(self) -> float:
        true = np.array([p["true"] for p in self.robot.path]) if self.robot.path else np.zeros((0, 2))
        return float(np.hypot(*np.diff(true, axis=0).T).sum()) if len(true) > 1 else 0.0

