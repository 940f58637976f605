"""Second looks and placement without depth, on the real building (seed 0) at reduced sizes.

* the tracker's evidence rules: one view of a person-sized skin region is a candidate, two views
  confirm, a partial region never confirms alone, a candidate in a fire's heated surroundings is
  rejected with the reason (after one second look for its face);
* ``relook_viewpoint`` picks a free stand-point on the robot's own map, in another direction,
  with a clear sight line;
* in dense smoke (no depth beyond ~1.1 m) skin regions are placed by floor contact;
* a short real mission makes a second look and confirms a survivor from it.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from firebot.mission.navigation import NavigationConfig, OccupancyMap
from firebot.mission.perception import (
    Observation,
    Perception,
    PerceptionConfig,
    PlanarPose,
    SurvivorTracker,
    thermal_regions,
)
from firebot.mission.run import relook_viewpoint
from firebot.sim.building import BuildingConfig, build_building
from firebot.sim.cameras import SensorHead, viewpoint_poses
from firebot.sim.physics import HexapodPhysics


def _obs(xy, viewpoint, kind="person", cue="thermal", verdict="person", camera=(0.0, 0.0),
         points=None, **kw):  # fmt: skip
    xy = np.asarray(xy, float)
    if points is None:
        points = np.c_[xy[None, :] + np.linspace(-0.3, 0.3, 7)[:, None] * [1, 0], np.full(7, 0.2)]
    return Observation(cue=cue, verdict=verdict, reason="test", position=np.r_[xy, 0.2],
                       points=points, box=(0, 0, 1, 1), temperature_c=30.0, peak_c=31.0,
                       kind=kind, viewpoint=viewpoint, camera_xy=camera, **kw)  # fmt: skip


def test_one_view_is_a_candidate_two_views_confirm():
    """A person-sized region from one direction waits for a second look; from a second direction
    (a second-look viewpoint) it is confirmed; a partial region twice is never a survivor."""
    tracker = SurvivorTracker()
    tracker.add([_obs((2.0, 1.0), viewpoint=0)])
    assert tracker.survivors() == [] and len(tracker.relook_candidates()) == 1
    changes = tracker.add([_obs((2.1, 1.0), viewpoint=1000, camera=(2.0, -0.4))])
    assert [c[0] for c in changes] == ["detection", "confirm"]
    assert len(tracker.survivors()) == 1 and tracker.relook_candidates() == []

    partial = SurvivorTracker()
    partial.add([_obs((5.0, 1.0), 0, kind="partial"), _obs((5.0, 1.1), 1000, kind="partial")])
    assert partial.survivors() == [] and len(partial.relook_candidates()) == 1


def test_candidate_heated_by_a_fire_is_rejected_with_reason():
    """Two views of a skin-temperature region 1.6 m from a fire (or 0.7 m from a stove): not a
    survivor (surfaces there are heated into the skin band), the reason says so; it gets one
    second look, and a face at skin temperature seen then overrides."""
    tracker = SurvivorTracker()
    fire = _obs((3.6, 1.0), 0, cue="hot", verdict="fire", kind="fire")
    fire.peak_c = 600.0
    tracker.add([fire, _obs((2.0, 1.0), 0), _obs((2.0, 1.1), 1000)])
    assert tracker.survivors() == []
    (candidate,) = tracker.relook_candidates()  # one look from near, where a face may show
    candidate.relooks = 1
    assert tracker.relook_candidates() == []
    ((_, why),) = tracker.vetoed()
    assert "from a fire" in why and "heated" in why
    tracker.add([_obs((2.0, 1.05), 1001, cue="face", kind="face")])
    assert len(tracker.survivors()) == 1 and tracker.vetoed() == []
    stove = SurvivorTracker()  # a stove's 40 °C body, read 36 °C through smoke, 0.7 m from its hob
    hob = _obs((6.0, 1.0), 0, cue="hot", verdict="reject", kind="appliance")
    body = [_obs((6.7, 1.0), 0), _obs((6.7, 1.1), 1000)]
    for ob in body:
        ob.temperature_c = 36.0
    stove.add([hob, *body])
    assert stove.survivors() == [] and "appliance" in stove.vetoed()[0][1]
    # seed 143: a clothed body (29-31 °C regions) 0.5-0.7 m from a radiator is a survivor there
    by_radiator = SurvivorTracker()
    radiator = _obs((6.0, 1.0), 0, cue="hot", verdict="reject", kind="radiator")
    by_radiator.add([radiator, _obs((6.6, 1.0), 0), _obs((6.6, 1.1), 1000)])
    assert len(by_radiator.survivors()) == 1 and by_radiator.vetoed() == []
    small = SurvivorTracker()  # a stove's cooler body beside its 38 °C hottest part (seed 1)
    hottest = _obs((8.75, -3.42), 0, cue="hot", verdict="reject", kind="pet")
    small.add([hottest, _obs((8.72, -3.7), 0), _obs((8.72, -3.72), 1000)])
    assert small.survivors() == [] and "small warm shape" in small.vetoed()[0][1]
    mapped = SurvivorTracker()  # heat the robot mapped but never saw as a fire track counts too
    mapped.set_heat_sources([[3.5, 1.0]])
    mapped.add([_obs((2.0, 1.0), 0), _obs((2.0, 1.1), 1000)])
    assert mapped.survivors() == [] and "robot's map" in mapped.vetoed()[0][1]


def _region_near_fire(xy, viewpoint, fire_xy, temperature_of_distance):
    """A 0.8 × 0.4 m body-high region at ``xy``, its points' readings given by their distance
    to the fire."""
    gx, gy = np.meshgrid(np.linspace(-0.4, 0.4, 9), np.linspace(-0.2, 0.2, 5))
    points = np.c_[xy[0] + gx.ravel(), xy[1] + gy.ravel(), np.full(gx.size, 0.25)]
    distance = np.hypot(*(points[:, :2] - np.asarray(fire_xy)).T)
    return _obs(xy, viewpoint, points=points, point_temperatures_c=temperature_of_distance(distance))


def test_near_a_fire_a_region_that_keeps_its_own_temperature_is_a_body():
    """2 m from a 600 °C fire: a region reading warmer nearer the fire (a heated sofa: 22 °C +
    heat × exp(−d / 0.6 m), −13 °C/m there) is vetoed, and the reason gives the slope; one that
    reads 30 °C all over (a clothed body) is a survivor. Without point readings the radius alone
    decides, as before."""
    fire_xy = (4.0, 1.0)

    def tracker_with(temperature_of_distance):
        tracker = SurvivorTracker()
        fire = _obs(fire_xy, 0, cue="hot", verdict="fire", kind="fire")
        fire.peak_c = 600.0
        tracker.add([fire, _region_near_fire((2.0, 1.0), 0, fire_xy, temperature_of_distance),
                     _region_near_fire((2.0, 1.05), 1000, fire_xy, temperature_of_distance)])  # fmt: skip
        return tracker

    heated = tracker_with(lambda d: 22.0 + 0.35 * 578.0 * np.exp(-d / 0.6))
    assert heated.survivors() == []
    # a few points of another view 1.8 m farther, at the same reading, leave the slope alone
    stray = np.c_[np.full(12, 0.2), np.linspace(0.8, 1.2, 12), np.full(12, 0.3)]
    heated.add([_obs((2.0, 1.0), 1001, points=stray, point_temperatures_c=np.full(12, 29.0))])
    (track,) = [t for t in heated.tracks if t.verdict == "person"]
    assert heated.fire_gradient(track) == pytest.approx(-13.0, abs=3.0)
    ((_, why),) = heated.vetoed()
    assert "from a fire" in why
    body = tracker_with(lambda d: np.full_like(d, 30.0))
    assert len(body.survivors()) == 1 and body.vetoed() == []
    (track,) = [t for t in body.tracks if t.verdict == "person"]
    assert abs(body.fire_gradient(track)) < 0.5


def test_thermal_alone_needs_a_whole_body_or_two_person_sized_views():
    """One 0.66 m region and two partial views (a warm pet through light smoke, seed 3) is not
    a survivor on thermal alone; the same with the one region 0.95 m across (a whole body), or
    with a second person-sized view, is."""
    def sightings(extent, second="partial"):
        tracker = SurvivorTracker()
        tracker.add([_obs((0.5, -4.5), 2, kind="person", extent_m=extent),
                     _obs((0.45, -4.45), 3, kind=second, extent_m=0.57),
                     _obs((0.6, -4.4), 6, kind="partial", extent_m=0.37)])  # fmt: skip
        return tracker.survivors()

    assert sightings(0.66) == []
    assert len(sightings(0.95)) == 1
    assert len(sightings(0.66, second="person")) == 1


def test_small_warm_shape_far_from_people_gets_one_look_of_its_own():
    """A small skin-temperature shape with no person track near (a sitting body's lap, the rest
    out of view) is a hint: one look from near, never evidence. Near a person track, a radiator
    or inside a fire's heated surroundings it is not."""
    tracker = SurvivorTracker()
    tracker.add([_obs((4.0, 3.0), 0, verdict="reject", kind="small_warm")])
    (hint,) = tracker.hint_candidates()
    assert tracker.survivors() == [] and tracker.relook_candidates() == []
    hint.relooks = 1
    assert tracker.hint_candidates() == []
    near = SurvivorTracker()
    near.add([_obs((2.0, 1.0), 0), _obs((2.8, 1.0), 0, verdict="reject", kind="small_warm")])
    assert near.hint_candidates() == []
    heated = SurvivorTracker()
    fire = _obs((6.0, 1.0), 0, cue="hot", verdict="fire", kind="fire")
    heated.add([fire, _obs((4.5, 1.0), 0, verdict="reject", kind="small_warm")])
    assert heated.hint_candidates() == []
    # a person 0.8 m away through a wall of the plan lies in the next room: the shape is no part
    # of her, and gets its look
    plan = {"extent": (0.0, 0.0, 4.0, 4.0),
            "rooms": [{"name": "west", "rect": (0.0, 0.0, 2.4, 4.0)},
                      {"name": "east", "rect": (2.4, 0.0, 4.0, 4.0)}],
            "walls": [{"center": (2.4, 2.0), "half": (0.06, 2.0), "yaw": 0.0}], "doorways": []}  # fmt: skip
    walled = SurvivorTracker()
    walled.set_walls(plan)
    walled.add([_obs((2.0, 1.0), 0), _obs((2.8, 1.0), 0, verdict="reject", kind="small_warm")])
    assert [t.kind for t in walled.hint_candidates()] == ["small_warm"]


def test_a_hand_does_not_join_a_wide_region_it_only_touches():
    """A hand at skin temperature 1.1 m from a wide warm region's position, touching its edge,
    starts its own track (seed 25: it confirmed the warm appliance beside the survivor); a face
    there still joins the region."""
    for kind, tracks in (("hand", 2), ("face", 1)):
        tracker = SurvivorTracker()
        tracker.add([_obs((2.0, 1.0), 0)])  # points reach 2.3
        tracker.add([_obs((3.1, 1.0), 1, cue="face", kind=kind)])
        assert len([t for t in tracker.tracks if t.verdict == "person"]) == tracks, kind


def test_a_body_split_in_one_view_is_placed_by_its_larger_skin_blob():
    """One view, two regions of one body: a whole-body one whose largest skin blob is a hand and
    a partial one holding the head (seed 22). The survivor is placed at the head."""
    tracker = SurvivorTracker()
    body = _obs((9.1, -2.05), 4, kind="person", extent_m=0.97, head_cells=3)
    head = _obs((9.2, -1.0), 4, kind="partial", extent_m=0.5, head_cells=9)
    tracker.add([body, head])
    (track,) = [t for t in tracker.tracks if t.verdict == "person"]
    assert np.allclose(track.position[:2], (9.2, -1.0))
    other_view = SurvivorTracker()  # the same two regions from two views: no rival
    other_view.add([body, _obs((9.2, -1.0), 5, kind="partial", extent_m=0.5, head_cells=9)])
    (track,) = [t for t in other_view.tracks if t.verdict == "person"]
    assert np.allclose(track.position[:2], (9.1, -2.05))


def test_the_highest_evidence_places_before_the_nearest_view():
    """Only partial views and hands: the head-height ones place the survivor even when a view of
    the legs on the floor was taken from nearer (seed 25: 0.92 m off)."""
    tracker = SurvivorTracker()
    head = _obs((3.35, 2.75), 2, cue="face", kind="hand", camera=(3.3, 1.2))
    head.position = np.array([3.35, 2.75, 0.77])
    legs = _obs((3.28, 1.98), 2, kind="partial", camera=(3.3, 1.2))
    legs.position = np.array([3.28, 1.98, 0.15])
    tracker.add([head, legs])
    (track,) = [t for t in tracker.tracks if t.verdict == "person"]
    assert np.allclose(track.position, head.position)


def test_a_body_cut_by_the_views_edge_does_not_outrank_a_higher_skin_blob():
    """A sitting survivor seen from 1.5 m fills the view: the one whole-body region (1.28 m) is
    cut by the view's edge and its largest skin blob is a hand near the floor; her head, seen
    as a small "hand" 0.77 m up, places her (seed 32: 0.55 m off). A whole body in full view
    still places by its own head blob."""
    tracker = SurvivorTracker()
    body = _obs((6.31, 1.86), 9, extent_m=1.28, cut_off=True, camera=(6.5, 0.3))
    body.position = np.array([6.31, 1.86, 0.17])
    head = _obs((6.69, 1.67), 9, cue="face", kind="hand", camera=(6.5, 0.3))
    head.position = np.array([6.69, 1.67, 0.77])
    tracker.add([body, head])
    (track,) = [t for t in tracker.tracks if t.verdict == "person"]
    assert np.allclose(track.position, head.position)
    uncut = SurvivorTracker()
    whole = _obs((6.31, 1.86), 9, extent_m=1.28, camera=(6.5, 0.3))
    whole.position = np.array([6.31, 1.86, 0.17])
    uncut.add([whole, head])
    (track,) = [t for t in uncut.tracks if t.verdict == "person"]
    assert np.allclose(track.position, whole.position)


def test_a_slumped_body_is_placed_by_its_highest_view_even_a_cut_one():
    """A survivor slumped over furniture, no face, no whole body in view: four uncut partial
    views of her legs below the table at 0.33-0.40 m and one 0.62 m region, cut by the view's
    edge, 0.72 m up (seed 0's survivor_2, measured). The highest view places her: the uncut
    leg views put her 0.73 m from her torso."""
    tracker = SurvivorTracker()
    views = [((5.968, -1.605, 0.334), 8, -1.0, (6.9, -0.2)), ((5.968, -1.585, 0.343), 8, -0.5,
             (6.9, -0.2)), ((5.835, -1.344, 0.401), 2008, 0.0, (7.2, -0.1)),
             ((5.965, -1.500, 0.357), 1002, 0.06, (7.17, -0.08))]  # fmt: skip
    legs = []
    for position, viewpoint, pan, camera in views:
        ob = _obs(position[:2], viewpoint, kind="partial", camera=camera, pan=pan, extent_m=0.4)
        ob.position = np.array(position)
        legs.append(ob)
    body = _obs((6.106, -0.99), 2008, extent_m=0.62, cut_off=True, camera=(7.2, -0.1))
    body.position = np.array([6.106, -0.99, 0.72])
    tracker.add([*legs, body])
    (track,) = [t for t in tracker.tracks if t.verdict == "person"]
    torso = np.array([5.737, -1.051, 0.929])
    assert np.allclose(track.position, body.position)
    assert np.linalg.norm(track.position - torso) < 0.5
    uncut_only = SurvivorTracker()
    uncut_only.add(legs)
    (legs_track,) = uncut_only.tracks
    assert np.linalg.norm(legs_track.position - torso) > 0.5  # the legs alone are not enough


def test_a_body_lying_on_its_side_is_placed_by_its_skin_blobs_in_full_view():
    """Seed 8's survivor lying on her side, no face, no whole body in full view (her track's
    views, measured): two hands in full view, one held as high as her head (0.64 m), and
    regions all cut by the view's edge, one of them 1.47 m across with a skin blob at 0.65 m.
    Cut regions first did not lose her, but the median of the highest views put her 0.61 m
    from her torso; the hands in full view place her within 0.5 m."""
    tracker = SurvivorTracker()
    rows = [  # position, kind, cue, extent m, head cells, viewpoint, pan, camera
        ((0.232, -1.950, 0.306), "person", "thermal", 0.65, 0, 0, 0.0, (0.231, -1.395)),
        ((0.233, -1.928, 0.423), "person", "thermal", 0.60, 0, 0, 0.0, (0.228, -1.402)),
        ((-0.279, -2.094, 0.130), "hand", "face", 0.07, 0, 0, -1.0, (0.209, -1.396)),
        ((-0.752, -2.096, 0.382), "partial", "thermal", 0.59, 148, 0, -1.0, (0.209, -1.396)),
        ((-0.284, -2.116, 0.644), "hand", "face", 0.06, 0, 0, -1.0, (0.208, -1.397)),
        ((-0.121, -2.068, 0.381), "person", "thermal", 0.75, 3, 1, -1.0, (1.011, -2.077)),
        ((-0.275, -2.128, 0.648), "person", "thermal", 1.47, 38, 1, -1.0, (1.009, -2.077)),
    ]
    observations = []
    for position, kind, cue, extent, cells, viewpoint, pan, camera in rows:
        ob = _obs(position[:2], viewpoint, kind=kind, cue=cue, camera=camera, pan=pan,
                  extent_m=extent, head_cells=cells, cut_off=cue == "thermal")  # fmt: skip
        ob.position = np.array(position)
        observations.append(ob)
    tracker.add(observations)
    (track,) = [t for t in tracker.tracks if t.verdict == "person"]
    torso = np.array([-0.608, -2.118, 0.366])
    assert np.allclose(track.position, observations[4].position)  # the higher hand
    assert np.linalg.norm(track.position - torso) < 0.5


def test_a_body_seen_only_in_cut_views_is_placed_by_its_largest_skin_blob():
    """Seed 69's survivor lying on her back, every view of her cut by the view's edge (her
    track's views, measured): the nearest views, 0.4 m away, are of her feet, with no skin blob;
    the views with large skin blobs show her head end. The nearest views put her 0.99 m from her
    torso; the largest skin blob places her within 0.5 m."""
    rows = [  # position, kind, extent m, head cells, viewpoint, pan, camera
        ((4.423, -1.861, 0.303), "partial", 0.55, 187, 6, 1.0, (4.111, -1.456)),
        ((4.398, -1.896, 0.294), "person", 0.684, 192, 6, 0.0, (4.1, -1.469)),
        ((4.394, -1.916, 0.305), "partial", 0.564, 77, 6, 0.0, (4.099, -1.478)),
        ((3.663, -2.057, 0.312), "partial", 0.409, 0, 6, -1.0, (4.085, -1.474)),
        ((4.439, -1.872, 0.303), "person", 1.761, 32, 1003, -0.0184, (4.396, -0.368)),
        ((4.405, -1.895, 0.299), "person", 0.784, 306, 7, 1.0, (3.827, -1.672)),
        ((3.767, -2.05, 0.319), "partial", 0.446, 0, 7, 0.0, (3.814, -1.677)),
        ((3.718, -2.075, 0.337), "partial", 0.471, 0, 7, 0.0, (3.812, -1.681)),
        ((3.761, -2.054, 0.319), "partial", 0.447, 0, 2007, 0.0, (3.808, -1.681)),
    ]
    observations = []
    for position, kind, extent, cells, viewpoint, pan, camera in rows:
        ob = _obs(position[:2], viewpoint, kind=kind, camera=camera, pan=pan, extent_m=extent,
                  head_cells=cells, cut_off=True)  # fmt: skip
        ob.position = np.array(position)
        observations.append(ob)
    tracker = SurvivorTracker()
    tracker.add(observations)
    (track,) = [t for t in tracker.tracks if t.verdict == "person"]
    torso = np.array([4.75, -2.17, 0.299])
    assert np.allclose(track.position, observations[5].position)
    assert np.linalg.norm(track.position - torso) < 0.5


@pytest.fixture(scope="module")
def floor():
    building = build_building(BuildingConfig(seed=0, smoke="light"))
    return building, OccupancyMap(building.floor_plan(), NavigationConfig())


def test_relook_stand_point_free_other_direction_clear_line(floor):
    """For each survivor of seed 0 seen from its room's doorway side: a stand-point 1.1-1.9 m away
    on a free cell of the map, at least 20° from the first bearing, no plan wall on the line,
    facing the candidate; every spot already tried: None, and the misses say why."""
    building, occupancy = floor
    config = PerceptionConfig()
    blocked = occupancy.grids()["blocked"]
    for survivor in building.layout.survivors:
        head = np.asarray(survivor.head[:2])
        room = next(r for r in building.layout.rooms if r.name == survivor.room)
        first = np.array([(room.rect[0] + room.rect[2]) / 2, (room.rect[1] + room.rect[3]) / 2])
        track = SurvivorTracker().tracks
        tracker = SurvivorTracker()
        tracker.add([_obs(head, 0, camera=tuple(first))])
        track = tracker.tracks[0]
        vp, misses = relook_viewpoint(track, occupancy, config, room.name)
        assert vp is not None, f"{survivor.name}: no stand-point ({misses})"
        spot = np.array([vp.x, vp.y])
        assert 1.1 <= np.hypot(*(spot - head)) <= 1.9
        row, col, _ = occupancy.cells_of(spot)
        assert not blocked[row[0], col[0]]
        b0 = math.atan2(*(first - head)[::-1])
        b1 = math.atan2(*(spot - head)[::-1])
        if np.hypot(*(first - head)) > 0.5:
            assert abs(math.remainder(b1 - b0, 2 * math.pi)) >= math.radians(19.9)
        assert abs(math.remainder(vp.yaw - math.atan2(*(head - spot)[::-1]), 2 * math.pi)) < 1e-6
        line = spot + np.linspace(0, 0.9, 40)[:, None] * (head - spot)
        lr, lc, _ = occupancy.cells_of(line)
        assert not occupancy.walls[lr, lc].any()
        assert 0.0 <= vp.tilt <= 0.6 and vp.pans == (0.0,)
    # every spot near it tried already: a spot of the far ring, with a clear sight line, away
    # from where it was seen; every far spot tried too: none left, and why
    ring = [head + r * np.array([math.cos(a), math.sin(a)])
            for a in np.linspace(0, 2 * math.pi, 72) for r in (0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0)]  # fmt: skip
    vp, misses = relook_viewpoint(track, occupancy, config, room.name, tried=ring)
    assert vp is not None and misses["tried"] > 0
    spot = np.array([vp.x, vp.y])
    near_m, far_m = config.relook_far_m
    assert near_m - 0.01 <= np.hypot(*(spot - head)) <= far_m + 0.01
    assert np.hypot(*(spot - first)) >= 0.5 and np.hypot(*(np.asarray(ring) - spot).T).min() >= 0.5
    row, col, _ = occupancy.cells_of(spot)
    assert not blocked[row[0], col[0]]
    line = spot + np.linspace(0, 0.9, 60)[:, None] * (head - spot)
    lr, lc, _ = occupancy.cells_of(line)
    assert not occupancy.walls[lr, lc].any()
    # a candidate ranged without depth (dense smoke) is looked at only from near, where depth works
    coarse = SurvivorTracker()
    coarse.add([_obs(head, 0, camera=tuple(first), placement="floor_contact")])
    assert not coarse.tracks[0].has_depth
    assert relook_viewpoint(coarse.tracks[0], occupancy, config, room.name, tried=ring)[0] is None
    far = ring + [head + r * np.array([math.cos(a), math.sin(a)])
                  for a in np.linspace(0, 2 * math.pi, 144) for r in np.arange(2.2, 4.6, 0.2)]  # fmt: skip
    vp, misses = relook_viewpoint(track, occupancy, config, room.name, tried=far)
    assert vp is None and misses["tried"] > 0
    # a spot the robot cannot plan a path to is not chosen (its tries are not spent on it)
    asked = []
    vp, misses = relook_viewpoint(track, occupancy, config, room.name,
                                  reachable=lambda spot: asked.append(spot) or False)  # fmt: skip
    assert vp is None and misses["unreachable"] == len(asked) > 0
    vp, _ = relook_viewpoint(track, occupancy, config, room.name, reachable=lambda spot: True)
    assert vp is not None


def test_a_hints_look_stands_at_the_full_distance_and_aims_at_a_sitting_head(floor):
    """A small warm shape's look (a reject track: no person evidence, so no depth-placed one)
    stands ``relook_distance_m`` off, not the no-depth distance, facing it from another side
    than the camera that saw it, with the head aimed 0.3 m higher than for a candidate."""
    building, occupancy = floor
    config = PerceptionConfig()
    survivor = building.layout.survivors[0]
    room = next(r for r in building.layout.rooms if r.name == survivor.room)
    head = np.asarray(survivor.head[:2])
    first = np.array([(room.rect[0] + room.rect[2]) / 2, (room.rect[1] + room.rect[3]) / 2])
    hint = SurvivorTracker()
    hint.add([_obs(head, 0, verdict="reject", kind="small_warm", camera=tuple(first))])
    candidate = SurvivorTracker()
    candidate.add([_obs(head, 0, camera=tuple(first))])
    vp_hint, misses = relook_viewpoint(hint.tracks[0], occupancy, config, room.name)
    vp_person, _ = relook_viewpoint(candidate.tracks[0], occupancy, config, room.name)
    assert vp_hint is not None, misses
    distance = np.hypot(vp_hint.x - head[0], vp_hint.y - head[1])
    assert distance >= 0.8 * config.relook_distance_m - 1e-9 > config.relook_distance_no_depth_m * 0.8
    assert (vp_hint.x, vp_hint.y) == (vp_person.x, vp_person.y)  # the same search, same spot
    assert vp_hint.tilt < vp_person.tilt  # aimed higher: less down-tilt


@pytest.fixture(scope="module")
def dense():
    building = build_building(BuildingConfig(seed=0, smoke="dense"))
    physics = HexapodPhysics(building.model)
    head = SensorHead(building.model, physics.data)
    yield building, physics, head
    head.close()
    physics.close()


def test_dense_smoke_places_skin_regions_by_floor_contact(dense, detector):
    """Dense smoke, each survivor of seed 0 faced from 1.5-2.5 m (beyond the depth camera's
    ~1.1 m) with the mission's viewpoint tilt (0.35 rad down, the floor in view): person evidence
    placed by floor contact, within 0.9 m of the head or torso."""
    building, physics, head = dense
    perception = Perception(detector)
    poses = viewpoint_poses(building, physics.data, 1 + len(building.layout.survivors), seed=0)[1:]
    placed = 0
    for k, ((position, yaw, _), survivor) in enumerate(zip(poses, building.layout.survivors, strict=True)):
        physics.set_torso_pose(np.array([position[0], position[1], 0.1]),
                               np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]))  # fmt: skip
        head.set_head(0.0, NavigationConfig().viewpoint_tilt)
        rng = np.random.default_rng(k)
        frames = [head.capture(building, rng=rng) for _ in range(2)]
        pose = PlanarPose(float(position[0]), float(position[1]), float(yaw))
        view = perception.look(frames, pose, pose, None, k, 0.0)
        people = [o for o in view.observations if o.cue == "thermal" and o.verdict == "person"]
        contact = [o for o in people if o.placement == "floor_contact"]
        if not contact:
            continue
        placed += 1
        error = min(np.linalg.norm(o.position[:2] - np.asarray(p[:2]))
                    for o in contact for p in (survivor.head, survivor.torso))  # fmt: skip
        assert error < 0.9, f"{survivor.name}: floor-contact placement {error:.2f} m off"
        assert all("floor contact" in o.reason for o in contact)
    assert placed >= 2


def test_no_depth_known_answer():
    """Known answer: a warm 0.8 m × 0.3 m body lying 2 m ahead, no depth at all: ranged where
    its lowest pixels meet the floor, placed within 0.35 m, marked ``floor_contact``."""
    from firebot.sim.thermal_registration import CameraIntrinsics, CameraPose

    intr = CameraIntrinsics.from_fovy(320, 240, 55.0)
    tilt = 0.3  # camera 0.43 m up, looking along +x, tilted down
    c, s = math.cos(tilt), math.sin(tilt)
    # camera axes in the world: x right = -y_world, y down, z forward
    z_axis = np.array([c, 0.0, -s])
    x_axis = np.array([0.0, -1.0, 0.0])
    y_axis = np.cross(z_axis, x_axis)
    pose = CameraPose(np.array([0.0, 0.0, 0.43]), np.stack([x_axis, y_axis, z_axis], axis=1))
    rows, cols = np.mgrid[0:240, 0:320]
    rays = np.stack([(cols + 0.5 - intr.cx) / intr.fx, (rows + 0.5 - intr.cy) / intr.fy,
                     np.ones((240, 320))], axis=-1) @ pose.rotation.T  # fmt: skip
    # the pixels whose rays pass through a box x 1.85-2.15, y -0.4..0.4, z 0-0.3
    t = np.linspace(0.5, 4.0, 200)[:, None, None]
    pts = pose.position + rays[None] * t[..., None]  # (200, H, W, 3)
    inside = ((pts[..., 0] > 1.85) & (pts[..., 0] < 2.15) & (np.abs(pts[..., 1]) < 0.4)
              & (pts[..., 2] > 0.0) & (pts[..., 2] < 0.3)).any(axis=0)  # fmt: skip
    thermal = np.where(inside, 31.0, 22.0).astype(np.float32)
    depth = np.zeros((240, 320), np.float32)
    (ob,) = [o for o in thermal_regions(thermal, depth, intr, pose, 22.0) if o.verdict == "person"]
    assert ob.placement == "floor_contact" and ob.kind == "person"
    assert np.hypot(ob.position[0] - 2.0, ob.position[1]) < 0.35


@pytest.mark.slow
def test_mission_second_look_confirms_a_one_view_survivor(tmp_path, detector):
    """Seed 0, light smoke, the whole mission: a candidate seen from one direction (the sitting
    survivor in north_1, seen once from its doorway) is confirmed by a second look from another
    stand-point; every report is within 0.5 m of a true survivor. The second looks are in
    results.json and events.jsonl."""
    from firebot.mission.run import MissionConfig, run_mission

    results = run_mission(MissionConfig(seed=0, progress=False), tmp_path / "m", detector=detector)
    looks = results["relooks"]
    assert looks and any(r["reached"] and r.get("confirmed") for r in looks), looks
    assert results["false_reports"] == []
    hits = [m for m in results["survivor_matches"] if m["hit"]]
    assert len(hits) == results["survivors_found"] >= 2
    events = [json.loads(line) for line in (tmp_path / "m" / "events.jsonl").read_text().splitlines()]
    assert any(e["kind"] == "relook" for e in events)
    coverage = results["floor_coverage"]
    assert 0 < coverage["mean"] <= 1 and set(coverage["rooms"]) >= set(results["rooms_searched"])


def test_in_dense_smoke_whole_bodies_ranged_on_the_floor_outrank_a_part_in_depth_reach():
    """Seed 9 in dense smoke (her track's views, measured): a sitting survivor seen whole from two
    viewpoints, two pans each, beyond the depth's reach and so ranged where she meets the floor,
    all four within 0.2 m of her torso; the only sighting with depth is a 0.38 m part 1 m
    beside her, cut by the view's edge, which placed her there. Whole bodies from two
    directions place her; from one direction they do not outrank the part."""
    from firebot.mission.perception import Track

    rows = [  # position, kind, placement, extent m, viewpoint, pan, cut by the view's edge
        ((7.60, -3.35, 0.11), "person", "floor_contact", 1.159, 10, -1.0, True),
        ((7.52, -3.14, 0.15), "person", "floor_contact", 1.110, 10, -1.0, False),
        ((7.61, -3.28, 0.12), "person", "floor_contact", 1.158, 2010, 0.0, True),
        ((7.52, -3.11, 0.17), "person", "floor_contact", 1.081, 2010, 0.0, False),
        ((8.59, -3.00, 0.14), "partial", "depth", 0.375, 11, 0.0, True),
        ((7.85, -3.18, 0.14), "partial", "floor_contact", 0.369, 11, -1.0, True),
    ]
    observations = []
    for position, kind, placement, extent, viewpoint, pan, cut in rows:
        ob = _obs(position[:2], viewpoint, kind=kind, pan=pan, extent_m=extent, cut_off=cut,
                  placement=placement)  # fmt: skip
        ob.position = np.array(position)
        observations.append(ob)
    torso = np.array([7.58, -3.18, 0.58])
    track = Track(0, "person", "person", observations=observations)
    assert np.linalg.norm(track.position[:2] - torso[:2]) < 0.1
    assert np.linalg.norm(track.position - torso) < 0.5
    one_view = Track(1, "person", "person", observations=[observations[i] for i in (0, 1, 4, 5)])
    assert np.allclose(one_view.position, observations[4].position)


def test_a_sitting_survivors_hands_outrank_her_legs_at_the_same_height():
    """Seed 106 (her track's views, measured): a survivor sitting against a wall, legs out. No
    face and no whole body: three skin blobs placed by depth (hands on her lap, 0.28 m up) and
    one 0.86 m region of her legs (0.15 m up, the nearest view), which placed her 0.95 m off.
    The hands place her; the legs alone still would."""
    from firebot.mission.perception import Track

    camera = (7.48, -1.52)
    rows = [  # position, cue, kind, extent m, viewpoint
        ((5.81, -1.88, 0.28), "face", "hand", 0.068, 6),
        ((5.81, -1.86, 0.28), "face", "hand", 0.069, 6),
        ((5.80, -1.77, 0.28), "face", "hand", 0.077, 2006),
        ((6.60, -1.52, 0.15), "thermal", "person", 0.856, 2006),
    ]
    observations = []
    for position, cue, kind, extent, viewpoint in rows:
        ob = _obs(position[:2], viewpoint, kind=kind, cue=cue, extent_m=extent, camera=camera,
                  placement="depth")  # fmt: skip
        ob.position = np.array(position)
        observations.append(ob)
    head, torso = np.array([5.72, -1.48, 0.78]), np.array([5.75, -1.48, 0.58])
    track = Track(0, "person", "person", observations=observations)
    error = min(np.linalg.norm(track.position - head), np.linalg.norm(track.position - torso))
    assert error < 0.5, (track.position, error)
    legs = Track(1, "person", "person", observations=observations[3:])
    assert np.allclose(legs.position, observations[3].position)


def test_a_body_seen_whole_only_from_afar_is_placed_by_the_skin_of_nearer_cut_off_views():
    """Seed 149 (her track's views, measured): a survivor lying face down, seen whole (1.41 m)
    with no bare skin only from 4.98 m, and from 1.3-1.5 m in views cut by the view's edge,
    each with her head's skin blob. The far view's median, the body's middle, placed her 0.69 m
    off; the skin of the near views places her head. With skin in the whole view, it places."""
    from firebot.mission.perception import Track

    rows = [  # position, extent m, cut off, head cells, viewpoint, camera
        ((7.231, 2.650, 0.156), 1.408, False, 0, 2007, (7.275, -2.332)),
        ((6.940, 3.006, 0.093), 1.232, True, 44, 1001, (6.04, 2.069)),
        ((7.488, 3.024, 0.117), 1.226, True, 27, 8, (7.317, 1.58)),
        ((7.482, 3.032, 0.120), 0.832, True, 28, 8, (7.315, 1.585)),
        ((7.482, 3.035, 0.117), 1.307, True, 38, 2008, (7.344, 1.574)),
        ((7.479, 3.039, 0.117), 0.779, True, 43, 2008, (7.343, 1.58)),
    ]
    observations = []
    for position, extent, cut, cells, viewpoint, camera in rows:
        ob = _obs(position[:2], viewpoint, extent_m=extent, camera=camera, placement="depth",
                  cut_off=cut, head_cells=cells)  # fmt: skip
        ob.position = np.array(position)
        observations.append(ob)
    head, torso = np.array([7.208, 3.545, 0.106]), np.array([7.208, 3.34, 0.106])
    track = Track(0, "person", "person", observations=observations)
    error = min(np.linalg.norm(track.position - head), np.linalg.norm(track.position - torso))
    assert error < 0.45, (track.position, error)
    observations[0].head_cells = 20  # skin in the whole view: it is the head's own view
    assert np.allclose(Track(1, "person", "person", observations=observations).position,
                       observations[0].position)  # fmt: skip


def test_a_second_look_with_no_stand_point_spends_none_of_the_budget():
    """Seed 0 in dense smoke: two tries at one candidate found no free stand-point; counted
    against the budget, they left three person tracks with no second look. Only tries that set
    out for a stand-point are spent, hints and candidates apart."""
    from firebot.mission.run import relooks_spent

    rows = [{"track": 4, "reached": False, "reason": "no free stand-point"},
            {"track": 4, "reached": False, "reason": "no free stand-point"},
            {"track": 6, "stand": [0.0, 1.0], "reached": True},
            {"track": 7, "stand": [1.0, 1.0], "reached": False, "reason": "blocked"},
            {"track": 9, "hint": True, "stand": [2.0, 1.0], "reached": True},
            {"track": 9, "hint": True, "reached": False, "reason": "no free stand-point"}]  # fmt: skip
    assert relooks_spent(rows, hint=False) == 2
    assert relooks_spent(rows, hint=True) == 1
    assert relooks_spent([], hint=False) == 0


def test_a_region_cut_off_by_the_top_of_the_view_gets_a_look_up():
    """A person region or a small warm shape (a sitting body's lap) touching the top of the view
    asks for a look tilted up; a cut-off hot or cool shape does not, nor a region clear of the
    top, nor a view already tilted up."""
    from firebot.mission.run import look_up_reason

    up = PerceptionConfig().look_up_tilt_rad
    person = _obs((2.0, 1.0), 0, cut_top=True)
    lap = _obs((2.0, 1.0), 0, verdict="reject", kind="small_warm", cut_top=True)
    assert look_up_reason([person], 0.35, up) == "a person region touches the top of the view"
    assert look_up_reason([lap], 0.35, up) == "a small warm shape touches the top of the view"
    assert look_up_reason([lap, person], 0.35, up).startswith("a person region")
    assert look_up_reason([_obs((2.0, 1.0), 0, verdict="reject", kind="radiator", cut_top=True)], 0.35, up) is None
    assert look_up_reason([_obs((2.0, 1.0), 0, cut_top=False)], 0.35, up) is None
    assert look_up_reason([lap], up, up) is None

