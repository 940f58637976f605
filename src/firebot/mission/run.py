"""One rescue mission: walk to each viewpoint, look around, track survivors, write the report.

:func:`run_mission` builds the seeded building, puts the :class:`~firebot.mission.robot.Robot` at
the start, asks the :class:`~firebot.mission.navigation.Navigator` for viewpoints that cover every
room, and at each one pans the head over the viewpoint's pans: ``n_frames`` frame sets per
direction → :class:`~firebot.mission.perception.Perception` → :class:`SurvivorTracker`. Every
step goes to ``events.jsonl`` (:class:`~firebot.mission.events.EventLog`).

Whatever happens in the loop (the end, Ctrl-C, a crash), the ``finally`` writes ``results.json``,
``report.html`` and ``view.gif`` for what was done, with ``complete`` false unless the loop ran
to the end; then the exception goes on (the CLI turns Ctrl-C into exit code 130).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from firebot.mission.events import EventLog
from firebot.mission.perception import Perception, PerceptionConfig, SurvivorTracker

RUN_MARKERS = ("results.json", "events.jsonl", "report.html")
"""Files that mark a folder as holding an earlier run."""


@dataclass(frozen=True)
class MissionConfig:
    """One mission. Defaults are what ``firebot mission`` and ``make demo`` run."""

    seed: int = 0
    """Seeds the building and the robot's sensor noise."""
    smoke: str = "light"
    """``none`` | ``light`` | ``dense`` (issue 13's acceptance runs at ``light``)."""
    oracle_pose: bool = False
    """Use the simulator's true pose instead of the robot's own estimate (for comparison)."""
    n_frames: int = 2
    """Frame sets per head direction for the temporal Kalman filter (the head holds still)."""
    max_viewpoints: int | None = None
    """Stop after this many viewpoints (None: all the navigator plans); for quick runs and tests."""
    variants: bool = False
    """Also run the CNN on the visible and thermal images alone (the benchmark's variant rows)."""
    thermal_cue: bool = True
    """Find people by the thermal skin-region cue as well as by CNN faces. False: the paper's
    method alone, faces on the fused frame at skin temperature (``Perception``'s docstring); the
    benchmark's "fused" mission."""
    gif_frames: int = 48
    """At most this many views in ``view.gif``."""
    progress: bool = True
    """tqdm progress bar on stderr."""
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)

    def __post_init__(self) -> None:
        from firebot.seeding import check_seed
        from firebot.sim.smoke import check_smoke_level

        check_seed(self.seed)
        check_smoke_level(self.smoke)
        if self.n_frames < 1:
            raise ValueError(f"n_frames must be >= 1, got {self.n_frames}")
        if self.max_viewpoints is not None and self.max_viewpoints < 0:
            raise ValueError(f"max_viewpoints must be >= 0 or None, got {self.max_viewpoints}")


def check_out_dir(out: str | Path, overwrite: bool) -> Path:
    """The output folder, created; refuses one that holds an earlier run unless ``overwrite``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"output path {str(out)!r} is a file; give a folder to write into")
    earlier = [name for name in RUN_MARKERS if (out / name).exists()]
    if earlier and not overwrite:
        raise FileExistsError(
            f"output folder {str(out)!r} holds an earlier run ({', '.join(earlier)}); "
            "pass --overwrite to replace it or choose another --out"
        )
    out.mkdir(parents=True, exist_ok=True)
    for name in (*RUN_MARKERS, "view.gif"):
        (out / name).unlink(missing_ok=True)
    return out


@dataclass
class MissionState:
    """Everything the report needs, filled in as the mission goes."""

    config: MissionConfig
    building: object = None
    robot: object = None
    navigator: object = None
    tracker: SurvivorTracker | None = None
    events: EventLog | None = None
    views: int = 0
    viewpoints_planned: int = 0
    viewpoints_visited: list = field(default_factory=list)
    """(index, room, reached, reason, x, y, yaw) per viewpoint tried."""
    key_frames: dict = field(default_factory=dict)
    """track id → {rgb, thermal, fused, boxes, viewpoint, pan}: the view that confirmed it."""
    gif: list = field(default_factory=list)
    variant_views: list = field(default_factory=list)
    """Per view, per variant: the person observations (benchmark)."""
    relooks: list = field(default_factory=list)
    relook_spots: dict = field(default_factory=dict)
    """track id → stand-points already tried (a failed one is not tried again)."""
    """One row per second look: track, target, stand-point, reached, reason, what it saw."""
    timing: dict = field(default_factory=lambda: {"fusion": 0.0, "detection": 0.0})
    complete: bool = False
    error: str | None = None
    wall_start: float = field(default_factory=time.perf_counter)


def _default_robot(building, config: MissionConfig, events: EventLog):
    from firebot.mission.robot import Robot

    return Robot(building, seed=config.seed, oracle_pose=config.oracle_pose, events=events)


def _default_navigator(robot, building, events: EventLog):
    try:
        from firebot.mission.navigation import Navigator
    except ImportError as error:  # the navigation module is written alongside this one
        raise RuntimeError(
            f"firebot.mission.navigation is not available ({error}); the mission needs the "
            "Navigator to plan viewpoints"
        ) from error
    return Navigator(robot, building.floor_plan(), events=events)


def run_mission(
    config: MissionConfig,
    out_dir: str | Path,
    faces=None,
    overwrite: bool = False,
    robot_factory=None,
    navigator_factory=None,
    detector=None,
) -> dict:
    """Run one mission and write its folder; returns results.json's content.

    ``faces``: a ``FaceCatalog`` (None: the default catalog). ``robot_factory(building, config,
    events)`` and ``navigator_factory(robot, building, events)`` replace the real robot and
    navigator (tests use small stand-ins with the same interface).
    """
    from firebot.mission.report import write_outputs
    from firebot.sim.building import BuildingConfig, build_building

    out = check_out_dir(out_dir, overwrite)
    state = MissionState(config)
    state.events = EventLog(out / "events.jsonl")
    raised: BaseException | None = None
    try:
        state.building = build_building(BuildingConfig(seed=config.seed, smoke=config.smoke),
                                        faces=faces)  # fmt: skip
        state.events.emit("start", 0.0, seed=config.seed, smoke=config.smoke,
                          oracle_pose=config.oracle_pose, n_frames=config.n_frames)  # fmt: skip
        state.robot = (robot_factory or _default_robot)(state.building, config, state.events)
        state.navigator = (navigator_factory or _default_navigator)(
            state.robot, state.building, state.events
        )
        _loop(state, detector)
        state.complete = True
    except BaseException as error:  # noqa: BLE001 -- written up below, then raised again
        raised = error
        state.error = f"{type(error).__name__}: {error}"
    finally:
        try:
            results = write_outputs(state, out)
        finally:
            state.events.close()
            for part in (state.robot,):
                close = getattr(part, "close", None)
                if callable(close):
                    close()
    if raised is not None:
        raise raised
    return results


def _loop(state: MissionState, detector) -> None:
    from tqdm import tqdm

    config, robot, nav = state.config, state.robot, state.navigator
    perception = Perception(detector, config.perception, variants=config.variants,
                            thermal_cue=config.thermal_cue)  # fmt: skip
    state.tracker = SurvivorTracker(config.perception)
    state.tracker.set_walls(getattr(nav, "floor_plan", None))
    viewpoints = list(nav.viewpoints())
    if config.max_viewpoints is not None:
        viewpoints = viewpoints[: config.max_viewpoints]
    state.viewpoints_planned = len(viewpoints)
    total_views = sum(len(vp.pans) for vp in viewpoints)
    gif_every = max(1, int(np.ceil(total_views / max(1, config.gif_frames))))
    bar = tqdm(total=len(viewpoints), desc=f"mission seed {config.seed}", unit="viewpoint",
               file=sys.stderr, disable=not config.progress, leave=False)  # fmt: skip
    try:
        for index, vp in enumerate(viewpoints):
            result = nav.go_to(vp)
            reached, reason = bool(result.reached), getattr(result, "reason", None)
            pose = robot.pose()
            state.viewpoints_visited.append(
                {"index": index, "room": vp.room, "reached": reached, "reason": reason,
                 "x": round(float(vp.x), 3), "y": round(float(vp.y), 3)}  # fmt: skip
            )
            state.events.emit("viewpoint", robot.sim_time, index=index, room=vp.room,
                              reached=reached, reason=reason, target=[vp.x, vp.y, vp.yaw],
                              estimate=[pose.x, pose.y, pose.yaw])  # fmt: skip
            bar.update(1)
            if not reached and not getattr(result, "look_from_here", False):
                if not vp.follow_up and not any(w.room == vp.room and not w.follow_up
                                                for w in viewpoints[index + 1 :]):  # fmt: skip
                    _look_through_door(state, perception, index, vp.room, gif_every)
                continue
            for pan in vp.pans:
                _look(state, perception, index, float(pan), float(vp.tilt), gif_every)
            _look_back(state, perception, index, vp, gif_every)
            _relook(state, perception, vp.room, gif_every)
            bar.set_postfix(survivors=len(state.tracker.survivors()))
        occupancy = getattr(nav, "occupancy", None)
        if occupancy is not None:
            state.tracker.set_heat_sources(_heat_sources(occupancy))
        for track, why in state.tracker.vetoed():
            state.events.emit("reject", robot.sim_time, track=track.id, cue="thermal",
                              what="heated_surface", reason=why,
                              position=np.round(track.position, 3))  # fmt: skip
    finally:
        bar.close()


def _look(state: MissionState, perception: Perception, index: int, pan: float, tilt: float,
          gif_every: int):  # fmt: skip
    """One still look: capture, perceive, track, log."""
    config, robot, tracker = state.config, state.robot, state.tracker
    frames = robot.capture(pan, tilt, config.n_frames)
    camera_pose = _camera_pose(robot, frames[-1])
    view = perception.look(frames, robot.true_pose(), robot.pose(), None, index, pan, camera_pose)
    for part, seconds in view.timing.items():
        state.timing[part] = state.timing.get(part, 0.0) + seconds
    changes = tracker.add(view.observations)
    _record(state, view, changes, robot.sim_time)
    if config.variants:
        state.variant_views.append(_variants(perception, view, frames[-1], camera_pose))
    if state.views % gif_every == 0 and len(state.gif) < config.gif_frames:
        state.gif.append(_gif_frame(view))
    state.views += 1
    look_up = config.perception.look_up_tilt_rad
    why = look_up_reason(view.observations, tilt, look_up)
    if why:
        state.events.emit("look_up", robot.sim_time, viewpoint=index, pan=round(pan, 4),
                          tilt=round(look_up, 4), reason=why)  # fmt: skip
        _look(state, perception, index, pan, look_up, gif_every)
    return view


def look_up_reason(observations, tilt: float, look_up_tilt: float) -> str | None:
    """Why the head should look again at ``look_up_tilt`` after a look at ``tilt`` (None: no
    need): a person region, or a small warm shape, touches the top of the view. The small shape
    may be a sitting body's lap (seed 179, a building not tuned on: a survivor against a wall
    1.5 m off, 0.28 m of her in view). Not again once the head looks that high."""
    if tilt <= look_up_tilt + 0.05:
        return None
    cut = [o for o in observations if o.cut_top and (o.verdict == "person" or o.kind == "small_warm")]
    if not cut:
        return None
    what = "a person region" if any(o.verdict == "person" for o in cut) else "a small warm shape"
    return f"{what} touches the top of the view"


def _look_back(state: MissionState, perception: Perception, index: int, vp, gif_every: int):
    """One more look, the body turned, at unseen floor of the room the pans could not see
    (``Navigator.look_back_yaw``)."""
    nav, robot = state.navigator, state.robot
    finder = getattr(nav, "look_back_yaw", None)
    yaw = finder(vp.room, vp.pans) if callable(finder) else None
    if yaw is None:
        return
    state.events.emit("look_back", robot.sim_time, viewpoint=index, room=vp.room,
                      yaw=round(yaw, 4), reason="unseen floor of the room behind the pans")  # fmt: skip
    turned = robot.turn_to(yaw)
    if not turned.reached:
        return
    _look(state, perception, LOOK_BACK_VIEWPOINT_BASE + index, 0.0, float(vp.tilt), gif_every)


def _look_through_door(state: MissionState, perception: Perception, index: int, room: str,
                       gif_every: int) -> None:  # fmt: skip
    """A room the robot could not enter, after its last viewpoint failed: look into it from
    outside a doorway (``Navigator.doorway_viewpoint``). The room stays unsearched in the report
    (with where it was looked into from); what the look sees is tracked like any other view."""
    nav, robot = state.navigator, state.robot
    finder = getattr(nav, "doorway_viewpoint", None)
    status = getattr(nav, "room_status", {}).get(room)
    if not callable(finder) or status == "searched" or room in getattr(nav, "looked_through_door", {}):
        return
    vp = finder(room)
    if vp is None:
        state.events.emit("look_through_door", robot.sim_time, room=room, reached=False,
                          reason="no free, reachable spot outside its doorways sees through the gap")  # fmt: skip
        return
    state.events.emit("look_through_door", robot.sim_time, room=room, status="going",
                      target=[round(vp.x, 3), round(vp.y, 3), round(vp.yaw, 4)])  # fmt: skip
    result = nav.go_to(vp)
    if not result.reached:
        state.events.emit("look_through_door", robot.sim_time, room=room, reached=False,
                          reason=getattr(result, "reason", None))  # fmt: skip
        return
    state.events.emit("look_through_door", robot.sim_time, room=room, reached=True,
                      pose=robot.pose().as_dict())  # fmt: skip
    for pan in vp.pans:
        _look(state, perception, DOOR_VIEWPOINT_BASE + index, float(pan), float(vp.tilt), gif_every)
    _relook(state, perception, room, gif_every)


DOOR_VIEWPOINT_BASE = 3000
"""Looks through a doorway into a room that could not be entered get indices from here."""


LOOK_BACK_VIEWPOINT_BASE = 2000
"""Look-backs get viewpoint indices from here: another direction than the viewpoint's own pans."""


RELOOK_VIEWPOINT_BASE = 1000
"""Second looks get viewpoint indices from here (a direction of their own for the tracker)."""
RELOOK_ANGLES_DEG = (60.0, -60.0, 100.0, -100.0, 35.0, -35.0, 150.0, -150.0, 20.0, -20.0, 0.0)
"""Directions tried for a second look, relative to the first look's bearing from the candidate
(0 last: from nearer along the first line of sight, still another viewpoint)."""


def relook_viewpoint(track, occupancy, config: PerceptionConfig, room: str,
                     tried=(), tilt_camera_height_m: float = 0.43, reachable=None):  # fmt: skip
    """A stand-point for a second look at ``track``: ``relook_distance_m`` from it, in another
    direction than the first look's, on a free cell of the robot's own map, with no plan wall
    and no mapped obstacle on the sight line (except next to the candidate: it is an obstacle
    itself). Returns (a ``Viewpoint`` facing the candidate, head tilted at its expected height,
    or None; how many spots failed each check). Uses only what the robot has mapped and the floor plan.
    ``reachable(spot)``: whether the robot can plan a path there on its map (None: not checked).
    When no spot at that distance will do, a candidate placed by depth is tried from
    ``relook_far_m`` away (:func:`_far_stand_point`), away from where it was seen."""
    from firebot.mission.navigation import Viewpoint

    target = np.asarray(track.position[:2], float)
    hint = track.verdict != "person"  # a small warm shape: the rest of a body may be beside it
    seen_from = [o.camera_xy for o in track.observations if hint or o.verdict == "person"]
    first = np.asarray(seen_from[0] if seen_from else target + (1.0, 0.0), float)
    if not np.all(np.isfinite(first)):
        first = target + np.array([1.0, 0.0])
    bearing = math.atan2(first[1] - target[1], first[0] - target[0])
    distance = config.relook_distance_m if track.has_depth or hint else config.relook_distance_no_depth_m
    grids = occupancy.grids()
    blocked, walls = grids["blocked"], occupancy.walls
    solid = occupancy.walls | occupancy.obstacles
    misses = {"tried": 0, "outside": 0, "blocked": 0, "wall": 0, "obstacle": 0, "unreachable": 0}
    tried = np.asarray(tried, float).reshape(-1, 2)
    aim_higher = hint or getattr(track, "only_cut_off", False)  # a sitting head is at 0.8 m
    height = config.relook_aim_height_m + (0.3 if aim_higher else 0.0)

    def facing(spot) -> Viewpoint:
        yaw = math.atan2(target[1] - spot[1], target[0] - spot[0])
        radius = float(np.hypot(*(target - spot)))
        tilt = float(np.clip(math.atan2(tilt_camera_height_m - height, radius), 0.0, 0.6))
        return Viewpoint(float(spot[0]), float(spot[1]), yaw, room, (0.0,), tilt)

    for angle in RELOOK_ANGLES_DEG:
        for scale in (1.0, 1.3, 0.8):
            a = bearing + math.radians(angle)
            spot = target + scale * distance * np.array([math.cos(a), math.sin(a)])
            if len(tried) and np.hypot(*(tried - spot).T).min() < 0.4:
                misses["tried"] += 1
                continue
            row, col, inside = occupancy.cells_of(spot)
            if not inside[0]:
                misses["outside"] += 1
                continue
            if blocked[row[0], col[0]]:
                misses["blocked"] += 1
                continue
            # the sight line: no plan wall, and no mapped obstacle on its first part (the
            # candidate is an obstacle itself, up to a body length from its head)
            lr, lc, lin, along = occupancy.cells_along(spot, target)
            length = float(along[-1])
            if not lin.all() or walls[lr[along < length - 0.1], lc[along < length - 0.1]].any():
                misses["wall"] += 1
                continue
            before = along < 0.5 * length
            if solid[lr[before], lc[before]].any():
                misses["obstacle"] += 1
                continue
            if reachable is not None and not reachable(spot):
                misses["unreachable"] += 1
                continue
            return facing(spot), misses
    if track.has_depth and not hint:
        seen_from = np.asarray([xy for xy in seen_from if np.all(np.isfinite(xy))], float).reshape(-1, 2)
        spot = _far_stand_point(occupancy, config, target, bearing, np.vstack([tried, seen_from]),
                                reachable, misses)  # fmt: skip
        if spot is not None:
            return facing(spot), misses
    return None, misses


FAR_STAND_CHECKED = 12
"""Far stand-points (best first) whose path the robot plans before it gives up."""


def _far_stand_point(occupancy, config: PerceptionConfig, target, bearing: float, taken,
                     reachable, misses: dict):  # fmt: skip
    """The best free cell ``relook_far_m`` from ``target``, 0.5 m or more from every spot in
    ``taken`` (where it was seen from, stand-points tried), with no plan wall on the sight line
    and no mapped obstacle on it short of the last ``relook_far_clear_m``, that the robot can
    reach: nearest first, a wider angle to the first look's ``bearing`` first among equals.
    None when there is none; ``misses`` counts the far cells that failed, by check."""
    near_m, far_m = config.relook_far_m
    xs, ys = occupancy.cell_centres()
    stride = max(1, int(round(0.2 / (xs[1] - xs[0]))))
    gx, gy = np.meshgrid(xs[::stride], ys[::stride])
    spots = np.stack([gx.ravel(), gy.ravel()], axis=1)
    radius = np.hypot(*(spots - target).T)
    ring = (radius >= near_m) & (radius <= far_m)
    spots, radius = spots[ring], radius[ring]
    if len(taken):
        away = np.hypot(*(spots[:, None, :] - taken[None, :, :]).transpose(2, 0, 1)).min(axis=1) >= 0.5
        misses["tried"] += int((~away).sum())
        spots, radius = spots[away], radius[away]
    grids = occupancy.grids()
    row, col, inside = occupancy.cells_of(spots)
    free = inside & ~grids["blocked"][row, col]
    misses["blocked"] += int((~free).sum())
    spots, radius = spots[free], radius[free]
    if not len(spots):
        return None
    # every sight line at once: samples every half cell from the spot to the target
    lr, lc, lin, along = occupancy.sight_lines(spots, target, int(far_m / (0.5 * (xs[1] - xs[0]))))
    wall_hit = (occupancy.walls[lr, lc] & lin & (along < radius[:, None] - 0.1)).any(axis=1) | ~lin.all(axis=1)
    solid = occupancy.walls | occupancy.obstacles
    obstacle_hit = (solid[lr, lc] & lin & (along < radius[:, None] - config.relook_far_clear_m)).any(axis=1)
    misses["wall"] += int(wall_hit.sum())
    misses["obstacle"] += int((obstacle_hit & ~wall_hit).sum())
    clear = ~wall_hit & ~obstacle_hit
    spots, radius = spots[clear], radius[clear]
    turn = np.abs(np.remainder(np.arctan2(*(spots - target).T[::-1]) - bearing + np.pi, 2 * np.pi) - np.pi)
    order = np.argsort(radius - np.minimum(turn, math.radians(60.0)), kind="stable")
    for k in order[:FAR_STAND_CHECKED]:
        if reachable is None or reachable(spots[k]):
            return spots[k]
        misses["unreachable"] += 1
    return None


def _reachable_from(nav, robot):
    """``spot → bool``: a path on the robot's map from where it stands ends within 0.3 m of the
    spot (None for a navigator that cannot plan)."""
    plan = getattr(nav, "plan", None)
    if not callable(plan):
        return None
    pose = robot.pose()
    start = np.array([pose.x, pose.y])

    def reachable(spot) -> bool:
        path = plan(start, spot)
        return path is not None and float(np.hypot(*(path[-1] - spot))) <= 0.3

    return reachable


def _heat_sources(occupancy) -> np.ndarray:
    """(N, 2) centres of the cells the robot's map holds as hot (above the navigator's threshold)."""
    hot = getattr(occupancy, "hot", None)
    if hot is None or not np.any(hot):
        return np.zeros((0, 2))
    rows, cols = np.nonzero(hot)
    xs, ys = occupancy.cell_centres()
    return np.stack([xs[cols], ys[rows]], axis=1)


def relooks_spent(relooks: list[dict], hint: bool) -> int:
    """How many of the mission's second looks (``hint``: at small warm shapes) are spent: those
    that set out for a stand-point. A try that found no stand-point cost no walking, so it
    spends none of the budget (seed 0 in dense smoke: two such tries at one candidate left three
    person tracks with no second look)."""
    return sum(1 for r in relooks if bool(r.get("hint")) == hint and "stand" in r)


def _relook(state: MissionState, perception: Perception, room: str, gif_every: int) -> None:
    """Second looks at the candidates seen from one direction only, within the mission's budget."""
    cfg, tracker, nav, robot = state.config.perception, state.tracker, state.navigator, state.robot
    occupancy = getattr(nav, "occupancy", None)
    if occupancy is None:  # a navigator without a map (test stand-ins): no second looks
        return
    tried = state.relook_spots
    tracker.set_heat_sources(_heat_sources(occupancy))
    while True:
        hints_used = relooks_spent(state.relooks, hint=True)
        candidates, hint = [], False
        if relooks_spent(state.relooks, hint=False) < cfg.relook_budget:
            candidates = tracker.relook_candidates()  # each try spends one of a track's tries
        if not candidates and hints_used < cfg.hint_relook_budget:
            candidates, hint = tracker.hint_candidates(), True
        if not candidates:
            return
        track = candidates[0]
        track.relooks += 1
        index = RELOOK_VIEWPOINT_BASE + len(state.relooks)
        row = {"track": track.id, "index": index, "target": np.round(track.position, 3).tolist()}
        if hint:
            row["hint"] = True  # a small warm shape, not a person candidate
        state.relooks.append(row)
        vp, misses = relook_viewpoint(track, occupancy, cfg, room, tried.get(track.id, []),
                                      reachable=_reachable_from(nav, robot))  # fmt: skip
        if vp is None:
            why = ", ".join(f"{n} {k}" for k, n in misses.items() if n)
            row.update(reached=False, reason=f"no free stand-point with a clear sight line ({why})")
            state.events.emit("relook", robot.sim_time, **row)
            continue
        row["stand"] = [round(vp.x, 3), round(vp.y, 3)]
        tried.setdefault(track.id, []).append((vp.x, vp.y))
        state.events.emit("relook", robot.sim_time, **row, tilt=round(vp.tilt, 3), status="going")
        result = nav.go_to(vp)
        row.update(reached=bool(result.reached), reason=getattr(result, "reason", None))
        if not result.reached:
            state.events.emit("relook", robot.sim_time, track=track.id, index=index, reached=False,
                              reason=row["reason"])  # fmt: skip
            continue
        pose = robot.pose()
        target = track.position
        bearing = math.atan2(target[1] - pose.y, target[0] - pose.x)
        pan = float(np.clip(math.remainder(bearing - pose.yaw, 2 * math.pi), -1.3, 1.3))
        _look(state, perception, index, round(pan, 4), vp.tilt, gif_every)
        track = tracker.current(track)
        row["confirmed"] = bool(track.confirmed)
        row["sightings"] = track.sightings
        state.events.emit("relook", robot.sim_time, track=track.id, index=index, reached=True,
                          status="looked", confirmed=row["confirmed"], sightings=row["sightings"],
                          position=np.round(track.position, 3))  # fmt: skip


def _camera_pose(robot, frame):
    """The robot's believed colour-camera pose for ``frame`` (None: perception derives it)."""
    getter = getattr(robot, "camera_poses_estimated", None)
    if not callable(getter):
        return None
    try:
        return getter(frame)[0]
    except ValueError:
        return None


def _record(state: MissionState, view, changes, sim_time: float) -> None:
    log = state.events
    for kind, track, ob in changes:
        fields = {"track": track.id, "cue": ob.cue, "what": ob.kind, "reason": ob.reason,
                  "position": np.round(ob.position, 3), "temperature_c": round(ob.temperature_c, 2),
                  "viewpoint": ob.viewpoint, "pan": round(ob.pan, 4), "box": ob.box}  # fmt: skip
        if kind == "detection":
            log.emit("detection", sim_time, score=round(ob.score, 4), **fields)
        elif kind == "confirm":
            position = track.position
            log.emit("confirm", sim_time, survivor=track.id, cues=track.cues,
                     survivor_position=np.round(position, 3), **fields)  # fmt: skip
        elif kind == "merge":
            log.emit("merge", sim_time, merged=list(track.merged_ids), confirmed=track.confirmed,
                     survivor_position=np.round(track.position, 3), **fields)  # fmt: skip
        elif kind == "fire":
            log.emit("fire", sim_time, peak_c=round(ob.peak_c, 1), **fields)
        elif kind == "reject":
            log.emit("reject", sim_time, **fields)
    for kind, track, ob in changes:
        if track.verdict != "person":
            continue
        stored = state.key_frames.get(track.id)
        better = stored is not None and stored["faces"] == 0 and ob.cue == "face"
        if kind == "confirm" or (kind == "detection" and better):
            state.key_frames[track.id] = _key_frame(view, track)


def _key_frame(view, track) -> dict:
    boxes = [(o.box, o.cue, o.verdict) for o in view.observations
             if o.verdict == "person" or o.cue == "face"]  # fmt: skip
    return {"rgb": view.rgb, "thermal": view.thermal_display, "fused": view.fused,
            "boxes": boxes, "viewpoint": view.viewpoint, "pan": view.pan,
            "faces": sum(1 for b in boxes if b[1] == "face" and b[2] == "person")}  # fmt: skip


def _gif_frame(view) -> np.ndarray:
    """visible | thermal | fused, 213 × 160 each, boxes drawn: (160, 640, 3) uint8."""
    from firebot.mission.report import view_panels

    return view_panels(view.rgb, view.thermal_display, view.fused,
                       [(o.box, o.cue, o.verdict) for o in view.observations
                        if o.verdict != "reject" or o.cue == "face"], width=640)  # fmt: skip


def _variants(perception: Perception, view, frame, camera_pose) -> dict:
    """Person evidence per benchmark variant for one view (positions only, kept small)."""
    from firebot.mission.perception import face_observations

    cfg = perception.config
    pose = camera_pose if camera_pose is not None else frame.rgbd_pose
    out = {}
    for name in ("visible", "thermal"):
        obs = face_observations(view.detections.get(name, []), None, frame.depth,
                                frame.rgbd_intrinsics, pose, 22.0, cfg)  # fmt: skip
        out[name] = [(o.cue, o.verdict, o.position.tolist(), o.viewpoint, o.pan) for o in obs]
    out["fused"] = [(o.cue, o.verdict, o.position.tolist()) for o in view.observations
                    if o.cue == "face"]  # fmt: skip
    out["fused_cue"] = [(o.cue, o.verdict, o.position.tolist()) for o in view.observations
                        if o.verdict == "person"]  # fmt: skip
    out["paired"] = [("face", "person", p) for p in view.detections.get("paired_people", [])]
    out["viewpoint"], out["pan"] = view.viewpoint, view.pan
    return out
