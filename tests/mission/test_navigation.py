"""Navigation: A* through doorways, re-planning when blocked, the heat keep-out, walking to a
waypoint in a real MuJoCo building, viewpoints from the plan only."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from firebot.mission.navigation import NavigationConfig, Navigator, OccupancyMap, astar  # noqa: E402
from firebot.mission.robot import Pose2D, Robot, Scan  # noqa: E402
from firebot.sim.building import BuildingConfig, build_building  # noqa: E402
from firebot.sim.head import robot_spec_with_head  # noqa: E402


def _two_room_plan() -> dict:
    """A 6 × 4 m floor: a west and an east room, one 0.9 m doorway at (3, 1) in the wall x = 3."""
    t = 0.06
    walls = [
        {"center": (3.0, 0.0), "half": (3.0, t), "yaw": 0.0},  # south
        {"center": (3.0, 4.0), "half": (3.0, t), "yaw": 0.0},  # north
        {"center": (0.0, 2.0), "half": (t, 2.0), "yaw": 0.0},  # west
        {"center": (6.0, 2.0), "half": (t, 2.0), "yaw": 0.0},  # east
        {"center": (3.0, 0.275), "half": (t, 0.275), "yaw": 0.0},  # middle wall below the door
        {"center": (3.0, 2.725), "half": (t, 1.275), "yaw": 0.0},  # and above it
    ]
    return {
        "extent": (0.0, 0.0, 6.0, 4.0),
        "rooms": [{"name": "west", "rect": (0.0, 0.0, 3.0, 4.0)},
                  {"name": "east", "rect": (3.0, 0.0, 6.0, 4.0)}],  # fmt: skip
        "walls": walls,
        "doorways": [{"name": "door", "center": (3.0, 1.0), "width": 0.9, "axis": "y",
                      "rooms": ("west", "east")}],  # fmt: skip
    }


def _plan_path(occupancy: OccupancyMap, start, goal):
    grids = occupancy.grids()
    row, col, _ = occupancy.cells_of(np.array([start, goal]))
    cells = astar(grids["blocked"], grids["cost"], (row[0], col[0]), (row[1], col[1]))
    return None if cells is None else np.array([occupancy.centre_of(c) for c in cells])


def _scan_of(world_points: np.ndarray, temperature_c: np.ndarray | None = None) -> Scan:
    """A scan taken from the origin facing +x (so level frame = world frame)."""
    n = len(world_points)
    temperature = np.full(n, 22.0, np.float32) if temperature_c is None else temperature_c
    return Scan(0.0, Pose2D(0.0, 0.0, 0.0), world_points.astype(np.float32), temperature)


def _column(x: float, y: float, half: float, z=(0.1, 0.5), step=0.02) -> np.ndarray:
    """Points on a square column's footprint (a box seen by depth)."""
    g = np.arange(-half, half + 1e-9, step)
    zz = np.arange(z[0], z[1], 0.05)
    xs, ys, zs = np.meshgrid(x + g, y + g, zz, indexing="ij")
    return np.stack([xs.ravel(), ys.ravel(), zs.ravel()], axis=1)


def test_astar_goes_through_the_doorway():
    """A* on the plan alone finds a path from the west room to the east one, through the door."""
    occupancy = OccupancyMap(_two_room_plan(), NavigationConfig())
    path = _plan_path(occupancy, (1.5, 3.0), (4.5, 3.0))
    assert path is not None
    crossing = path[np.argmin(np.abs(path[:, 0] - 3.0))]
    assert abs(crossing[1] - 1.0) < 0.2  # within the 0.9 m doorway (free band ±0.21 m)
    assert np.all(np.abs(path[:, 0] - 3.0)[np.abs(path[:, 1] - 1.0) > 0.45] > 0.2)


def test_no_path_when_the_doorway_is_blocked_and_heat_is_kept_away_from():
    """An obstacle mapped in the doorway leaves no path; heat keeps the path ≥ 1 m from it."""
    config = NavigationConfig(obstacle_min_hits=1, heat_min_points=1)
    occupancy = OccupancyMap(_two_room_plan(), config)
    occupancy.add_scan(_scan_of(_column(3.0, 1.0, 0.3)))
    assert _plan_path(occupancy, (1.5, 3.0), (4.5, 3.0)) is None

    open_plan = _two_room_plan()
    open_plan["walls"] = open_plan["walls"][:4]  # one 6 × 4 m room
    occupancy = OccupancyMap(open_plan, config)
    fire = _column(3.0, 2.0, 0.15, z=(0.1, 0.5))  # a 0.3 m fire
    occupancy.add_scan(_scan_of(fire, np.full(len(fire), 600.0, np.float32)))
    path = _plan_path(occupancy, (1.0, 2.0), (5.0, 2.0))
    assert path is not None
    assert np.hypot(path[:, 0] - 3.0, path[:, 1] - 2.0).min() >= 1.0
    occupancy_cold = OccupancyMap(open_plan, config)
    occupancy_cold.add_scan(_scan_of(fire, np.full(len(fire), 60.0, np.float32)))  # a radiator: fine
    cold = _plan_path(occupancy_cold, (1.0, 2.0), (5.0, 2.0))
    assert np.hypot(cold[:, 0] - 3.0, cold[:, 1] - 2.0).min() < 0.8  # only its own inflation
    # a vertical edge read hot (a door jamb before a fire, by parallax) falls into one cell
    jamb = np.array([[3.0, 2.0, z] for z in np.arange(0.05, 0.8, 0.05)])
    occupancy_jamb = OccupancyMap(open_plan, NavigationConfig())
    occupancy_jamb.add_scan(_scan_of(jamb, np.full(len(jamb), 300.0, np.float32)))
    assert occupancy_jamb.hot_hits.max() >= 2 and not occupancy_jamb.hot.any()


def test_blocked_corridor_forces_a_replan_round_it():
    """A plan made before an obstacle is seen runs through it; once mapped, the re-plan avoids it."""
    plan = _two_room_plan()
    plan["walls"] = plan["walls"][:4]
    occupancy = OccupancyMap(plan, NavigationConfig(obstacle_min_hits=1))
    before = _plan_path(occupancy, (1.0, 2.0), (5.0, 2.0))
    assert np.hypot(before[:, 0] - 3.0, before[:, 1] - 2.0).min() < 0.1  # straight through
    occupancy.add_scan(_scan_of(_column(3.0, 2.0, 0.4)))
    grids = occupancy.grids()
    row, col, _ = occupancy.cells_of(before)
    assert grids["blocked"][row, col].any()  # the old path is now blocked
    after = _plan_path(occupancy, (1.0, 2.0), (5.0, 2.0))
    assert after is not None and not grids["blocked"][tuple(occupancy.cells_of(after)[:2])].any()
    assert np.hypot(after[:, 0] - 3.0, after[:, 1] - 2.0).min() > 0.4 + 0.2


@pytest.fixture(scope="module")
def building():
    return build_building(BuildingConfig(seed=0, smoke="light"), robot_spec=robot_spec_with_head())


def test_viewpoints_use_the_plan_only_and_cover_every_room(building):
    """Every room gets a viewpoint inside it, computed from floor_plan() alone."""
    robot = Robot(building, seed=0)
    navigator = Navigator(robot, building.floor_plan())
    viewpoints = navigator.viewpoints()
    rooms = {r.name: r.rect for r in building.layout.rooms}
    assert {v.room for v in viewpoints} == set(rooms)
    for v in viewpoints:
        x0, y0, x1, y1 = rooms[v.room]
        assert x0 < v.x < x1 and y0 < v.y < y1
        assert len(v.pans) == 3
    assert {u["room"] for u in navigator.unsearched()} == set(rooms)  # nothing visited yet
    robot.close()


def test_walk_to_a_waypoint_reaches_it_and_is_deterministic(building):
    """Walking to a point 1.5 m ahead ends within 0.2 m of it (truth); same seed, same walk."""
    ends = []
    for _ in range(2):
        robot = Robot(building, seed=3)
        result = robot.walk_to((1.5, 0.0), stop_within_m=0.12, max_time_s=30.0)
        assert result.reached
        truth = robot.true_pose()
        assert np.hypot(truth.x - 1.5, truth.y) < 0.2
        ends.append((truth.x, truth.y, robot.pose().x, robot.sim_time, len(robot.path)))
        robot.close()
    assert ends[0] == ends[1]


def test_go_to_a_room_viewpoint_maps_and_reaches_it(building):
    """go_to walks from the start into the first room through its doorway (seed 0's
    door_north_0, where the body stalls on debris), mapping as it goes; the pose error stays
    < 0.3 m; the room's floor coverage is measured and a follow-up spot lies inside the room."""
    robot = Robot(building, seed=0)
    navigator = Navigator(robot, building.floor_plan())
    viewpoint = navigator.viewpoints()[0]
    result = navigator.go_to(viewpoint)
    assert result.reached, result.reason
    truth = robot.true_pose()
    assert np.hypot(truth.x - viewpoint.x, truth.y - viewpoint.y) < 0.45
    assert max(robot.pose_errors) < 0.3
    assert navigator.occupancy.obstacle_hits.sum() > 0
    assert viewpoint.room not in {u["room"] for u in navigator.unsearched()}
    before = navigator.floor_coverage()[viewpoint.room]
    for pan in viewpoint.pans:
        robot.capture(pan, viewpoint.tilt)
    coverage = navigator.floor_coverage()
    assert 0.0 < before < coverage[viewpoint.room] <= 1.0 and 0.0 < coverage["overall"] < 1.0
    follow_up = navigator.viewpoints()[1]
    assert follow_up.follow_up and follow_up.room == viewpoint.room
    spot, _ = navigator.follow_up_spot(viewpoint.room)
    x0, y0, x1, y1 = {r.name: r.rect for r in building.layout.rooms}[viewpoint.room]
    assert x0 < spot[0] < x1 and y0 < spot[1] < y1
    robot.close()


def _with(building_seed: int, **replaced):
    """Seed ``building_seed``'s layout with some of its parts replaced (a test scenario)."""
    from dataclasses import replace

    from firebot.sim.building import generate_layout

    layout = replace(generate_layout(BuildingConfig(seed=building_seed, smoke="light")), **replaced)
    return build_building(BuildingConfig(seed=building_seed, smoke="light"),
                          robot_spec=robot_spec_with_head(), layout=layout)  # fmt: skip


def test_a_fire_behind_the_door_leaves_the_room_unsearched_with_the_reason():
    """A 600 °C fire just inside north_0's door (seed 0's layout): the thermal camera sees it on
    the way in, the 1 m keep-out closes the doorway, and the room is reported unsearched because
    of heat (never silently skipped)."""
    from firebot.sim.building.layout import Fire

    fire = Fire("fire_test", "north_0", (0.05, 1.35, 0.3), 0.25, 600.0, (0.0, 1.0, 2.0))
    building = _with(0, fires=(fire,))
    robot = Robot(building, seed=0)
    navigator = Navigator(robot, building.floor_plan())
    viewpoint = next(v for v in navigator.viewpoints() if v.room == "north_0")
    result = navigator.go_to(viewpoint)
    assert not result.reached and "heat" in result.reason
    assert navigator.occupancy.hot.any()
    reasons = {u["room"]: u["reason"] for u in navigator.unsearched()}
    assert "heat" in reasons["north_0"]
    robot.close()


def test_a_forced_stall_is_reported_and_relearned():
    """A 4.5 cm bar across the corridor (above the 3 cm swing clearance, below the mapped
    obstacle height: the depth map does not block it) strands the tripod; the stuck monitor, fed
    the scan-matched position, fires; online re-learning (the gait recover machinery) runs
    within its budget; ``stranded`` and ``recovered`` (with the re-learning's outcome) are
    reported."""
    from firebot.mission.events import EventLog
    from firebot.sim.building.shapes import Box

    bar = Box("debris_test_bar", "debris_low", (0.7, 0.0), (0.03, 0.6), 0.045)
    building = _with(0, debris=(bar,))
    events = EventLog(None)
    robot = Robot(building, seed=0, events=events)
    result = robot.walk_to((2.0, 0.0), max_time_s=40.0)
    assert robot.stranded_count >= 1
    assert robot.relearn_outcomes and robot.relearn_outcomes[0].sim_time_s <= 20.0 + 5.0
    reported = events.of_kind("stranded", "recovered")
    assert [e["kind"] for e in reported[:2]] == ["stranded", "recovered"]
    assert reported[1]["relearn"]["took_s"] <= 25.0
    assert result.reached or result.reason == "stranded"
    robot.close()


def test_a_fire_beside_the_corridor_maps_heat_at_the_fire_not_on_the_door_jamb():
    """Seed 6: an 856 °C fire 0.8 m inside south_0, seen through its doorway beside the start.
    The thermal optics blur the flames onto the door jamb in front of them; the heat map reads
    the thermal image eroded over that halo, so hot cells lie at the fire (all of them more than
    0.5 m from the jamb at the corridor wall) and the start keeps out of the 1 m keep-out; with
    the raw reading the jamb read > 100 °C and the corridor was closed (every room unsearched)."""
    building = build_building(BuildingConfig(seed=6, smoke="light"))
    (fire,) = building.layout.fires
    robot = Robot(building, seed=6)
    navigator = Navigator(robot, building.floor_plan())
    for yaw in (-0.5, -0.9):
        robot.turn_to(yaw)
        robot.scan()
    occupancy = navigator.occupancy
    assert occupancy.hot.any()
    rows, cols = np.nonzero(occupancy.hot)
    xs, ys = occupancy.cell_centres()
    hot_xy = np.c_[xs[cols], ys[rows]]
    assert np.hypot(*(hot_xy - np.asarray(fire.center[:2])).T).max() < 1.0
    start_row, start_col, _ = occupancy.cells_of(np.array([building.layout.start[:2]]))
    assert not occupancy.grids()["heat"][start_row[0], start_col[0]]
    robot.close()


def test_a_passage_narrower_than_the_full_clearance_is_squeezed_through():
    """A column in the doorway leaves a 0.45 m gap: too narrow for the 0.24 m clearance each
    side, wide enough at the squeeze radius (0.17 m), so the plan goes through it, keeping the
    squeeze radius from the column; a 0.3 m gap stays closed."""
    config = NavigationConfig(obstacle_min_hits=1)
    occupancy = OccupancyMap(_two_room_plan(), config)
    occupancy.add_scan(_scan_of(_column(3.0, 0.85, 0.15)))  # y 0.70-1.00; the door is 0.55-1.45
    grids = occupancy.grids()
    row, col, _ = occupancy.cells_of(np.array([(1.5, 3.0), (4.5, 3.0)]))
    assert astar(grids["blocked"], grids["cost"], (row[0], col[0]), (row[1], col[1])) is None
    navigator = Navigator.__new__(Navigator)  # the planner alone, no robot
    navigator.occupancy, navigator.config, navigator.timing = occupancy, config, {"planning": 0.0}
    path = navigator.plan(np.array([1.5, 3.0]), np.array([4.5, 3.0]))
    assert path is not None
    dense = np.vstack([np.linspace(a, b, 10) for a, b in zip(path[:-1], path[1:], strict=True)])
    gap = np.hypot(np.clip(np.abs(dense[:, 0] - 3.0) - 0.15, 0, None),
                   np.clip(np.abs(dense[:, 1] - 0.85) - 0.15, 0, None))  # fmt: skip
    assert gap.min() >= config.squeeze_radius_m - 0.05
    narrow = OccupancyMap(_two_room_plan(), config)
    narrow.add_scan(_scan_of(_column(3.0, 1.0, 0.3)))  # 0.15 m each side
    navigator.occupancy = narrow
    assert navigator.plan(np.array([1.5, 3.0]), np.array([4.5, 3.0])) is None


def test_a_walk_that_stalls_just_short_of_its_goal_ends_there():
    """A 4.5 cm bar at the goal catches the front feet and stops the body about 0.3 m short,
    where the robot has slowed for the goal and the stuck monitor sleeps: the goal watch ends the
    walk as arrived within ``goal_stall_s`` + a scan, not at the walk's time limit (seed 14 stood
    270 s so). (The bar stood at 0.95 m until the scan matcher stopped sliding into walls: the
    body stalls 0.38 m short there, and only the old estimate, 0.14 m ahead, was in the slow zone.)"""
    from firebot.sim.building.shapes import Box

    bar = Box("debris_test_bar", "debris_low", (1.04, 0.0), (0.03, 0.6), 0.045)
    building = _with(0, debris=(bar,))
    robot = Robot(building, seed=0)
    result = robot.walk_to((1.05, 0.0), max_time_s=60.0)
    truth = robot.true_pose()
    robot.close()
    assert result.reached and result.sim_time_s < 40.0
    assert 0.15 < math.hypot(truth.x - 1.05, truth.y) <= robot.config.close_enough_m + 0.05


def test_a_walk_that_stops_moving_ends_even_when_the_stuck_monitor_stays_silent(monkeypatch):
    """Pushing against a bar while the heading swings about the turn-on-the-spot limit resets the
    stuck monitor at every turn (seed 2 stood 1200 s so). Here the monitor is silenced outright:
    the position watch still ends the walk with ``no progress`` and where it stuck, within
    ``stall_s`` and a little, not at the time limit."""
    from firebot.mission import robot as robot_module
    from firebot.sim.building.shapes import Box

    monkeypatch.setattr(robot_module.StuckMonitor, "update", lambda self, t, x, fell=False: None)
    bar = Box("debris_test_bar", "debris_low", (0.7, 0.0), (0.03, 0.6), 0.045)
    building = _with(0, debris=(bar,))
    robot = Robot(building, seed=0)
    result = robot.walk_to((3.0, 0.0), max_time_s=90.0)
    robot.close()
    assert result.reason == "no progress" and result.stuck_at is not None
    assert result.sim_time_s < robot.config.stall_s + 15.0


class _StandingRobot:
    """Just a pose and the scan listeners: what ``Navigator.look_back_yaw`` reads."""

    def __init__(self, pose: Pose2D):
        self._pose, self.scan_listeners, self.events = pose, [], None

    def pose(self) -> Pose2D:
        return self._pose


def test_unseen_floor_behind_the_pans_gets_a_look_back_towards_it():
    """The robot stands 0.75 m inside the east room's doorway looking east; its pans (±1 rad)
    saw the floor ahead. The strip along the doorway wall, behind it to the north, is unseen:
    it turns that way. Once that strip is seen too, no look-back; nor when the unseen floor is
    a sliver smaller than a seated person, nor when the unseen floor lies in a fire's keep-out."""
    navigator = Navigator(_StandingRobot(Pose2D(3.75, 1.0, 0.0)), _two_room_plan())
    occupancy = navigator.occupancy
    xs, ys = occupancy.cell_centres()
    east = occupancy.room_cells["east"]
    ahead = (xs[None, :] >= 3.9) & (ys[:, None] >= 0.0)
    occupancy.floor_hits[east & ahead] = 1
    yaw = navigator.look_back_yaw("east", (1.0, 0.0, -1.0))
    assert yaw is not None and 1.6 < yaw < 2.7, yaw  # north-west: mostly the strip north of the door
    occupancy.floor_hits[east] = 1
    assert navigator.look_back_yaw("east", (1.0, 0.0, -1.0)) is None
    sliver = east & (xs[None, :] < 3.2) & (ys[:, None] > 1.6) & (ys[:, None] < 2.0)
    occupancy.floor_hits[sliver] = 0
    assert sliver.sum() * 0.05**2 < 0.3
    assert navigator.look_back_yaw("east", (1.0, 0.0, -1.0)) is None

    occupancy.floor_hits[east & ~ahead] = 0
    occupancy._cache = None
    assert navigator.look_back_yaw("east", (1.0, 0.0, -1.0)) is not None
    fire = (np.abs(xs[None, :] - 3.45) < 0.1) & (ys[:, None] > 0.2) & (ys[:, None] < 3.8)  # on the strip
    occupancy.hot_hits[fire] = 100
    occupancy._cache = None
    assert occupancy.hot.any()
    assert navigator.look_back_yaw("east", (1.0, 0.0, -1.0)) is None


class _TurningRobot(_StandingRobot):
    """A standing robot that can turn on the spot (what ``Navigator.go_to`` does on failing)."""

    sim_time = 0.0

    def turn_to(self, yaw: float):
        self._pose = Pose2D(self._pose.x, self._pose.y, yaw)
        return Pose2D(0.0, 0.0, 0.0)


def test_a_viewpoint_beyond_debris_in_the_room_the_robot_stands_in_is_looked_at_from_there():
    """The robot stopped 0.6 m inside the east room; debris mapped round it closes every way on.
    The viewpoint is out of reach, but the room is in front of it: it turns to the room's unseen
    floor and looks from there, once, and the room is not reported unsearched. Standing in
    the west room, a viewpoint in the east room is only reported out of reach."""
    from firebot.mission.events import EventLog
    from firebot.mission.navigation import Viewpoint

    robot, events = _TurningRobot(Pose2D(3.6, 1.0, math.pi)), EventLog(None)
    navigator = Navigator(robot, _two_room_plan(), events=events)
    occupancy = navigator.occupancy
    xs, ys = occupancy.cell_centres()
    ring = np.hypot(xs[None, :] - 3.6, ys[:, None] - 1.0)
    occupancy.obstacle_hits[(ring > 0.45) & (ring < 0.7)] = 100
    occupancy._cache = None
    far_end = Viewpoint(5.2, 2.0, 0.0, "east", (0.0,), 0.35)
    result = navigator.go_to(far_end)
    assert not result.reached and result.look_from_here and "blocked" in result.reason
    # into the room (its bulk lies north-east of the robot), not back at the doorway
    assert abs(robot.pose().yaw - math.atan2(2.0 - 1.0, 4.5 - 3.6)) < 0.4, robot.pose().yaw
    assert "east" not in {u["room"] for u in navigator.unsearched()}
    looked = [e for e in events.events if e["kind"] == "look_from_here"]
    assert len(looked) == 1 and looked[0]["room"] == "east" and "blocked" in looked[0]["reason"]
    again = navigator.go_to(Viewpoint(5.2, 3.0, 0.0, "east", (0.0,), 0.35))
    assert not again.reached and not again.look_from_here

    west = Navigator(_TurningRobot(Pose2D(1.0, 1.0, 0.0)), _two_room_plan())
    west.occupancy.obstacle_hits[:, (xs > 2.6) & (xs < 2.9)] = 100
    west.occupancy._cache = None
    result = west.go_to(far_end)
    assert not result.reached and not result.look_from_here
    assert "east" in {u["room"] for u in west.unsearched()}


def test_heat_mapped_behind_the_robot_leaves_it_its_own_way_back():
    """The robot walked from the west room into the east one; then it mapped a fire 0.8 m from
    the doorway, whose keep-out now closes the doorway. It may go back along its own walked
    way (no nearer the fire than it already went), and say so; it may not cut through keep-out
    it never walked."""
    robot = _StandingRobot(Pose2D(4.5, 1.0, 0.0))
    robot.path = [{"estimate": [x, 1.0]} for x in np.arange(1.5, 4.51, 0.05)]
    navigator = Navigator(robot, _two_room_plan())
    occupancy = navigator.occupancy
    xs, ys = occupancy.cell_centres()
    occupancy.hot_hits[np.hypot(xs[None, :] - 3.4, ys[:, None] - 1.7) < 0.15] = 100
    occupancy._cache = None
    assert occupancy.grids()["heat"][occupancy.cells_of(np.array([3.0, 1.0]))[:2]].all()
    path = navigator.plan((4.5, 1.0), (1.5, 3.0))
    assert path is not None and navigator.last_plan_retraced
    assert np.hypot(path[-1][0] - 1.5, path[-1][1] - 3.0) < 0.1
    robot.path = [{"estimate": [x, 1.0]} for x in np.arange(3.8, 4.51, 0.05)]  # came another way
    assert navigator.plan((4.5, 1.0), (1.5, 3.0)) is None and not navigator.last_plan_retraced

    # an obstacle mapped beside the doorway after it walked through narrows the way below its
    # clearance: back along the walked way it fitted through, never through the plan's wall
    clear = Navigator(_StandingRobot(Pose2D(4.5, 1.0, 0.0)), _two_room_plan())
    clear.robot.path = [{"estimate": [x, 1.0]} for x in np.arange(1.5, 4.51, 0.05)]
    for y in (0.85, 1.15):  # 0.15 m either side of the walked line: no squeezing between them
        clear.occupancy.obstacle_hits[np.hypot(xs[None, :] - 3.15, ys[:, None] - y) < 0.04] = 50
    clear.occupancy._cache = None
    assert clear.occupancy.obstacles.any()
    path = clear.plan((4.5, 1.0), (1.5, 1.0))
    assert path is not None and clear.last_plan_retraced
    walls = clear.occupancy.walls
    row, col, _ = clear.occupancy.cells_of(path)
    assert not walls[row, col].any()


def test_its_way_back_may_leave_its_own_path_by_the_keep_outs_spare_cell():
    """The robot started 0.05 m inside where the keep-out of a fire it saw later now ends
    (seed 330, not tuned on: four rooms reported unsearched). Back along its own way it meets
    no free floor; a cell off that way (the keep-out is drawn one cell beyond the heat) it does.
    It does not cut through more keep-out than that."""
    from scipy import ndimage

    def navigator(start_x):
        robot = _StandingRobot(Pose2D(4.5, 1.0, 0.0))
        robot.path = [{"estimate": [x, 1.0]} for x in np.arange(start_x, 4.51, 0.05)]
        nav = Navigator(robot, _two_room_plan())
        xs, ys = nav.occupancy.cell_centres()
        nav.occupancy.hot_hits[np.hypot(xs[None, :] - 2.2, ys[:, None] - 1.5) < 0.15] = 100
        nav.occupancy._cache = None
        return nav

    nav = navigator(1.27)
    grids, walked = nav.occupancy.grids(), nav.walked_cells()
    own_way = grids["blocked_walls"] | (grids["blocked"] & ~walked)
    labels, _ = ndimage.label(~own_way)
    row, col, _ = nav.occupancy.cells_of(np.array([[4.5, 1.0], [0.6, 3.0]]))
    assert labels[row[0], col[0]] != labels[row[1], col[1]]  # its own way alone: no way out
    path = nav.plan((4.5, 1.0), (0.6, 3.0))
    assert path is not None and nav.last_plan_retraced
    assert np.hypot(*(path[-1] - (0.6, 3.0))) < 0.1
    r, c, _ = nav.occupancy.cells_of(path)
    in_heat = grids["heat"][r, c]
    off_line = np.hypot(path[in_heat, 1] - 1.0, np.minimum(0, path[in_heat, 0] - 1.27))
    assert in_heat.any() and off_line.max() <= 0.1 + 0.05 * math.sqrt(2) + 1e-9
    assert navigator(1.40).plan((4.5, 1.0), (0.6, 3.0)) is None  # 0.1 m more: no way out


def test_heat_only_the_walking_scans_mapped_is_reported_as_a_fire():
    """A wall heated by a fire behind it (no capture framed the flames) is in ``fires_found``,
    marked ``walking scans``, at its hottest cell with its peak; heat within 1 m of a fire a
    capture reported is that fire's surroundings, not a second fire."""
    from types import SimpleNamespace

    from firebot.mission.report import fires_found

    open_plan = _two_room_plan()
    open_plan["walls"] = open_plan["walls"][:4]
    occupancy = OccupancyMap(open_plan, NavigationConfig(heat_min_points=1))
    wall_face = _column(3.0, 3.9, 0.1, z=(0.1, 0.6))
    temperature = np.where(wall_face[:, 0] > 3.05, 140.0, 110.0).astype(np.float32)
    occupancy.add_scan(_scan_of(wall_face, temperature))
    floor_by_fire = _column(1.0, 1.0, 0.1, z=(0.1, 0.3))
    occupancy.add_scan(_scan_of(floor_by_fire, np.full(len(floor_by_fire), 300.0, np.float32)))
    sources = occupancy.heat_sources()
    assert len(sources) == 2
    hottest = max(sources, key=lambda source: source[1])
    assert hottest[1] == pytest.approx(300.0)
    wall = min(sources, key=lambda source: source[1])
    assert wall[1] == pytest.approx(140.0) and wall[0][0] > 3.0 and abs(wall[0][1] - 3.9) < 0.15

    captured = SimpleNamespace(position=np.array([1.3, 1.2, 0.3]), peak_c=650.0)
    fires = fires_found([captured], SimpleNamespace(occupancy=occupancy))
    assert [f["seen_by"] for f in fires] == ["capture", "walking scans"]
    assert fires[1]["peak_c"] == pytest.approx(140.0) and abs(fires[1]["position"][1] - 3.9) < 0.15
    assert fires_found([], SimpleNamespace(occupancy=OccupancyMap(open_plan, NavigationConfig()))) == []


class _StrandedThen:
    """A stand-in robot for ``Navigator.go_to``: stranded at (1.5, 2.0) facing +x, ending each
    stranded episode facing +y (re-learning and backing off turn a robot), ``times`` times,
    each recovered ``how``; then its walks arrive (``arrives``) or time out. Records the
    headings it is asked to face."""

    def __init__(self, how: str, times: int = 1, arrives: bool = False):
        self.scan_listeners, self.events, self.path, self.sim_time = [], None, [], 0.0
        self.stranded_count, self._pose, self.turned_to = 0, Pose2D(1.0, 2.0, 0.0), []
        self.how, self.times, self.arrives = how, times, arrives

    def pose(self) -> Pose2D:
        return self._pose

    def follow_path(self, path, stop_within_m, max_time_s, abort=None):
        from firebot.mission.robot import WalkResult

        self.sim_time += 5.0
        if self.stranded_count < self.times:
            self.stranded_count += 1
            self._pose = Pose2D(1.4, 2.0, math.pi / 2)
            return WalkResult(False, "stranded", 5.0, (1.5, 2.0), self.how, 0.0)
        if not self.arrives:
            return WalkResult(False, "timeout", 5.0)
        self._pose = Pose2D(*path[-1], 0.3)
        return WalkResult(True)

    def turn_to(self, yaw, tolerance_rad=0.08, max_time_s=20.0):
        self.turned_to.append(yaw)


def test_the_obstacle_that_stranded_the_robot_is_blocked_ahead_of_where_it_faced_then():
    """The stranding's obstacle lies ahead along the heading the robot had when the stuck monitor
    fired, not along the one it has after re-learning and backing off (seed 7: turned 1.3 rad
    by then, it marked a free spot and walked into the same table leg six times)."""
    from firebot.mission.navigation import Viewpoint

    robot = _StrandedThen("backed off")
    navigator = Navigator(robot, _two_room_plan(), NavigationConfig(max_replans=1))
    navigator.go_to(Viewpoint(4.5, 2.0, 0.0, "east", (0.0,), 0.35))
    occupancy = navigator.occupancy
    assert occupancy.virtual.any()
    rows, cols = np.nonzero(occupancy.virtual)
    xs, ys = occupancy.cell_centres()
    centre = np.array([xs[cols].mean(), ys[rows].mean()])
    assert np.hypot(*(centre - (1.8, 2.0))) < 0.05, centre  # 0.3 m ahead along +x


def test_stranded_twice_in_one_place_blocks_it_even_when_relearning_freed_the_robot():
    """Freed by re-learning, the robot walks the tripod again and may stick at the same spot
    (seed 7 with the packaged faces: eight times in one gap). The first stranding there leaves
    the map alone; a second within ``stuck_repeat_m`` blocks the obstacle ahead. Arrived, the
    robot faces the viewpoint's heading, not the heading it had when stranded."""
    from firebot.mission.navigation import Viewpoint

    robot = _StrandedThen("re-learned", times=2, arrives=True)
    navigator = Navigator(robot, _two_room_plan(), NavigationConfig(max_replans=3))
    marks = []
    original = navigator.occupancy.mark_blocked
    navigator.occupancy.mark_blocked = lambda xy, r: (marks.append((robot.stranded_count, tuple(xy))), original(xy, r))
    result = navigator.go_to(Viewpoint(4.5, 2.0, 1.2, "east", (0.0,), 0.35))
    assert result.reached
    assert [count for count, _ in marks] == [2]  # the second stranding, not the first
    assert np.allclose(marks[0][1], (1.8, 2.0))
    assert robot.turned_to == [1.2]


def test_stranded_again_and_again_at_one_stretch_with_relearning_failing_the_robot_is_trapped():
    """Dense seed 8: stranded 99 times along 2 m of corridor, re-learning failing and the robot
    backing off each time, for 3,385 s of sim time. Stranded ``stranded_trapped_after`` times so
    within ``stranded_trap_radius_m``, it is trapped: the goal fails with the reason, and later
    ones at once. One stranding fewer and then arriving, or freed by re-learning each time, it
    goes on."""
    from firebot.mission.events import EventLog
    from firebot.mission.navigation import Viewpoint

    config = NavigationConfig(max_replans=40)
    goal = Viewpoint(4.5, 2.0, 0.0, "east", (0.0,), 0.35)
    robot, events = _StrandedThen("backed off", times=50), EventLog(None)
    navigator = Navigator(robot, _two_room_plan(), config, events=events)
    result = navigator.go_to(goal)
    assert not result.reached and result.reason.startswith("the robot is trapped near (1.50, 2.00)")
    assert robot.stranded_count == config.stranded_trapped_after and navigator.trapped == result.reason
    assert [e["kind"] for e in events.events].count("trapped") == 1
    later = navigator.go_to(Viewpoint(4.5, 3.0, 0.0, "east", (0.0,), 0.35))
    assert not later.reached and later.reason == result.reason

    robot = _StrandedThen("backed off", times=config.stranded_trapped_after - 1, arrives=True)
    navigator = Navigator(robot, _two_room_plan(), config)
    assert navigator.go_to(goal).reached and navigator.trapped is None
    robot = _StrandedThen("re-learned", times=config.stranded_trapped_after + 2, arrives=True)
    navigator = Navigator(robot, _two_room_plan(), config)
    assert navigator.go_to(goal).reached and navigator.trapped is None


class _Wedged(_StrandedThen):
    """A stand-in robot wedged at (1.0, 2.0): every walk stalls there (``no progress``) until
    it has been freed ``frees_out`` times (None: never), then its walks arrive. Records its
    frees."""

    def __init__(self, frees_out: int | None = None):
        super().__init__("backed off", times=0)
        self.frees_out, self.freed = frees_out, []

    def follow_path(self, path, stop_within_m, max_time_s, abort=None):
        from firebot.mission.robot import WalkResult

        self.sim_time += 20.0
        if self.frees_out is None or len(self.freed) < self.frees_out:
            return WalkResult(False, "no progress", 20.0, stuck_at=(1.0 + 0.01 * len(self.freed), 2.0))
        self._pose = Pose2D(*path[-1], 0.0)
        return WalkResult(True)

    def free_itself(self, cause: str):
        self.freed.append(cause)


def test_walks_stalling_twice_on_one_spot_free_the_robot_and_a_robot_that_stays_wedged_is_trapped():
    """Two walks in a row that stall on one spot set the re-learning monitor to free the robot
    (the stuck monitor, which turning resets, never fired: dense seed 1 stood 2,400 s so). Freed
    and then arriving, the goal is reached. Freed ``trapped_after`` times and still stalling
    there, the robot is trapped: that goal and every later one fail at once with the reason,
    and the room of a first viewpoint is reported unsearched with it."""
    from firebot.mission.events import EventLog
    from firebot.mission.navigation import Viewpoint

    robot = _Wedged(frees_out=1)
    navigator = Navigator(robot, _two_room_plan(), NavigationConfig(max_replans=6))
    assert navigator.go_to(Viewpoint(4.5, 2.0, 0.0, "east", (0.0,), 0.35)).reached
    assert robot.freed == ["no progress twice at one spot"] and navigator.trapped is None

    robot, events = _Wedged(), EventLog(None)
    config = NavigationConfig(max_replans=20)
    navigator = Navigator(robot, _two_room_plan(), config, events=events)
    result = navigator.go_to(Viewpoint(4.5, 2.0, 0.0, "east", (0.0,), 0.35))
    assert not result.reached and result.reason.startswith("the robot is trapped at (1.0")
    assert len(robot.freed) == config.trapped_after and navigator.trapped == result.reason
    assert robot.sim_time == pytest.approx(20.0 * 2 * (config.trapped_after + 1))
    assert [e["kind"] for e in events.events].count("trapped") == 1
    walked = robot.sim_time
    later = navigator.go_to(Viewpoint(4.5, 3.0, 0.0, "east", (0.0,), 0.35))
    assert not later.reached and later.reason == result.reason and robot.sim_time == walked
    assert {u["room"]: u["reason"] for u in navigator.unsearched()}.get("east") == result.reason


def test_a_room_closed_by_a_fire_inside_its_door_is_looked_into_through_the_doorway():
    """A 600 °C fire 0.6 m inside the east room, beside its doorway: the 1 m keep-out closes the
    doorway, so the room cannot be entered. From the west room the robot can still look in
    through the gap: the nearest free spot on the door's normal (0.8 m out), facing east.
    With the fire beside the doorway on the robot's side, the first spot free of its keep-out is
    farther out; with it in the gap, nothing is seen through the flames. Reaching
    that spot leaves the room unsearched in the report, with where it was looked into from;
    failing it changes nothing."""
    from firebot.mission.navigation import Viewpoint

    def closed_by(fire_xy) -> Navigator:
        navigator = Navigator(_TurningRobot(Pose2D(1.0, 3.0, 0.0)), _two_room_plan(),
                              NavigationConfig(heat_min_points=1))  # fmt: skip
        fire = _column(*fire_xy, 0.15, z=(0.1, 0.5))
        navigator.occupancy.add_scan(_scan_of(fire, np.full(len(fire), 600.0, np.float32)))
        return navigator

    navigator = closed_by((3.6, 1.4))
    assert navigator.plan((1.0, 3.0), (3.75, 1.0)) is None or np.hypot(
        *(navigator.plan((1.0, 3.0), (3.75, 1.0))[-1] - (3.75, 1.0))) > 0.3  # fmt: skip
    vp = navigator.doorway_viewpoint("east")
    assert vp is not None and vp.through_door and vp.room == "east"
    assert abs(vp.x - 2.2) < 0.06 and abs(vp.y - 1.0) < 0.06 and abs(vp.yaw) < 0.05
    farther = closed_by((2.6, 1.5)).doorway_viewpoint("east")  # its keep-out covers the near spots
    assert farther is not None and abs(farther.y - 1.0) < 0.35
    assert 1.0 <= 3.0 - farther.x <= 1.8  # past the keep-out, still on the line through the gap
    assert closed_by((3.0, 1.0)).doorway_viewpoint("east") is None  # flames in the gap hide the room
    assert navigator.doorway_viewpoint("no such room") is None

    # standing on that spot: go_to reaches it at once, and the room is still not searched
    there = Navigator(_TurningRobot(Pose2D(vp.x, vp.y, 0.0)), _two_room_plan())
    assert there.go_to(vp).reached
    (row,) = [u for u in there.unsearched() if u["room"] == "east"]
    assert row["looked_in_from"] == [round(vp.x, 3), round(vp.y, 3)]
    assert "west" in {u["room"] for u in there.unsearched()}  # nor is the room it stood in
    # failing it (walled off on the map) leaves the room's status as it was
    walled = Navigator(_TurningRobot(Pose2D(1.0, 3.0, 0.0)), _two_room_plan())
    xs, _ = walled.occupancy.cell_centres()
    walled.occupancy.obstacle_hits[:, (xs > 1.5) & (xs < 1.8)] = 100
    walled.occupancy._cache = None
    assert walled.doorway_viewpoint("east") is None
    result = walled.go_to(Viewpoint(vp.x, vp.y, vp.yaw, "east", (0.0,), 0.35, through_door=True))
    assert not result.reached and "east" not in walled.room_status


def test_standing_in_a_keep_out_with_a_pocket_beside_it_the_robot_leaves_towards_its_goal():
    """Seed 148: the robot walked up to a room's doorway before the fire inside came into view.
    A fire 0.8 m inside the west room, north of its doorway, puts the robot (0.5 m from the
    door) and the doorway in its 1 m keep-out; the nearest free floor is a pocket of the west
    room's south wall with no way on. The plan
    leaves the keep-out by the short way through the doorway to the east room, and the abort
    check lets it walk those cells. Standing outside the keep-out, it never crosses it."""
    config = NavigationConfig(heat_min_points=1)
    navigator = Navigator(_StandingRobot(Pose2D(2.6, 0.7, 0.0)), _two_room_plan(), config)
    fire = _column(2.3, 1.6, 0.15, z=(0.1, 0.5))
    navigator.occupancy.add_scan(_scan_of(fire, np.full(len(fire), 600.0, np.float32)))
    grids = navigator.occupancy.grids()
    row, col, _ = navigator.occupancy.cells_of(np.array([[2.6, 0.7], [3.0, 1.0]]))
    assert grids["heat"][row, col].all()  # the robot and the doorway both lie in the keep-out

    path = navigator.plan((2.6, 0.7), (4.5, 1.0))
    assert path is not None and np.hypot(*(path[-1] - (4.5, 1.0))) < 0.1
    r, c, _ = navigator.occupancy.cells_of(path)
    in_heat = grids["heat"][r, c]
    assert in_heat[0] and not in_heat[-1]
    last_in_heat = int(np.nonzero(in_heat)[0].max())
    assert not in_heat[last_in_heat + 1 :].any()  # once out, it stays out
    assert np.hypot(*(path[last_in_heat] - (2.6, 0.7))) < config.heat_keepout_m + 0.8
    assert path[last_in_heat + 1, 0] > 3.0  # out into the east room, not into the pocket
    navigator.planned_path = path
    assert navigator._path_blocked(navigator.robot) is None

    outside = Navigator(_StandingRobot(Pose2D(1.0, 3.3, 0.0)), _two_room_plan(), config)
    outside.occupancy.add_scan(_scan_of(fire, np.full(len(fire), 600.0, np.float32)))
    assert outside.plan((1.0, 3.3), (4.5, 1.0)) is None


def test_heat_read_inside_a_wall_is_its_near_face_and_its_keep_out_stops_there():
    """Seed 159: a fire beside the corridor heated its wall's room face; the readings, placed up
    to 0.1 m into the wall, kept the robot 1 m from there and closed the corridor. A hot
    reading inside a wall of the plan is the face the camera sees: seen from the east room,
    the middle wall's hot points are mapped on its east face, and the keep-out leaves the west
    room's floor 1 m from that face free. Points off the walls are mapped where they are."""
    config = NavigationConfig(heat_min_points=1)
    occupancy = OccupancyMap(_two_room_plan(), config)
    ys = np.arange(2.0, 3.0, 0.02)
    wall_points = np.c_[np.full_like(ys, 2.99), ys, np.full_like(ys, 0.4)]  # inside x 2.94-3.06
    camera = Pose2D(4.5, 2.5, 0.0)
    level = wall_points - [camera.x, camera.y, 0.0]
    occupancy.add_scan(Scan(0.0, camera, level.astype(np.float32), np.full(len(ys), 300.0, np.float32)))
    xs, _ = occupancy.cell_centres()
    hot_cols = np.nonzero(occupancy.hot.any(axis=0))[0]
    assert hot_cols.size and xs[hot_cols].min() > 3.0, xs[hot_cols]  # on the east face
    row, col, _ = occupancy.cells_of(np.array([[1.95, 2.5], [2.2, 2.5]]))
    heat = occupancy.grids()["heat"]
    assert not heat[row[0], col[0]] and heat[row[1], col[1]]

    off_wall = OccupancyMap(_two_room_plan(), config)
    free_points = wall_points + [1.0, 0.0, 0.0]  # at x 3.99, in the east room
    off_wall.add_scan(Scan(0.0, camera, (free_points - [camera.x, camera.y, 0.0]).astype(np.float32),
                           np.full(len(ys), 300.0, np.float32)))  # fmt: skip
    cols = np.nonzero(off_wall.hot.any(axis=0))[0]
    assert np.allclose(xs[cols].mean(), 3.99, atol=0.05)


def test_navigation_config_errors_are_clear():
    with pytest.raises(ValueError, match="stranded_trap_radius_m"):
        NavigationConfig(stranded_trap_radius_m=0.0)
    with pytest.raises(ValueError, match="stranded_trapped_after"):
        NavigationConfig(stranded_trapped_after=0)
