"""The robot's own pose: leg odometry + gyro, corrected by matching depth against the known walls.

Between depth scans the pose is *predicted* from the gait's planned body advance (the stance
feet push the body forward by the commanded speed) and the IMU's gyro (yaw rate integrated at
the physics rate), and its covariance grows with the distance walked and the angle turned.

A depth scan *corrects* it (:func:`match_scan`): the depth pixels are back-projected into the
robot's level frame, those at wall height kept as 2-D points, and every pose on a grid around
the prediction is scored against the floor plan's walls with the likelihood-field model
(Thrun, Burgard & Fox, *Probabilistic Robotics*, §6.4: each point's distance to the nearest wall,
a Gaussian hit term plus a uniform term for furniture and clutter that are not on the plan).
Two refinements of that model are options, off by default: a point whose surface runs across
the nearest wall's face (a shelf's side standing out from a wall) scores the uniform term alone
(``normal_check``), and a hit σ grows with the range as the depth camera's noise does
(``depth_noise_per_m2``).
Prior × likelihood over the grid is a histogram filter's measurement update; its mean and
covariance replace the estimate. Where the walls leave a direction unconstrained (a long
corridor seen end-on along its axis), the posterior stays wide along it and the prediction
keeps its weight there, so scan matching never drags the pose along a featureless wall.

Frames: *level* is the torso's frame with roll and pitch removed (x forward on the floor, y left,
z up from the floor), which is what the IMU's gravity direction and the leg kinematics give
without any world position.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class LocalisationConfig:
    """Odometry noise, which depth points match walls, and the scan matcher's grids."""

    wall_map_resolution_m: float = 0.025
    """Cell of the walls' distance transform, m (half the depth noise at 3 m)."""
    scan_min_height_m: float = 0.3
    """Depth points below this height are floor, debris or low furniture: not matched, m."""
    scan_max_height_m: float = 1.9
    """Above this are lintels over doorways (2.0–2.5 m), not on the plan, m."""
    scan_max_range_m: float = 6.0
    """Farther points are too noisy (D435 σ_z ∝ z²: 0.17 m at 6 m), m."""
    scan_min_range_m: float = 0.3
    scan_max_points: int = 400
    """Points kept per scan (an even subsample): enough to score, cheap to grid-search."""
    min_scan_points: int = 25
    """Fewer wall-height points than this: no correction."""
    hit_sigma_m: float = 0.06
    """Std of a near wall point's distance to the plan's wall (wall-map cell, plaster, pose
    within a scan), m."""
    depth_noise_per_m2: float = 0.0
    """Grow a point's hit σ with its range as the depth camera's error does, σ_z = k z² (the
    D435 model of ``sim.cameras``: k = 0.00475 = 0.08 px / (337 px × 0.05 m)), added to
    ``hit_sigma_m`` in quadrature (0.06 m at 1 m, 0.13 m at 5 m). Off (0) by default: replayed
    over the scans of no-smoke and light seeds 0-9, it raised the pose error's mean (0.024 →
    0.029 m, 0.025 → 0.029 m) and helped no maximum; the far walls' extra pull is not what
    turns the estimate (see ``normal_check``)."""
    normal_check: bool = False
    """At each pose, score a point as clutter (the uniform term) where the surface it lies on
    runs across the nearest wall rather than along it: the direction of the scan's points
    within ``normal_radius_m`` against the direction to the wall's face (normal compatibility,
    as ICP variants match). Furniture standing out from a wall shows a side face at right
    angles to it, and a Gaussian on the distance alone pulls that face onto the wall: on light
    seed 244 a shelf's side, 43 points 0.1-0.4 m from the west wall, scored best with the
    heading 0.05 rad off the truth, and the estimate ran 0.59 m off (0.19 m with the check,
    replayed). **Off by default**: it breaks a stall in a corridor. Pushing against a bar too
    low for the depth scan, with the stuck monitor silenced, the estimate slid 0.72 m along
    the corridor (0.25 m without), and the walk's position watch ended it at 52 s, not 25 s
    (``test_navigation.py::test_a_walk_that_stops_moving_ends_even_when_the_stuck_monitor_stays_silent``
    fails with it on). Measured on: no smoke 0-9, 9 of 10 exact (8), 0 false reports (1), pose
    error max 0.165 m (0.417); light 0-9, 9 of 10 and 0 false as without, but the pose error's
    max 0.329 m (0.198) and mean 0.038 m (0.023); light 250-259 pose max 0.182 m."""
    normal_radius_m: float = 0.2
    """Neighbourhood of a point whose spread gives the surface's direction, m."""
    normal_min_neighbours: int = 5
    normal_max_flatness: float = 0.15
    """A neighbourhood whose smaller spread (eigenvalue) exceeds this fraction of the larger has
    no direction (a corner, or far points' depth noise): such a point is scored by distance alone."""
    normal_max_angle_deg: float = 45.0
    """A point's surface and the nearest wall's face differing by more than this are incompatible."""
    random_fraction: float = 0.3
    """Weight of the uniform term: points on furniture, people and clutter not on the plan."""
    max_distance_m: float = 0.5
    """Distances beyond this count as this (the likelihood field's cap), m."""
    points_per_independent: float = 8.0
    """Neighbouring depth points' errors are correlated (same surface, same pose); the
    log-likelihood is divided by this so the posterior is not over-confident."""
    independent_patch_m: float = 0.1
    """…and a near-only scan (``near_horizon_m``) counts at most one independent measurement
    per patch of this size that its points occupy. 400 points off one shelf face (all dense
    smoke leaves in view, 1.1–1.2 m away) are one surface, not 50 measurements: so weighted
    they outvoted a 12 σ prior (seed 9)."""
    search_xy_m: float = 0.3
    """Half-width of the coarse position grid around the prediction, m (grown to 3σ up to 0.6)."""
    search_yaw_rad: float = 0.12
    """Half-width of the coarse yaw grid, rad (grown to 3σ up to 0.3)."""
    coarse_steps: int = 11
    """Grid points per axis on the coarse grid (odd: the prediction is on it)."""
    fine_steps: int = 9
    """Grid points per axis on the fine grid around the coarse grid's best cell."""
    odometry_along_fraction: float = 0.25
    """Std of the planned advance's error per metre walked, fraction. Large on purpose: the
    planned advance goes on when a leg catches a door jamb and the body stalls, and the walls
    must then win over the prediction within a scan or two (the tripod's ordinary error is ~5 %)."""
    odometry_across_fraction: float = 0.1
    """Std of the sideways drift per metre walked, fraction."""
    gyro_yaw_fraction: float = 0.02
    """Std of the integrated gyro's yaw error per radian turned (scale error), fraction."""
    gyro_drift_rad_per_s: float = 0.002
    """Gyro bias-drift std growth, rad per √s (MEMS IMUs: ~0.1°/√s)."""
    max_correction_sigma: float = 5.0
    """While the robot stands still (its odometry moved it less than ``still_advance_m`` since
    the last scan), a near-only scan whose posterior lies more than this many prior standard
    deviations (Mahalanobis, over x, y, yaw) from the prediction is refused: it has matched
    something not on the plan to a wall. Furniture against a wall is the case: a shelf's face
    0.25 m in front of the wall it stands against, seen alone (dense smoke hides everything past
    1.2 m), pulled a robot panning its head on the spot 0.25 m (12 σ) onto the wall. Never
    while walking: feet that slip make the odometry run on while the body stalls, and the walls
    must then win."""
    still_advance_m: float = 0.01
    """Odometry advance since the last scan below which the robot stands still, m."""
    near_horizon_m: float = 1.5
    """A scan whose depth reaches less than this far is *near-only* (dense smoke loses the depth
    beyond about 1.2 m; in light smoke 4 % of seed 0's scans, facing furniture or a wall closely):
    only then are its points matched to the walls within reach (``horizon_slack_m``), counted per
    patch (``independent_patch_m``), and a jump while standing still refused
    (``max_correction_sigma``). Scans that see the room are matched as before: on light-smoke
    seeds 0–9 those three rules applied to every scan raised the pose error's max from 0.20 to
    0.31 m, and at 2.5 m (12 % of the scans) they still moved seed 0's side-lying survivor's
    report 0.4 m (to 0.54 m from it), m."""
    horizon_slack_m: float = 0.1
    """Where the depth reaches less far than ``scan_max_range_m`` (dense smoke loses it beyond
    about 1.2 m), points are matched only against walls within the farthest depth point's range
    plus this slack (and 2 σ of the prior): a wall beyond the depth's reach cannot have returned
    them. What dense smoke leaves in view is mostly furniture standing in front of walls, which
    otherwise pulls the pose onto the wall behind it."""
    near_only_corrects_yaw: bool = False
    """Whether a near-only scan (``near_horizon_m``) may turn the estimate. Off: it corrects the
    position only, and the heading stays the gyro's. What dense smoke leaves in view is one
    surface 0.5-1.2 m off, often furniture, not a wall, and turning the estimate to lay it along
    a wall is as often wrong as right: over dense seeds 0-9, the 407 matched scans that moved the
    heading error by more than 0.02 rad made it smaller 238 times and larger 259 times (10.6 and
    12.5 rad in all), while the gyro alone changed it by 1.2 rad over 2,380 scans. On seed 3 such
    turns, then the slide along a wall that a wrong heading brings, took the estimate 4.9 m off
    (mean 2.2 m); with the gyro's heading, 0.17 m (mean 0.08 m). True: the old matcher."""
    initial_std_xy_m: float = 0.03
    """How well the start pose is known, m (the firefighters put the robot down there)."""
    initial_std_yaw_rad: float = 0.02
    correct_with_scans: bool = True
    """False: odometry and gyro alone (for comparison)."""
    match_wall_faces: bool = True
    """Score a depth point by its distance to the nearest wall *face*, inside a wall as outside
    it. With 0 everywhere inside a wall, the field is flat across the wall's 0.12 m: a scan that
    sees one wall alone let the estimate slide into it, a few mm a scan. Standing 0.5-0.9 m from one
    wall for 27 s while re-learning its gait (seed 1), the estimate crept 0.25 m off (the pose
    error's maximum, 0.44 m). False: the old field (for comparison)."""
    vertical_surfaces_only: bool = False
    """Match only depth points on vertical surfaces (:func:`vertical_surface_mask`): furniture
    tops in front of a wall would drag the pose by their distance to it. Off by default: on
    seed 0 it left too few points and raised the error (mean 0.076 → 0.21 m, with the slip check)."""
    slip_check: bool = False
    """Before matching the walls, check the odometry's advance since the previous scan against
    that scan (:func:`scan_to_scan_advance`): stance feet that slide (a foot caught on
    debris, the body pushing against a jamb) look like walking to the leg kinematics, but the
    depth scene does not move. Off by default: on seed 0 it did not lower the error (the leg
    odometry's advance was within 2 cm of the scene's during the stall)."""
    slip_check_when_stranded: bool = True
    """Run the slip check while the robot is stranded (re-learning its gait, then backing off),
    whatever ``slip_check`` says: its feet are known to slip then. Seed 7, stuck on a table's leg
    for 25 s of re-learning: the leg odometry ran the estimate 0.9 m into the wall beside it,
    the body having moved 0.35 m; with the check, 0.31 m."""
    slip_min_advance_m: float = 0.03
    """Below this odometry advance since the previous scan the check is skipped, m."""
    slip_grid_m: float = 0.02
    """Cell of the scan-to-scan displacement search, m."""
    slip_search_margin_m: float = 0.06
    """The search reaches this far beyond the odometry's advance, m."""
    slip_prior_fraction: float = 0.5
    slip_prior_floor_m: float = 0.03
    """Std of the weak prior on the odometry's advance: fraction of its length plus floor, m."""
    slip_min_gain: float = 2.0
    """The scene's displacement replaces the odometry's only when its score beats the
    odometry's by this much (log-likelihood units)."""
    slip_max_range_m: float = 4.0
    """Scan-to-scan matching uses points this close (noise grows as z²), m."""
    slip_shortens_only: bool = True
    """The slip check looks for the scene's displacement only along the odometry's advance, from
    none of it to all of it: feet that slip carry the body less far than the legs say, never
    farther or aside. A search over the whole square (False) let a near-only scan of one face
    (an obstacle 0.8 m ahead, nothing else in view) slide along that face: on seed 1, stranded
    against it, each check moved the estimate up to twice the legs' advance and ran it 0.45 m
    off, with the scan matching's spread at 2 cm."""

    def near_only(self, horizon_m: float | None) -> bool:
        """Whether a scan whose depth reached ``horizon_m`` (None: unknown) is near-only."""
        return horizon_m is not None and horizon_m < self.near_horizon_m

    def __post_init__(self) -> None:
        for name in ("wall_map_resolution_m", "hit_sigma_m", "max_distance_m", "search_xy_m",
                     "search_yaw_rad", "points_per_independent", "independent_patch_m"):  # fmt: skip
            if not getattr(self, name) > 0:
                raise ValueError(f"LocalisationConfig.{name} must be > 0, got {getattr(self, name)}")
        if not 0.0 <= self.random_fraction < 1.0:
            raise ValueError(f"random_fraction must be in [0, 1), got {self.random_fraction}")
        if not self.depth_noise_per_m2 >= 0:
            raise ValueError(f"depth_noise_per_m2 must be >= 0, got {self.depth_noise_per_m2}")
        if not self.max_correction_sigma > 0:
            raise ValueError(f"max_correction_sigma must be > 0, got {self.max_correction_sigma}")
        if self.coarse_steps < 3 or self.fine_steps < 3:
            raise ValueError("coarse_steps and fine_steps must be >= 3")
        if not 0 <= self.scan_min_height_m < self.scan_max_height_m:
            raise ValueError("need 0 <= scan_min_height_m < scan_max_height_m")


def wrap_angle(angle):
    """Angle(s) in (−π, π]."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


# ---------------------------------------------------------------------- the walls' map
NO_FACE = 255
"""The face-angle code of a cell with no wall face in its direction (and off the map)."""


@dataclass(frozen=True)
class WallMap:
    """Distance (m) from every cell to the nearest wall of the floor plan (a likelihood field)."""

    distance: np.ndarray
    """(rows, cols) float32 m; rows along +y (``grid[row, col]`` convention of sim.building)."""
    origin: tuple[float, float]
    resolution: float
    solid: np.ndarray | None = field(default=None, compare=False, repr=False)
    """(rows, cols) bool wall cells when ``distance`` is to the walls' faces from inside them
    too (:func:`wall_map` with ``faces=True``); None: ``distance`` is 0 inside a wall."""
    _fields: dict = field(default_factory=dict, compare=False, repr=False)
    """Per-cell tables, computed once (``log_likelihood_table``, ``face_angle_codes``)."""

    def face_angle_codes(self) -> np.ndarray:
        """(rows · cols + 1,) uint8: the direction from each cell to the nearest wall face (from
        inside a wall, to its nearest face) in whole degrees modulo 180, flattened;
        ``NO_FACE`` where undefined and in the last, off-map entry. Computed once."""
        codes = self._fields.get("face_angles")
        if codes is None:
            solid = self.distance == 0 if self.solid is None else self.solid
            rows, cols = np.indices(solid.shape)
            out_rc = ndimage.distance_transform_edt(~solid, return_distances=False, return_indices=True)
            in_rc = ndimage.distance_transform_edt(solid, return_distances=False, return_indices=True)
            target = np.where(solid[None], in_rc, out_rc)
            dy, dx = target[0] - rows, target[1] - cols
            degrees = np.rint(np.degrees(np.arctan2(dy, dx))).astype(np.int64) % 180
            codes = np.where((dx == 0) & (dy == 0), NO_FACE, degrees).astype(np.uint8).ravel()
            codes = np.append(codes, np.uint8(NO_FACE))
            self._fields["face_angles"] = codes
        return codes

    def lookup(self, xy: np.ndarray) -> np.ndarray:
        """Distance (...,) at world points (..., 2); points off the map get the map's maximum."""
        row, col, inside = self._cells(xy[..., 0], xy[..., 1])
        out = np.full(xy.shape[:-1], float(self.distance.max()), np.float32)
        out[inside] = self.distance[row[inside], col[inside]]
        return out

    def _cells(self, x: np.ndarray, y: np.ndarray):
        """Row, column (int32) and on-the-map mask of world points x, y (...,)."""
        col = np.floor((x - self.origin[0]) / self.resolution).astype(np.int32)
        row = np.floor((y - self.origin[1]) / self.resolution).astype(np.int32)
        rows, cols = self.distance.shape
        return row, col, (row >= 0) & (row < rows) & (col >= 0) & (col < cols)

    def cell_index(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """(...,) int index of world points x, y (...,) into the flattened per-cell tables
        (:meth:`log_likelihood_table`, :meth:`face_angle_codes`); off the map, the last entry."""
        row, col, inside = self._cells(x, y)
        rows, cols = self.distance.shape
        return np.where(inside, row * cols + col, rows * cols)

    def log_likelihood_table(self, config, sigma: float | None = None) -> np.ndarray:
        """(rows · cols + 1,) float32: the scan model's per-point log-likelihood of each cell
        (hit std ``sigma``; None: ``hit_sigma_m``), flattened, the off-map value (the largest
        distance) last. Computed once per σ."""
        sigma = config.hit_sigma_m if sigma is None else sigma
        key = (sigma, config.random_fraction, config.max_distance_m)
        table = self._fields.get(key)
        if table is None:
            d = np.append(self.distance.ravel(), np.float32(self.distance.max()))
            table = _point_log_likelihood(np.minimum(d, config.max_distance_m), config, sigma)
            self._fields[key] = table
        return table

    def near(self, centre: np.ndarray, radius: float, reach: float) -> WallMap | None:
        """The field of only the walls within ``radius`` m of ``centre`` (x, y), over a window
        ``reach`` m beyond them; None when no wall is that close."""
        res = self.resolution
        half = radius + reach
        c0, r0 = np.floor((np.asarray(centre[:2]) - half - self.origin) / res).astype(int)
        n = int(np.ceil(2 * half / res)) + 1
        rows, cols = self.distance.shape
        c0, r0 = max(c0, 0), max(r0, 0)
        window = self.distance[r0:min(r0 + n, rows), c0:min(c0 + n, cols)]
        origin = (self.origin[0] + c0 * res, self.origin[1] + r0 * res)
        xs = origin[0] + (np.arange(window.shape[1]) + 0.5) * res - centre[0]
        ys = origin[1] + (np.arange(window.shape[0]) + 0.5) * res - centre[1]
        solid = (window == 0) if self.solid is None else self.solid[r0:min(r0 + n, rows), c0:min(c0 + n, cols)]
        walls = solid & (np.hypot(xs[None, :], ys[:, None]) <= radius)
        if not walls.any():
            return None
        if self.solid is None:
            return WallMap((ndimage.distance_transform_edt(~walls) * res).astype(np.float32), origin, res)
        return WallMap(_face_distance(walls, res), origin, res, solid=walls)


def rasterise_boxes(boxes, origin, resolution: float, shape: tuple[int, int], grow: float = 0.0):
    """(rows, cols) bool: cells whose centre lies within ``grow`` m of any box footprint.

    ``boxes`` are dicts (or objects) with ``center`` (x, y), ``half`` (hx, hy) and ``yaw``, as in
    the floor plan's ``walls``.
    """
    rows, cols = shape
    xs = origin[0] + (np.arange(cols) + 0.5) * resolution
    ys = origin[1] + (np.arange(rows) + 0.5) * resolution
    grid = np.zeros(shape, bool)
    for box in boxes:
        get = box.get if isinstance(box, dict) else lambda k, b=box: getattr(b, k)
        (cx, cy), (hx, hy), yaw = get("center"), get("half"), float(get("yaw") or 0.0)
        reach = math.hypot(hx, hy) + grow
        c0, c1 = np.searchsorted(xs, [cx - reach, cx + reach])
        r0, r1 = np.searchsorted(ys, [cy - reach, cy + reach])
        if c0 >= c1 or r0 >= r1:
            continue
        dx = xs[c0:c1][None, :] - cx  # (1, w)
        dy = ys[r0:r1][:, None] - cy  # (h, 1)
        cos, sin = math.cos(yaw), math.sin(yaw)
        beyond_x = np.abs(cos * dx + sin * dy) - hx  # (h, w)
        beyond_y = np.abs(-sin * dx + cos * dy) - hy
        distance = np.hypot(np.maximum(beyond_x, 0.0), np.maximum(beyond_y, 0.0))
        grid[r0:r1, c0:c1] |= distance <= grow
    return grid


def plan_grid_frame(floor_plan: dict, resolution: float, margin: float = 0.5):
    """(origin, shape) of a grid over the plan's extent plus ``margin`` m, like sim.building's."""
    x0, y0, x1, y1 = floor_plan["extent"]
    origin = (x0 - margin, y0 - margin)
    cols = int(np.ceil((x1 - x0 + 2 * margin) / resolution))
    rows = int(np.ceil((y1 - y0 + 2 * margin) / resolution))
    return origin, (rows, cols)


def _face_distance(solid: np.ndarray, resolution: float) -> np.ndarray:
    """(rows, cols) float32 distance to the nearest face of the ``solid`` cells, from outside
    and from inside them alike, m."""
    outside = ndimage.distance_transform_edt(~solid)
    inside = ndimage.distance_transform_edt(solid)
    return (np.where(solid, inside, outside) * resolution).astype(np.float32)


def wall_map(floor_plan: dict, resolution: float = 0.025, faces: bool = False) -> WallMap:
    """The likelihood field of the plan's walls (only what firefighters know: walls, doorways).

    ``faces``: the distance is to the walls' faces, from inside a wall as from outside it (the
    scan matcher's field: depth returns from a wall's face, never from inside it); otherwise
    it is 0 inside a wall."""
    origin, shape = plan_grid_frame(floor_plan, resolution)
    walls = rasterise_boxes(floor_plan["walls"], origin, resolution, shape)
    if faces:
        return WallMap(_face_distance(walls, resolution), origin, resolution, solid=walls)
    distance = ndimage.distance_transform_edt(~walls) * resolution
    return WallMap(distance.astype(np.float32), origin, resolution)


# ---------------------------------------------------------------------- depth → level points
def level_points(
    depth: np.ndarray,
    rays: np.ndarray,
    camera_rotation: np.ndarray,
    camera_position: np.ndarray,
    stride: int = 1,
) -> np.ndarray:
    """(N, 3) level-frame points of the valid depth pixels (depth > 0), every ``stride``-th.

    ``rays`` (H, W, 3) camera rays with z = 1 (OpenCV axes); ``camera_rotation`` (3, 3) and
    ``camera_position`` (3,) place the camera in the level frame.
    """
    depth = np.asarray(depth, np.float32)[::stride, ::stride]
    rays = rays[::stride, ::stride]
    valid = depth > 0
    points = rays[valid] * depth[valid][:, None]  # (N, 3) camera frame
    return points @ camera_rotation.T.astype(np.float32) + camera_position.astype(np.float32)


def vertical_surface_mask(depth: np.ndarray, rays: np.ndarray, camera_rotation: np.ndarray,
                          stride: int = 1, min_slope: float = 2.0) -> np.ndarray:  # fmt: skip
    """(N,) bool for :func:`level_points`' points (same order): on a vertical surface.

    Down an image column a wall's points fall in height at the same horizontal range, a table
    or sofa top's points keep their height while the range changes. A point is kept when the
    height change to its neighbour below is ``min_slope`` × the range change or more (> 63°);
    the floor-plan walls are vertical, furniture tops 0.2 m in front of them are not (matched to
    the wall they would drag the pose by that much).
    """
    depth = np.asarray(depth, np.float32)[::stride, ::stride]
    rays = rays[::stride, ::stride]
    valid = depth > 0
    grid = (rays * depth[..., None]) @ camera_rotation.T.astype(np.float32)  # (H, W, 3) level axes
    rng = np.hypot(grid[..., 0], grid[..., 1])
    dz = np.abs(np.diff(grid[..., 2], axis=0))  # (H-1, W) to the row below
    dr = np.abs(np.diff(rng, axis=0))
    steep = (dz >= min_slope * dr) & valid[1:] & valid[:-1]
    vertical = np.zeros_like(valid)
    vertical[:-1] = steep
    vertical[1:] |= steep
    return vertical[valid]


def scan_points(points: np.ndarray, config: LocalisationConfig, vertical: np.ndarray | None = None) -> np.ndarray:
    """(M, 2) level-frame x, y of the points at wall height and usable range (and, given the
    ``vertical`` mask, on vertical surfaces), evenly subsampled."""
    horizontal = np.hypot(points[:, 0], points[:, 1])
    keep = (
        (points[:, 2] >= config.scan_min_height_m)
        & (points[:, 2] <= config.scan_max_height_m)
        & (horizontal >= config.scan_min_range_m)
        & (horizontal <= config.scan_max_range_m)
    )
    if vertical is not None:
        keep &= vertical
    kept = points[keep, :2]
    if len(kept) > config.scan_max_points:
        # an even subsample (deterministic): every k-th point over the image's row-major order
        index = np.linspace(0, len(kept) - 1, config.scan_max_points).round().astype(int)
        kept = kept[index]
    return kept


# ---------------------------------------------------------------------- scan matching
def surface_normals(points: np.ndarray, config: LocalisationConfig) -> np.ndarray:
    """(N, 2) float32 unit normal of the surface each level point (N, 2) lies on, from the
    spread of the points within ``normal_radius_m`` (the smaller principal axis); (0, 0) where
    fewer than ``normal_min_neighbours`` points are that close or the spread has no direction
    (``normal_max_flatness``)."""
    xy = np.asarray(points, np.float64).reshape(-1, 2)
    if len(xy) == 0:
        return np.zeros((0, 2), np.float32)
    near = (np.square(xy[:, None, :] - xy[None, :, :]).sum(-1) <= config.normal_radius_m**2).astype(np.float64)
    count = near.sum(axis=1)
    mean = near @ xy / count[:, None]
    sxx = near @ np.square(xy[:, 0]) / count - np.square(mean[:, 0])
    syy = near @ np.square(xy[:, 1]) / count - np.square(mean[:, 1])
    sxy = near @ (xy[:, 0] * xy[:, 1]) / count - mean[:, 0] * mean[:, 1]
    # eigen-decomposition of each symmetric 2 × 2 spread [[sxx, sxy], [sxy, syy]]
    half_trace, half_gap = 0.5 * (sxx + syy), np.hypot(0.5 * (sxx - syy), sxy)
    small, large = half_trace - half_gap, half_trace + half_gap
    angle = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # the larger axis: the surface's direction
    normals = np.stack([-np.sin(angle), np.cos(angle)], axis=1)
    defined = (count >= config.normal_min_neighbours) & (small <= config.normal_max_flatness * large) & (large > 0)
    normals[~defined] = 0.0
    return normals.astype(np.float32)


def surface_normal_degrees(points: np.ndarray, config: LocalisationConfig) -> np.ndarray:
    """(N,) float32 direction of each level point's surface normal (:func:`surface_normals`)
    in degrees modulo 180 in the level frame; NaN where it has none."""
    normals = surface_normals(points, config)
    degrees = np.degrees(np.arctan2(normals[:, 1], normals[:, 0])) % 180.0
    return np.where(np.any(normals != 0, axis=1), degrees, np.nan).astype(np.float32)


def independent_measurements(points: np.ndarray, config: LocalisationConfig) -> float:
    """How many independent measurements level points (N, 2) make: N / ``points_per_independent``,
    at most the number of ``independent_patch_m`` patches they occupy."""
    if len(points) == 0:
        return 0.0
    patches = len(np.unique(np.floor(points / config.independent_patch_m).astype(np.int64), axis=0))
    return float(min(len(points) / config.points_per_independent, patches))


def _log_likelihoods(points: np.ndarray, poses: np.ndarray, walls: WallMap, config,
                     independent: float | None = None, normal_degrees: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """(K,) scan log-likelihood of each pose (K, 3) for level points (N, 2), counted as
    ``independent`` measurements (None: N / ``points_per_independent``).

    Given the points' surface normals (``normal_degrees`` (N,), :func:`surface_normal_degrees`),
    a point whose surface at a pose runs across the nearest wall's face (more than
    ``normal_max_angle_deg`` off it) scores the uniform term alone there."""
    cos, sin = np.cos(poses[:, 2]), np.sin(poses[:, 2])  # (K,)
    wx = cos[:, None] * points[None, :, 0] - sin[:, None] * points[None, :, 1] + poses[:, 0:1]
    wy = sin[:, None] * points[None, :, 0] + cos[:, None] * points[None, :, 1] + poses[:, 1:2]
    cells = walls.cell_index(wx, wy)  # (K, N)
    levels, sigmas = _sigma_levels(points, config)
    if len(sigmas) == 1:
        per_point = walls.log_likelihood_table(config, sigmas[0])[cells]
    else:
        per_point = np.empty(cells.shape, np.float32)
        for level, sigma in enumerate(sigmas):
            columns = levels == level
            per_point[:, columns] = walls.log_likelihood_table(config, sigma)[cells[:, columns]]
    if normal_degrees is not None:
        # each pose's heading turns the normals: whole degrees per distinct heading (the grid has
        # a handful), then one lookup of (normal, face) pairs more than the limit apart
        headings, which = np.unique(poses[:, 2], return_inverse=True)
        turned = np.rint(normal_degrees[None, :] + np.degrees(headings)[:, None])  # (H, N)
        codes = np.where(np.isnan(turned), 180, np.nan_to_num(turned) % 180).astype(np.int32)
        pair = codes[which.ravel()] * 256 + walls.face_angle_codes()[cells]  # (K, N)
        across = _across_table(config.normal_max_angle_deg)[pair]
        clutter = np.log(_uniform_term(config, np.asarray(sigmas, np.float32)[levels]))  # (N,)
        per_point = np.where(across, clutter[None, :], per_point)
    if independent is None:
        return per_point.sum(axis=1) / config.points_per_independent
    return per_point.mean(axis=1) * independent


@functools.lru_cache(maxsize=4)
def _across_table(max_angle_deg: float) -> np.ndarray:
    """(181 · 256,) bool: a surface normal at code n (whole degrees modulo 180; 180 = none)
    and a wall face at code f (``NO_FACE`` = none) more than ``max_angle_deg`` apart, at n · 256 + f."""
    normal = np.arange(181)[:, None]
    face = np.arange(256)[None, :]
    apart = np.abs(normal - face) % 180
    apart = np.minimum(apart, 180 - apart)
    table = (apart > max_angle_deg) & (normal < 180) & (face < 180)
    return table.ravel()


SIGMA_LEVEL_RATIO = 1.25
"""Points' hit σ are rounded to ``hit_sigma_m`` × this to a whole power (the nearest): a handful of cached
per-cell tables rather than one per point."""


def _sigma_levels(points: np.ndarray, config) -> tuple[np.ndarray, list[float]]:
    """(each level point's σ level (N,) int, the σ of levels 0…L−1): ``hit_sigma_m`` and the
    depth noise at the point's range (``depth_noise_per_m2``) in quadrature, rounded to the
    nearest level."""
    if config.depth_noise_per_m2 <= 0 or len(points) == 0:
        return np.zeros(len(points), np.int64), [config.hit_sigma_m]
    range_sq = np.square(points[:, 0].astype(np.float64)) + np.square(points[:, 1].astype(np.float64))
    sigma = np.sqrt(config.hit_sigma_m**2 + np.square(config.depth_noise_per_m2 * range_sq))
    level = np.rint(np.log(sigma / config.hit_sigma_m) / math.log(SIGMA_LEVEL_RATIO)).astype(np.int64)
    return level, [config.hit_sigma_m * SIGMA_LEVEL_RATIO**k for k in range(int(level.max()) + 1)]


def _point_log_likelihood(d: np.ndarray, config, sigma: float | None = None) -> np.ndarray:
    """Log-likelihood of points at capped wall distances ``d`` (float32 m): a Gaussian hit
    (std ``sigma``; None: ``hit_sigma_m``) mixed with a uniform ``random_fraction``."""
    sigma = config.hit_sigma_m if sigma is None else sigma
    hit = (1.0 - config.random_fraction) * np.exp(-0.5 * np.square(d / sigma))
    return np.log(hit + _uniform_term(config, sigma))


def _uniform_term(config, sigma):
    """The uniform term's density over the capped distance range, in the hit term's units
    (``sigma``: the hit std, a float or an array)."""
    return config.random_fraction * sigma / config.max_distance_m


def _grid(centre: np.ndarray, half: np.ndarray, steps: int) -> np.ndarray:
    """Poses (K, 3) on a regular grid of ± ``half`` (3,) around ``centre`` (3,), ``steps`` per
    axis (K = steps³); an axis whose ``half`` is 0 is held at its centre (one step)."""
    axes = [c + np.linspace(-h, h, steps if h > 0 else 1) for c, h in zip(centre, half, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


@dataclass(frozen=True)
class ScanMatch:
    """One correction: the posterior pose and covariance, and how much the scan said."""

    pose: np.ndarray
    """(3,) x, y, yaw."""
    covariance: np.ndarray
    """(3, 3)."""
    n_points: int
    inlier_fraction: float
    """Points within 2 σ of a wall at the posterior pose."""


def match_scan(
    points: np.ndarray,
    prior_pose: np.ndarray,
    prior_covariance: np.ndarray,
    walls: WallMap,
    config: LocalisationConfig | None = None,
    horizon_m: float | None = None,
) -> ScanMatch | None:
    """Histogram-filter update of a Gaussian prior pose with one scan (level points (N, 2)).

    ``horizon_m``: how far the depth reached on this scan (m; None: unknown, the room's reach).
    A near-only scan (``near_horizon_m``) is matched only to the walls within its reach
    (``horizon_slack_m``; None is returned when there are none), counted per patch, and, unless
    ``near_only_corrects_yaw``, searched at the prior's heading alone (the gyro's).

    Coarse grid around the prior, then a fine grid around the coarse maximum; posterior weights
    = prior density × scan likelihood on the fine grid; their mean and covariance are returned.
    None when the scan has fewer than ``min_scan_points`` points.
    """
    config = config or LocalisationConfig()
    points = np.asarray(points, np.float32).reshape(-1, 2)
    if len(points) < config.min_scan_points:
        return None
    prior_pose = np.asarray(prior_pose, float)
    prior_covariance = np.asarray(prior_covariance, float)
    information = np.linalg.inv(prior_covariance + np.diag([1e-6, 1e-6, 1e-8]))
    near_only = config.near_only(horizon_m)
    independent = independent_measurements(points, config) if near_only else None
    std = np.sqrt(np.diag(prior_covariance))
    if near_only:
        radius = horizon_m + config.horizon_slack_m + 2 * float(max(std[0], std[1]))
        walls = walls.near(prior_pose[:2], radius, config.max_distance_m + 0.1)
        if walls is None:
            return None
    half = np.array([
        min(max(config.search_xy_m, 3 * std[0]), 0.6),
        min(max(config.search_xy_m, 3 * std[1]), 0.6),
        min(max(config.search_yaw_rad, 3 * std[2]), 0.3),
    ])  # fmt: skip
    if near_only and not config.near_only_corrects_yaw:
        half[2] = 0.0  # one heading: the prior's (its covariance is kept below, unresolved)
    normal_degrees = surface_normal_degrees(points, config) if config.normal_check else None

    def log_posterior(poses: np.ndarray) -> np.ndarray:
        delta = poses - prior_pose
        delta[:, 2] = wrap_angle(delta[:, 2])
        log_prior = -0.5 * np.einsum("ki,ij,kj->k", delta, information, delta)
        return log_prior + _log_likelihoods(points, poses, walls, config, independent, normal_degrees)

    coarse = _grid(prior_pose, half, config.coarse_steps)
    best = coarse[int(np.argmax(log_posterior(coarse)))]
    coarse_step = 2 * half / (config.coarse_steps - 1)
    fine = _grid(best, coarse_step, config.fine_steps)
    log_w = log_posterior(fine)
    weights = np.exp(log_w - log_w.max())
    weights /= weights.sum()
    delta = fine - best
    delta[:, 2] = wrap_angle(delta[:, 2])
    mean_delta = weights @ delta
    centred = delta - mean_delta
    covariance = (weights[:, None] * centred).T @ centred
    # the fine grid's own spacing bounds how sharp the posterior can be said to be
    fine_step = 2 * coarse_step / (config.fine_steps - 1)
    covariance += np.diag(np.square(fine_step) / 12.0)
    # a posterior as wide as the fine grid is not resolved by it: keep the prior's spread there
    resolved = np.sqrt(np.diag(covariance)) < 0.4 * coarse_step
    for axis in np.flatnonzero(~resolved):
        covariance[axis, axis] = max(covariance[axis, axis], prior_covariance[axis, axis])
    pose = best + mean_delta
    pose[2] = float(wrap_angle(pose[2]))
    d = _point_distances(points, pose, walls)
    inliers = float(np.mean(d < 2 * config.hit_sigma_m))
    return ScanMatch(pose, covariance, len(points), inliers)


def _point_distances(points: np.ndarray, pose: np.ndarray, walls: WallMap) -> np.ndarray:
    cos, sin = math.cos(pose[2]), math.sin(pose[2])
    world = points @ np.array([[cos, sin], [-sin, cos]]) + pose[:2]
    return walls.lookup(world)


# ---------------------------------------------------------------------- scan to scan
def points_field(world_xy: np.ndarray, resolution: float, margin: float = 0.6) -> WallMap:
    """A likelihood field (distance to the nearest point) of world points (N, 2) over their
    bounding box plus ``margin`` m: the previous scan as a map for the next one."""
    low = world_xy.min(axis=0) - margin
    high = world_xy.max(axis=0) + margin
    cols, rows = np.ceil((high - low) / resolution).astype(int) + 1
    occupied = np.zeros((rows, cols), bool)
    index = np.floor((world_xy - low) / resolution).astype(int)
    occupied[index[:, 1], index[:, 0]] = True
    distance = ndimage.distance_transform_edt(~occupied) * resolution
    return WallMap(distance.astype(np.float32), (float(low[0]), float(low[1])), resolution)


def scan_to_scan_advance(
    points: np.ndarray,
    previous: WallMap,
    previous_pose: np.ndarray,
    advance_xy: np.ndarray,
    yaw: float,
    config: LocalisationConfig,
) -> tuple[np.ndarray, float]:
    """(the world (dx, dy) since the previous scan that the depth scene shows, its
    log-likelihood gain over the odometry's ``advance_xy``).

    The current scan's level points (N, 2) are placed at ``previous_pose`` + d (heading ``yaw``,
    the gyro's) for d from 0 to the odometry's advance along it, ``slip_grid_m`` apart
    (``slip_shortens_only``; otherwise on a square grid of those cells reaching
    ``slip_search_margin_m`` beyond the advance), scored against the previous scan's field (the walls'
    likelihood model) plus a weak Gaussian prior on the odometry's advance
    (``slip_prior_fraction`` × its length + ``slip_prior_floor_m``).
    """
    length = float(np.hypot(*advance_xy))
    if config.slip_shortens_only:
        fractions = np.linspace(0.0, 1.0, max(2, int(np.ceil(length / config.slip_grid_m)) + 1))
        offsets = fractions[:, None] * np.asarray(advance_xy, float)[None, :]  # (K, 2)
    else:
        reach = length + config.slip_search_margin_m
        axis = np.arange(-reach, reach + 1e-9, config.slip_grid_m)
        dx, dy = np.meshgrid(axis, axis, indexing="ij")
        offsets = np.stack([dx.ravel(), dy.ravel()], axis=1)  # (K, 2) world displacements
    offsets = np.vstack([advance_xy[None], offsets])  # the odometry's own as candidate 0
    poses = np.empty((len(offsets), 3))
    poses[:, :2] = previous_pose[:2] + offsets
    poses[:, 2] = yaw
    prior_std = config.slip_prior_fraction * float(np.hypot(*advance_xy)) + config.slip_prior_floor_m
    log_prior = -0.5 * np.square(np.hypot(*(offsets - advance_xy).T) / prior_std)
    score = _log_likelihoods(points, poses, previous, config) + log_prior  # (K,)
    k = int(np.argmax(score))
    return offsets[k], float(score[k] - score[0])


# ---------------------------------------------------------------------- the estimator
class PoseEstimator:
    """Odometry + gyro prediction, scan-matching correction (a Gaussian pose, x y yaw)."""

    def __init__(self, floor_plan: dict, start: tuple[float, float, float],
                 config: LocalisationConfig | None = None):  # fmt: skip
        self.config = config = config or LocalisationConfig()
        self.walls = wall_map(floor_plan, config.wall_map_resolution_m, faces=config.match_wall_faces)
        self.pose = np.array(start, float)  # (3,) x, y, yaw
        self.covariance = np.diag(
            [config.initial_std_xy_m**2, config.initial_std_xy_m**2, config.initial_std_yaw_rad**2]
        )
        self.last_match: ScanMatch | None = None
        self.advance_since_scan = np.zeros(2)
        """World (dx, dy) the odometry moved the estimate since the last correction, m."""
        self._previous_field: WallMap | None = None
        self._previous_pose = self.pose.copy()
        self.slip_corrections = 0
        """Scans at which the depth scene overruled the odometry's advance."""
        self.refused_scans = 0
        """Scans refused for a posterior too far from the prediction (``max_correction_sigma``)."""
        self.stranded = False
        """Set by the robot while it is stranded: the slip check runs (``slip_check_when_stranded``)."""

    def predict(self, forward_m: float, sideways_m: float, yaw_change_rad: float, dt: float) -> None:
        """Move by a body-frame displacement (at the mid-step heading) and a yaw change."""
        c = self.config
        heading = self.pose[2] + 0.5 * yaw_change_rad
        cos, sin = math.cos(heading), math.sin(heading)
        step = np.array([cos * forward_m - sin * sideways_m, sin * forward_m + cos * sideways_m])
        self.pose[:2] += step
        self.advance_since_scan += step
        self.pose[2] = float(wrap_angle(self.pose[2] + yaw_change_rad))
        # noise grows with the motion: along/across the heading, and the yaw's scale and drift
        distance = math.hypot(forward_m, sideways_m)
        along, across = c.odometry_along_fraction * distance, c.odometry_across_fraction * distance
        rotation = np.array([[cos, -sin], [sin, cos]])
        motion_xy = rotation @ np.diag([along**2, across**2]) @ rotation.T
        jacobian_yaw = np.array([-sin * forward_m - cos * sideways_m, cos * forward_m - sin * sideways_m])
        F = np.eye(3)  # ∂(new pose)/∂(old pose)
        F[:2, 2] = jacobian_yaw
        Q = np.zeros((3, 3))
        Q[:2, :2] = motion_xy
        Q[2, 2] = (c.gyro_yaw_fraction * yaw_change_rad) ** 2 + c.gyro_drift_rad_per_s**2 * dt
        self.covariance = F @ self.covariance @ F.T + Q

    def correct(self, points_xy: np.ndarray, horizon_m: float | None = None) -> ScanMatch | None:
        """Scan-match level points (N, 2), the depth having reached ``horizon_m`` (see
        :func:`match_scan`); the estimate becomes the posterior. None: too few points or no wall
        in reach, or the match was refused (:attr:`refused_scans`, ``max_correction_sigma``)."""
        if not self.config.correct_with_scans:
            return None
        near = self._check_slip(points_xy)
        match = match_scan(points_xy, self.pose, self.covariance, self.walls, self.config, horizon_m)
        standing_still = float(np.hypot(*self.advance_since_scan)) < self.config.still_advance_m
        if (match is not None and standing_still and self.config.near_only(horizon_m)
                and self.correction_sigma(match) > self.config.max_correction_sigma):  # fmt: skip
            self.refused_scans += 1
            match = None
        if match is not None:
            self.pose = match.pose.copy()
            self.covariance = match.covariance.copy()
            self.last_match = match
        self._remember(near)
        return match

    def correction_sigma(self, match: ScanMatch) -> float:
        """How far ``match``'s posterior lies from the current prediction, in prior standard
        deviations (the Mahalanobis distance over x, y, yaw)."""
        delta = match.pose - self.pose
        delta[2] = float(wrap_angle(delta[2]))
        information = np.linalg.inv(self.covariance + np.diag([1e-6, 1e-6, 1e-8]))
        return float(np.sqrt(delta @ information @ delta))

    def _check_slip(self, points_xy: np.ndarray) -> np.ndarray:
        """Scale the odometry's advance since the previous scan by what the depth scene shows;
        returns the scan's points used for it (N, 2)."""
        c = self.config
        points = np.asarray(points_xy, np.float32).reshape(-1, 2)
        near = points[np.hypot(points[:, 0], points[:, 1]) <= c.slip_max_range_m]
        advance = self.advance_since_scan.copy()
        checking = c.slip_check or (self.stranded and c.slip_check_when_stranded)
        if (checking and self._previous_field is not None and len(near) >= c.min_scan_points
                and np.hypot(*advance) >= c.slip_min_advance_m):  # fmt: skip
            seen, gain = scan_to_scan_advance(near, self._previous_field, self._previous_pose,
                                              advance, float(self.pose[2]), c)  # fmt: skip
            if gain >= c.slip_min_gain:
                self.pose[:2] += seen - advance
                self.slip_corrections += 1
        return near

    def _remember(self, near: np.ndarray) -> None:
        """Keep this scan, placed at the corrected pose, as the field for the next one."""
        c = self.config
        if len(near) >= c.min_scan_points:
            cos, sin = math.cos(self.pose[2]), math.sin(self.pose[2])
            world = near @ np.array([[cos, sin], [-sin, cos]]) + self.pose[:2]
            self._previous_field = points_field(world, c.wall_map_resolution_m)
            self._previous_pose = self.pose.copy()
        else:
            self._previous_field = None
        self.advance_since_scan[:] = 0.0
