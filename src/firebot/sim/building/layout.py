"""The seeded ground truth of a burning floor: pure Python/numpy, no MuJoCo model compiled.

World frame: z up, floor at z = 0, the robot's start pose at the origin facing +x (so
``HexapodPhysics.reset()``, which puts the torso at the origin, starts it there). The corridor runs
along x through y = 0; rooms lie north (y > 0) and south (y < 0) of it, each with a doorway onto
the corridor, some also with a doorway to a neighbour. Every tall thing is an oriented box
(:class:`Box`); rooms are axis-aligned rectangles between wall centre lines.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from firebot.sim.building.config import BuildingConfig
from firebot.sim.building.figures import POSES, posed_figure
from firebot.sim.building.shapes import Box
from firebot.sim.faces import FaceCatalog, choose_faces, default_face_catalog


@dataclass(frozen=True)
class Room:
    name: str
    rect: tuple[float, float, float, float]
    """(x0, y0, x1, y1) between wall centre lines, m."""


@dataclass(frozen=True)
class Doorway:
    name: str
    center: tuple[float, float]
    width: float
    axis: str
    """Direction of the wall it is cut in: ``x`` (a wall along x) or ``y``."""
    rooms: tuple[str, str]


@dataclass(frozen=True)
class Fire:
    name: str
    room: str
    center: tuple[float, float, float]
    """Centre of the flames, m (the point surface heating is measured from)."""
    radius: float
    base_temperature_c: float
    flicker_phases: tuple[float, float, float]


@dataclass(frozen=True)
class Survivor:
    name: str
    room: str
    pose: str
    face: str
    face_subject: str
    position: tuple[float, float]
    """Figure-frame origin on the floor, m."""
    yaw: float
    head: tuple[float, float, float]
    torso: tuple[float, float, float]
    footprint: Box
    hidden_by: str | None


@dataclass(frozen=True)
class Decoy:
    name: str
    kind: str
    """``poster`` | ``mannequin`` | ``pet`` | ``radiator`` | ``appliance``."""
    room: str
    temperature_c: float
    footprint: Box
    face: str | None = None
    """For a poster: the face image shown (never a survivor's subject)."""


@dataclass(frozen=True)
class Layout:
    """Everything about one floor that evaluation needs; :func:`generate_layout` makes it."""

    seed: int
    smoke: str
    ambient_c: float
    face_source: str
    extent: tuple[float, float, float, float]
    """Outer wall centre lines (x0, y0, x1, y1), m."""
    rooms: tuple[Room, ...]
    corridor: Room
    doorways: tuple[Doorway, ...]
    walls: tuple[Box, ...]
    furniture: tuple[Box, ...]
    debris: tuple[Box, ...]
    fires: tuple[Fire, ...]
    survivors: tuple[Survivor, ...]
    decoys: tuple[Decoy, ...]
    start: tuple[float, float, float]
    """(x, y, yaw) of the robot's start, m and rad."""
    wall_height: float
    door_height: float

    def to_dict(self) -> dict:
        data = asdict(self)
        data["start"] = {"x": self.start[0], "y": self.start[1], "yaw": self.start[2]}
        return data

    def floor_plan(self) -> dict:
        """What firefighters know beforehand: walls and doorways (and room names) only."""
        return {
            "extent": self.extent,
            "rooms": [asdict(r) for r in (self.corridor, *self.rooms)],
            "walls": [asdict(w) for w in self.walls],
            "doorways": [asdict(d) for d in self.doorways],
        }


# ------------------------------------------------------------------ geometry helpers
def _overlaps(a: Box, b: Box, gap: float) -> bool:
    """Separating-axis test of two footprints grown by ``gap`` / 2 each."""
    reach = math.hypot(*a.half) + math.hypot(*b.half) + gap
    if math.hypot(a.center[0] - b.center[0], a.center[1] - b.center[1]) >= reach:
        return False  # bounding circles apart: the common case, decided without arrays
    pa, pb = a.corners(), b.corners()
    for poly in (pa, pb):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            normal = np.array([-edge[1], edge[0]]) / np.hypot(*edge)
            ra, rb = pa @ normal, pb @ normal
            if ra.max() + gap <= rb.min() or rb.max() + gap <= ra.min():
                return False
    return True


def _inside(box: Box, rect: tuple[float, float, float, float], margin: float) -> bool:
    c = box.corners()
    x0, y0, x1, y1 = rect
    return bool(
        (c[:, 0] >= x0 + margin).all() and (c[:, 0] <= x1 - margin).all()
        and (c[:, 1] >= y0 + margin).all() and (c[:, 1] <= y1 - margin).all()
    )  # fmt: skip


def _split_lengths(total: float, count: int, minimum: float, rng: np.random.Generator) -> np.ndarray:
    spare = total - count * minimum
    return minimum + spare * rng.dirichlet(np.full(count, 3.0))


# ------------------------------------------------------------------ the generator
_FURNITURE = {
    # kind: ((length range), (depth range), height, against a wall?)
    "bed": ((1.9, 2.0), (0.9, 1.4), 0.5, True),
    "sofa": ((1.6, 2.0), (0.8, 0.9), 0.8, True),
    "shelf": ((0.8, 1.2), (0.3, 0.4), 1.8, True),
    "table": ((1.0, 1.4), (0.7, 0.9), 0.75, False),
}
"""Typical furniture sizes, m (single to double bed, three-seat sofa, bookcase, dining table)."""
DECOY_KINDS = ("poster", "mannequin", "pet", "radiator", "appliance")
ATTEMPTS = 40


class _Placer:
    """Random placement of footprints in a room, keeping gaps and doorway clearances."""

    def __init__(self, layout_rooms, doorways, config: BuildingConfig, rng):
        self.rng = rng
        self.config = config
        self.wall_margin = config.floor.wall_thickness_m / 2 + 0.02
        self.placed: list[Box] = []
        clear = config.clutter.doorway_clearance_m
        self.keep_clear = []
        for door in doorways:
            along, across = door.width / 2 + 0.2, clear
            half = (along, across) if door.axis == "x" else (across, along)
            self.keep_clear.append(Box(f"{door.name}_clear", "clear", door.center, half, 0.0))
        # the robot starts at the origin: keep a 0.6 m square around it free
        self.keep_clear.append(Box("start_clear", "clear", (0.0, 0.0), (0.6, 0.6), 0.0))
        self.rooms = {r.name: r for r in layout_rooms}

    def fits(self, box: Box, rect, gap: float, extra: list[Box] = ()) -> bool:
        if not _inside(box, rect, self.wall_margin):
            return False
        if any(_overlaps(box, k, 0.0) for k in self.keep_clear):
            return False
        return not any(_overlaps(box, p, gap) for p in (*self.placed, *extra))

    def against_wall(self, name, kind, room: Room, length, depth, height, gap, offset=0.0):
        """A footprint with its long side against one of the room's walls, or None."""
        x0, y0, x1, y1 = room.rect
        m = self.wall_margin + 0.01 + offset
        for _ in range(ATTEMPTS):
            side = int(self.rng.integers(4))
            if side in (0, 1):  # south / north wall: long side along x
                cx = self.rng.uniform(x0 + m + length / 2, max(x0 + m + length / 2, x1 - m - length / 2))
                cy = y0 + m + depth / 2 if side == 0 else y1 - m - depth / 2
                yaw = 0.0 if side == 0 else math.pi
            else:  # west / east wall
                cy = self.rng.uniform(y0 + m + length / 2, max(y0 + m + length / 2, y1 - m - length / 2))
                cx = x0 + m + depth / 2 if side == 2 else x1 - m - depth / 2
                yaw = -math.pi / 2 if side == 2 else math.pi / 2
            # yaw makes the box's +y point away from the wall, into the room
            box = Box(name, kind, (float(cx), float(cy)), (length / 2, depth / 2), height, yaw)
            if self.fits(box, room.rect, gap):
                return box
        return None

    def anywhere(self, name, kind, room: Room, length, depth, height, gap, yaw=None):
        x0, y0, x1, y1 = room.rect
        for _ in range(ATTEMPTS):
            angle = float(self.rng.uniform(0, math.pi)) if yaw is None else yaw
            cx, cy = self.rng.uniform(x0, x1), self.rng.uniform(y0, y1)
            box = Box(name, kind, (float(cx), float(cy)), (length / 2, depth / 2), height, angle)
            if self.fits(box, room.rect, gap):
                return box
        return None


def generate_layout(config: BuildingConfig, faces: FaceCatalog | None = None) -> Layout:
    """The floor for ``config.seed``: rooms, doorways, walls, clutter, fires, survivors, decoys.

    Deterministic in (config, faces). A draw whose rooms do not all connect to the start (checked
    on the occupancy grid), or where too few survivors or decoy kinds found room, is redrawn from
    the same seed's random stream.
    """
    from firebot.sim.building.occupancy import rooms_reachable

    faces = faces if faces is not None else default_face_catalog()
    rng = np.random.default_rng([config.seed, 12])  # 12: the issue number, a fixed stream id
    for _ in range(ATTEMPTS):
        layout = _draw(config, faces, rng)
        complete = (
            len(layout.survivors) >= config.survivors.count_range[0]
            and len({d.kind for d in layout.decoys}) >= config.decoys.kind_count_range[0]
        )
        try:
            connected = all(rooms_reachable(layout, inflate=config.robot_radius_m).values())
        except ValueError:  # the start cell is blocked
            connected = False
        if complete and connected:
            return layout
    raise RuntimeError(f"seed {config.seed}: no connected layout in {ATTEMPTS} draws")


def _draw(config: BuildingConfig, faces: FaceCatalog, rng: np.random.Generator) -> Layout:
    fc, cc = config.floor, config.clutter
    length = float(rng.uniform(*fc.length_range_m))
    width = float(rng.uniform(*fc.width_range_m))
    corridor_w = float(rng.uniform(*fc.corridor_width_range_m))
    n_rooms = int(rng.integers(fc.room_count_range[0], fc.room_count_range[1] + 1))
    n_rooms = min(n_rooms, 2 * int(length // fc.min_room_length_m))
    n_north = n_rooms // 2 + int(rng.integers(0, n_rooms % 2 + 1))
    n_south = n_rooms - n_north
    north_depth = (width - corridor_w) * float(rng.uniform(0.45, 0.55))
    south_depth = width - corridor_w - north_depth
    x0, x1 = -1.0, length - 1.0  # start 1 m from the corridor's west end
    yc = corridor_w / 2
    extent = (x0, -yc - south_depth, x1, yc + north_depth)
    half_t = fc.wall_thickness_m / 2

    rooms: list[Room] = []
    doorways: list[Doorway] = []
    cuts: dict[str, list[float]] = {}
    corridor = Room("corridor", (x0, -yc, x1, yc))
    for side, count, (ya, yb) in (
        ("north", n_north, (yc, extent[3])),
        ("south", n_south, (extent[1], -yc)),
    ):
        widths = _split_lengths(length, count, fc.min_room_length_m, rng)
        edges = x0 + np.concatenate([[0.0], np.cumsum(widths)])
        edges[-1] = x1
        cuts[side] = [float(e) for e in edges[1:-1]]
        for k in range(count):
            room = Room(f"{side}_{k}", (float(edges[k]), ya, float(edges[k + 1]), yb))
            rooms.append(room)
            door_w = float(rng.uniform(*fc.doorway_width_range_m))
            lo, hi = edges[k] + half_t + 0.15 + door_w / 2, edges[k + 1] - half_t - 0.15 - door_w / 2
            door_y = yc if side == "north" else -yc
            doorways.append(Doorway(f"door_{room.name}", (float(rng.uniform(lo, hi)), door_y),
                                    door_w, "x", (room.name, "corridor")))  # fmt: skip
            if k > 0 and rng.random() < fc.extra_door_probability:
                door_w = float(rng.uniform(*fc.doorway_width_range_m))
                lo, hi = ya + half_t + 0.15 + door_w / 2, yb - half_t - 0.15 - door_w / 2
                doorways.append(Doorway(f"door_{side}_{k - 1}_{k}", (float(edges[k]), float(rng.uniform(lo, hi))),
                                        door_w, "y", (f"{side}_{k - 1}", room.name)))  # fmt: skip

    walls = _walls(extent, corridor, cuts, doorways, fc)
    placer = _Placer([corridor, *rooms], doorways, config, rng)
    # walls are not in placer.placed: every footprint is kept inside its room's wall-free rectangle
    gap = cc.passage_gap_m

    furniture: list[Box] = []
    for room in rooms:
        count = int(rng.integers(cc.furniture_per_room_range[0], cc.furniture_per_room_range[1] + 1))
        for k in range(count):
            kind = str(rng.choice(list(_FURNITURE)))
            (l_lo, l_hi), (d_lo, d_hi), height, wall = _FURNITURE[kind]
            size = float(rng.uniform(l_lo, l_hi)), float(rng.uniform(d_lo, d_hi))
            name = f"{room.name}_{kind}_{k}"
            box = (placer.against_wall(name, kind, room, *size, height, gap) if wall
                   else placer.anywhere(name, kind, room, *size, height, gap, yaw=0.0))  # fmt: skip
            if box is not None:
                placer.placed.append(box)
                furniture.append(box)

    fires = _fires(config, rooms, placer, rng)
    survivors, used_subjects = _survivors(config, rooms, furniture, fires, placer, faces, rng)
    decoys = _decoys(config, rooms, placer, faces, used_subjects, rng)

    debris: list[Box] = []
    all_rooms = [corridor, *rooms]
    n_low = int(rng.integers(cc.low_debris_count_range[0], cc.low_debris_count_range[1] + 1))
    for k in range(n_low):
        room = all_rooms[int(rng.integers(len(all_rooms)))]
        size = float(rng.uniform(0.1, 0.4)), float(rng.uniform(0.05, 0.3))
        height = float(rng.uniform(*cc.low_debris_height_range_m))
        x_a, y_a, x_b, y_b = room.rect
        centre = (float(rng.uniform(x_a + 0.2, x_b - 0.2)), float(rng.uniform(y_a + 0.2, y_b - 0.2)))
        debris.append(Box(f"debris_low_{k}", "debris_low", centre, (size[0] / 2, size[1] / 2),
                          height, float(rng.uniform(0, math.pi))))  # fmt: skip
    n_tall = int(rng.integers(cc.tall_debris_count_range[0], cc.tall_debris_count_range[1] + 1))
    for k in range(n_tall):
        room = all_rooms[int(rng.integers(len(all_rooms)))]
        size = float(rng.uniform(0.2, 0.8)), float(rng.uniform(0.1, 0.4))
        height = float(rng.uniform(*cc.tall_debris_height_range_m))
        box = placer.anywhere(f"debris_tall_{k}", "debris_tall", room, *size, height, gap)
        if box is not None:
            placer.placed.append(box)
            debris.append(box)

    return Layout(
        seed=config.seed, smoke=config.smoke, ambient_c=config.ambient_c, face_source=faces.source,
        extent=extent, rooms=tuple(rooms), corridor=corridor, doorways=tuple(doorways),
        walls=tuple(walls), furniture=tuple(furniture), debris=tuple(debris), fires=tuple(fires),
        survivors=tuple(survivors), decoys=tuple(decoys), start=(0.0, 0.0, 0.0),
        wall_height=fc.wall_height_m, door_height=fc.door_height_m,
    )  # fmt: skip


def _walls(extent, corridor: Room, cuts, doorways, fc) -> list[Box]:
    """Wall pieces as boxes: each wall line minus its doorways."""
    x0, y0, x1, y1 = extent
    t = fc.wall_thickness_m
    _, cy0, _, cy1 = corridor.rect
    lines = [  # (name, axis, fixed coordinate, start, end)
        ("wall_south", "x", y0, x0 - t / 2, x1 + t / 2),
        ("wall_north", "x", y1, x0 - t / 2, x1 + t / 2),
        ("wall_west", "y", x0, y0, y1),
        ("wall_east", "y", x1, y0, y1),
        ("wall_corridor_north", "x", cy1, x0, x1),
        ("wall_corridor_south", "x", cy0, x0, x1),
    ]
    lines += [(f"wall_north_cut_{i}", "y", c, cy1, y1) for i, c in enumerate(cuts["north"])]
    lines += [(f"wall_south_cut_{i}", "y", c, y0, cy0) for i, c in enumerate(cuts["south"])]
    walls: list[Box] = []
    for name, axis, fixed, start, end in lines:
        gaps = sorted(
            (d.center[0] if axis == "x" else d.center[1], d.width)
            for d in doorways
            if d.axis == axis and abs((d.center[1] if axis == "x" else d.center[0]) - fixed) < 1e-9
            and start < (d.center[0] if axis == "x" else d.center[1]) < end
        )  # fmt: skip
        pieces, cursor = [], start
        for centre, width in gaps:
            pieces.append((cursor, centre - width / 2))
            cursor = centre + width / 2
        pieces.append((cursor, end))
        for k, (a, b) in enumerate(pieces):
            if b - a < 1e-6:
                continue
            mid = (a + b) / 2
            centre = (mid, fixed) if axis == "x" else (fixed, mid)
            half = ((b - a) / 2, t / 2) if axis == "x" else (t / 2, (b - a) / 2)
            walls.append(Box(f"{name}_{k}", "wall", (float(centre[0]), float(centre[1])),
                             (float(half[0]), float(half[1])), fc.wall_height_m))  # fmt: skip
    return walls


def _fires(config, rooms, placer: _Placer, rng) -> list[Fire]:
    fc = config.fires
    count = int(rng.integers(fc.count_range[0], fc.count_range[1] + 1))
    fires = []
    order = rng.permutation(len(rooms))
    for k in range(count):
        room = rooms[int(order[k % len(rooms)])]
        radius = float(rng.uniform(0.25, 0.4))
        box = placer.anywhere(f"fire_{k}", "fire", room, 2 * radius, 2 * radius, 0.3,
                              config.clutter.passage_gap_m, yaw=0.0)  # fmt: skip
        if box is None:
            continue
        placer.placed.append(box)
        fires.append(Fire(
            name=f"fire_{k}", room=room.name, center=(box.center[0], box.center[1], 0.35),
            radius=radius, base_temperature_c=float(rng.uniform(*fc.temperature_range_c)),
            flicker_phases=tuple(float(p) for p in rng.uniform(0, 2 * math.pi, 3)),
        ))  # fmt: skip
    if not fires:  # every room was too full: put a small fire in the corridor's far end
        x0, y0, x1, y1 = placer.rooms["corridor"].rect
        fires.append(Fire("fire_0", "corridor", (x1 - 0.5, 0.0, 0.35), 0.25,
                          float(rng.uniform(*fc.temperature_range_c)), (0.0, 1.0, 2.0)))  # fmt: skip
    return fires


def _place_figure(pose, name, kind, room, furniture_in_room, placer: _Placer, config, rng):
    """(Box footprint, origin (x, y), yaw, hidden_by) for a figure in ``pose``, or None."""
    figure = posed_figure(pose, config.survivors.height_m)
    hx, hy = float(figure.half_extent[0]), float(figure.half_extent[1])
    gap = 0.05
    if pose == "sitting_wall":
        # the figure's back (−x) against the wall: against_wall puts the box's +y into the room
        box = placer.against_wall(name, kind, room, 2 * hy, 2 * hx, 1.0, gap)
        if box is None:
            return None
        return box, box.center, box.yaw + math.pi / 2, None
    if pose == "slumped_furniture" and furniture_in_room:
        item = furniture_in_room[int(rng.integers(len(furniture_in_room)))]
        c, s = math.cos(item.yaw), math.sin(item.yaw)
        into_room = np.array([-s, c])  # the item's +y side faces the room
        offset = item.half[1] + hx + 0.03
        centre = np.asarray(item.center) + offset * into_room
        box = Box(name, kind, (float(centre[0]), float(centre[1])), (hy, hx), 1.0, item.yaw)
        if _fits_beside(box, placer, item, room):
            return box, box.center, item.yaw + math.pi / 2, item.name
    if pose.startswith("lying") or pose == "face_down":
        if furniture_in_room and rng.random() < config.survivors.hidden_probability:
            item = furniture_in_room[int(rng.integers(len(furniture_in_room)))]
            c, s = math.cos(item.yaw), math.sin(item.yaw)
            for direction in (np.array([s, -c]), np.array([-s, c])):  # behind first, then in front
                centre = np.asarray(item.center) + (item.half[1] + hy + 0.05) * direction
                box = Box(name, kind, (float(centre[0]), float(centre[1])), (hx, hy), 0.6, item.yaw)
                if _fits_beside(box, placer, item, room):
                    return box, box.center, item.yaw, item.name
        box = placer.anywhere(name, kind, room, 2 * hx, 2 * hy, 0.6, config.clutter.passage_gap_m)
        if box is not None:
            return box, box.center, box.yaw, None
    box = placer.against_wall(name, kind, room, 2 * hy, 2 * hx, 1.0, gap)
    if box is None:
        return None
    return box, box.center, box.yaw + math.pi / 2, None


def _fits_beside(box: Box, placer: _Placer, item: Box, room: Room) -> bool:
    """``box`` inside ``room``, clear of doorways, touching nothing placed except ``item``."""
    if not _inside(box, room.rect, placer.wall_margin):
        return False
    if any(_overlaps(box, k, 0.0) for k in placer.keep_clear):
        return False
    return not any(_overlaps(box, p, 0.02) for p in placer.placed if p is not item)


def _figure_point(local: np.ndarray, origin, yaw) -> tuple[float, float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    x = origin[0] + c * local[0] - s * local[1]
    y = origin[1] + s * local[0] + c * local[1]
    return (float(x), float(y), float(local[2]))


STEFAN_BOLTZMANN = 5.670374419e-8
"""W m⁻² K⁻⁴."""


def tenable_distance_m(fire: Fire, config: BuildingConfig) -> float:
    """Distance from ``fire``'s centre beyond which its radiant flux on a person is tenable, m.

    A black sphere of radius r at T radiates σ(T⁴ − T_amb⁴)·(r/d)² onto a surface facing it at
    distance d; solved for the flux limit ``SurvivorConfig.max_radiant_flux_kw_m2``.
    """
    hottest = fire.base_temperature_c * (1.0 + config.fires.flicker_fraction) + 273.15
    ambient = config.ambient_c + 273.15
    emitted = STEFAN_BOLTZMANN * (hottest**4 - ambient**4)
    return fire.radius * math.sqrt(emitted / (1000.0 * config.survivors.max_radiant_flux_kw_m2))


def _tenable(box: Box, fires, config: BuildingConfig) -> bool:
    return all(box.distance_to(f.center[:2]) >= tenable_distance_m(f, config) for f in fires)


SURVIVOR_TRIES = 4
"""Placements tried per pose before the next pose, so that a room with a fire still gets its
survivor on its tenable side."""


def _survivors(config, rooms, furniture, fires, placer: _Placer, faces: FaceCatalog, rng):
    sc = config.survivors
    count = int(rng.integers(sc.count_range[0], sc.count_range[1] + 1))
    names = choose_faces(faces, min(count + 1, len(set(faces.subjects))), rng)
    survivors: list[Survivor] = []
    order = rng.permutation(len(rooms))
    for k in range(count):
        room = rooms[int(order[k % len(rooms)])]
        pose = str(POSES[int(rng.integers(len(POSES)))])
        in_room = [f for f in furniture if _inside(f, room.rect, 0.0)]
        placed = None
        for candidate_pose in (pose, "sitting_wall", "lying_back"):
            for _ in range(SURVIVOR_TRIES):
                placed = _place_figure(candidate_pose, f"survivor_{k}", "survivor", room, in_room,
                                       placer, config, rng)  # fmt: skip
                if placed is not None and not _tenable(placed[0], fires, config):
                    placed = None
                if placed is not None:
                    break
            if placed is not None:
                pose = candidate_pose
                break
        if placed is None:
            continue
        box, origin, yaw, hidden_by = placed
        placer.placed.append(box)
        figure = posed_figure(pose, sc.height_m)
        face = names[len(survivors)]
        survivors.append(Survivor(
            name=f"survivor_{k}", room=room.name, pose=pose, face=face,
            face_subject=faces.subjects[faces.names.index(face)],
            position=(float(origin[0]), float(origin[1])), yaw=float(yaw),
            head=_figure_point(figure.head_center, origin, yaw),
            torso=_figure_point(figure.torso_center, origin, yaw),
            footprint=box, hidden_by=hidden_by,
        ))  # fmt: skip
    used = [s.face for s in survivors]
    spare = [n for n in names if n not in used]
    return survivors, spare


def _decoys(config, rooms, placer: _Placer, faces, spare_faces, rng) -> list[Decoy]:
    dc = config.decoys
    n_kinds = int(rng.integers(dc.kind_count_range[0], dc.kind_count_range[1] + 1))
    kinds = [DECOY_KINDS[i] for i in sorted(rng.choice(len(DECOY_KINDS), n_kinds, replace=False))]
    decoys: list[Decoy] = []
    ambient = config.ambient_c
    for kind in kinds:
        room = rooms[int(rng.integers(len(rooms)))]
        name = f"decoy_{kind}"
        face = None
        if kind == "poster":
            if not spare_faces:
                continue
            face = spare_faces[0]
            box = placer.against_wall(name, kind, room, 0.45, 0.02, 0.55, 0.0, offset=-0.005)
            temperature = ambient
        elif kind == "mannequin":
            figure = posed_figure("standing", config.survivors.height_m)
            hx, hy = float(figure.half_extent[0]), float(figure.half_extent[1])
            box = placer.anywhere(name, kind, room, 2 * hx, 2 * hy, 1.7, config.clutter.passage_gap_m)
            temperature = ambient
        elif kind == "pet":
            box = placer.anywhere(name, kind, room, 0.55, 0.2, 0.35, config.clutter.passage_gap_m)
            temperature = dc.pet_temperature_c
        elif kind == "radiator":
            box = placer.against_wall(name, kind, room, 0.8, 0.1, 0.6, config.clutter.passage_gap_m)
            temperature = float(rng.uniform(*dc.radiator_temperature_range_c))
        else:  # appliance: a stove with a hot hob
            box = placer.against_wall(name, kind, room, 0.6, 0.6, 0.9, config.clutter.passage_gap_m)
            temperature = float(rng.uniform(*dc.appliance_temperature_range_c))
        if box is None:
            continue
        if kind != "poster":  # a poster hangs on the wall, it takes no floor space
            placer.placed.append(box)
        decoys.append(Decoy(name, kind, room.name, float(temperature), box, face))
    return decoys
