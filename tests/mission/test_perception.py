"""Perception on the real building: thermal cue, face check, localisation, decoys, fires."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from firebot.detection.detector import Detection
from firebot.mission.perception import (
    Perception,
    PerceptionConfig,
    PlanarPose,
    SurvivorTracker,
    estimated_camera_pose,
    face_observations,
)
from firebot.sim.building import BuildingConfig, build_building
from firebot.sim.cameras import ClearSpots, SensorHead
from firebot.sim.physics import HexapodPhysics
from firebot.sim.thermal_registration import CameraIntrinsics, CameraPose


@pytest.fixture(scope="module")
def scene():
    building = build_building(BuildingConfig(seed=0, smoke="light"))
    physics = HexapodPhysics(building.model)
    head = SensorHead(building.model, physics.data)
    yield building, physics, head
    head.close()
    physics.close()


def _look(scene, perception, xy, yaw, tilt, seed, pan=0.0, viewpoint=0):
    building, physics, head = scene
    physics.set_torso_pose(np.array([xy[0], xy[1], 0.1]),
                           np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]))  # fmt: skip
    head.set_head(pan, tilt)
    rng = np.random.default_rng(seed)
    frames = [head.capture(building, rng=rng) for _ in range(2)]
    pose = PlanarPose(float(xy[0]), float(xy[1]), float(yaw))
    return perception.look(frames, pose, pose, None, viewpoint, pan)


def _facing(target_xy, distance, angle):
    xy = np.asarray(target_xy) + distance * np.array([math.cos(angle), math.sin(angle)])
    yaw = math.atan2(target_xy[1] - xy[1], target_xy[0] - xy[0])
    return xy, yaw


def _inside_room(target_xy, room, distance):
    """The first of 16 directions whose point ``distance`` from the target is well inside the room."""
    x0, y0, x1, y1 = room.rect
    for angle in np.linspace(0, 2 * math.pi, 16, endpoint=False):
        xy, yaw = _facing(target_xy, distance, angle)
        if x0 + 0.35 < xy[0] < x1 - 0.35 and y0 + 0.35 < xy[1] < y1 - 0.35:
            return xy, yaw
    raise AssertionError(f"no viewpoint in {room.name}")


def test_estimated_camera_pose_moves_the_camera_with_the_pose_error():
    """Same true and estimated pose: unchanged; an estimate 1 m east and turned 90°: the camera
    1.5 m ahead of the torso moves with it."""
    cam = CameraPose(np.array([1.5, 0.0, 0.4]), np.eye(3))
    same = estimated_camera_pose(cam, PlanarPose(0, 0, 0), PlanarPose(0, 0, 0))
    assert np.allclose(same.position, cam.position) and np.allclose(same.rotation, np.eye(3))
    moved = estimated_camera_pose(cam, PlanarPose(0, 0, 0), PlanarPose(1.0, 0.0, math.pi / 2))
    assert np.allclose(moved.position, [1.0, 1.5, 0.4])
    assert np.allclose(moved.rotation @ [1, 0, 0], [0, 1, 0])


def _clear_views(building, target_xy, room_name, distances=(1.6, 2.0, 2.4)):
    """Robot spots ``distances`` from the target inside its room with a clear view of it
    (``sim.cameras.ClearSpots``): (xy, yaw facing the target), nearest first."""
    clear = ClearSpots(building)
    for distance in distances:
        yield from clear.spots(target_xy, distance, 0.0, room_name)


def test_survivors_found_and_localised_within_half_a_metre(scene, detector):
    """Facing each survivor of seed 0 from a clear spot 1.6-2.4 m away (floor tilt, then level
    for sitting ones, as the mission looks up): person evidence every time, each confirmed
    survivor within 0.5 m of a true head or torso, and the tracker confirms each one."""
    building, physics, _ = scene
    perception = Perception(detector)
    tracker = SurvivorTracker()
    truth = building.layout.survivors
    for k, survivor in enumerate(truth):
        views = list(_clear_views(building, survivor.torso[:2], survivor.room))
        assert len(views) >= 2, f"{survivor.name}: no two clear spots in its room"
        for j, (xy, yaw) in enumerate(views[:: max(1, len(views) // 2)][:2]):
            people = []
            for tilt in (0.35, -0.1):
                view = _look(scene, perception, xy, yaw, tilt, seed=10 * k + j, viewpoint=2 * k + j)
                people += [o for o in view.observations if o.verdict == "person"]
                tracker.add(view.observations)
            assert people, f"{survivor.name} from {np.round(xy, 2)}: no person evidence"
    found = tracker.survivors()
    assert len(found) == len(truth)
    for track in found:
        error = min(np.linalg.norm(track.position - np.asarray(p)) for s in truth for p in (s.head, s.torso))
        assert error < 0.5


@pytest.mark.parametrize("kind", ["pet", "radiator"])
def test_warm_decoys_rejected_with_reason(scene, detector, kind):
    """The pet (38.5 °C, small) and the radiator (50-70 °C, on a wall) are rejected, never people
    (on the first building from seed 0 on that has one)."""
    from firebot.sim.building import generate_layout

    seed = next(s for s in range(50)
                if any(d.kind == kind for d in generate_layout(BuildingConfig(seed=s)).decoys))  # fmt: skip
    building = build_building(BuildingConfig(seed=seed, smoke="light"))
    physics = HexapodPhysics(building.model)
    head = SensorHead(building.model, physics.data)
    decoy = next(d for d in building.layout.decoys if d.kind == kind)
    perception = Perception(detector)
    room = next(r for r in building.layout.rooms if r.name == decoy.room)
    xy, yaw = _inside_room(decoy.footprint.center, room, 1.8)
    view = _look((building, physics, head), perception, xy, yaw, 0.25, seed=5)
    head.close()
    physics.close()
    near = [o for o in view.observations
            if np.linalg.norm(o.position[:2] - np.asarray(decoy.footprint.center)) < 0.8]  # fmt: skip
    assert near, "the decoy was not seen at all"
    assert all(o.verdict != "person" for o in near)
    assert any(o.verdict == "reject" and o.reason for o in near)


def test_fire_reported_with_peak_temperature(scene, detector):
    """A fire reads above 100 °C and is reported as a fire near its true place."""
    building = scene[0]
    fire = building.layout.fires[0]
    spots = [spot for spot in _clear_views(building, fire.center[:2], fire.room, distances=(2.0, 2.5))]
    assert spots, f"no clear spot 2-2.5 m from {fire.name}"
    view = _look(scene, Perception(detector), *spots[0], 0.2, seed=7)
    fires = [o for o in view.observations if o.verdict == "fire"]
    assert fires and max(o.peak_c for o in fires) > 100
    assert min(np.linalg.norm(o.position[:2] - np.asarray(fire.center[:2])) for o in fires) < 1.0


def test_without_the_thermal_cue_people_are_faces_only_and_fires_are_still_seen(scene, detector):
    """``thermal_cue=False`` (the paper's method alone, the benchmark's fused mission): the same
    view of a survivor keeps its CNN faces but holds no thermal observation, and a fire is still
    reported with its peak temperature."""
    building = scene[0]
    survivor = building.layout.survivors[0]
    xy, yaw = next(iter(_clear_views(building, survivor.torso[:2], survivor.room)))
    with_cue = _look(scene, Perception(detector), xy, yaw, 0.35, seed=3)
    without = _look(scene, Perception(detector, thermal_cue=False), xy, yaw, 0.35, seed=3)
    assert any(o.cue == "thermal" and o.verdict == "person" for o in with_cue.observations)
    assert not any(o.cue != "face" and o.verdict != "fire" for o in without.observations)
    faces = [o.box for o in with_cue.observations if o.cue == "face"]
    assert [o.box for o in without.observations if o.cue == "face"] == faces
    fire = building.layout.fires[0]
    spot = next(iter(_clear_views(building, fire.center[:2], fire.room, distances=(2.0, 2.5))))
    fires = [o for o in _look(scene, Perception(detector, thermal_cue=False), *spot, 0.2,
                              seed=7).observations if o.verdict == "fire"]  # fmt: skip
    assert fires and max(o.peak_c for o in fires) > 100


def test_face_at_room_temperature_is_a_poster():
    """Known answer: a face box over a 22 °C patch is rejected as a poster, over 34 °C it is a
    person, over 38 °C an animal."""
    intr = CameraIntrinsics.from_fovy(64, 48, 55.0)
    pose = CameraPose(np.array([0.0, 0.0, 0.5]), np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))
    depth = np.full((48, 64), 2.0, np.float32)
    thermal = np.full((48, 64), 22.0, np.float32)
    box = Detection((20.0, 10.0, 40.0, 30.0), 0.9)
    (poster,) = face_observations([box], thermal, depth, intr, pose, 22.0)
    assert poster.verdict == "reject" and poster.kind == "poster" and "room temperature" in poster.reason
    thermal[10:30, 20:40] = 34.0
    (face,) = face_observations([box], thermal, depth, intr, pose, 22.0)
    assert face.verdict == "person" and face.cue == "face"
    assert face.position[0] == pytest.approx(2.0, abs=0.01)  # 2 m along the camera's view (+x)
    thermal[10:30, 20:40] = 37.0  # a dog's face (38.5 °C, blurred): warmer than a human face reads
    (pet,) = face_observations([box], thermal, depth, intr, pose, 22.0)
    assert pet.verdict == "reject" and pet.kind == "animal_face" and "animal" in pet.reason


def test_a_skin_warm_face_at_floor_level_is_rejected_as_such_not_as_too_cool():
    """A face box at skin temperature on the floor is no head; its reason must say so, not claim
    a reading that contradicts its own numbers ("too cool: 34 °C < 30.5 °C")."""
    intr = CameraIntrinsics.from_fovy(64, 48, 55.0)
    pose = CameraPose(np.array([0.0, 0.0, 0.0]), np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))
    depth = np.full((48, 64), 2.0, np.float32)
    thermal = np.full((48, 64), 22.0, np.float32)
    thermal[14:34, 20:40] = 34.0
    box = Detection((20.0, 14.0, 40.0, 34.0), 0.9)
    (ob,) = face_observations([box], thermal, depth, intr, pose, 22.0)
    assert abs(ob.position[2]) < 0.05
    assert ob.verdict == "reject" and ob.kind == "floor_face"
    assert "floor level" in ob.reason and "too cool" not in ob.reason
    thermal[14:34, 20:40] = 29.0  # cooler than skin reads: that is what "too cool" means
    (cool,) = face_observations([box], thermal, depth, intr, pose, 22.0)
    assert cool.kind == "cool_face" and "29.0 °C < 30.5 °C" in cool.reason
    thermal[14:34, 20:40] = 30.46  # just below the bar: the reason shows the difference
    (just,) = face_observations([box], thermal, depth, intr, pose, 22.0)
    assert just.kind == "cool_face" and "30.46 °C < 30.50 °C" in just.reason
    thermal[14:34, 20:40] = 30.497  # nearer still (seed 323): three decimals
    (nearer,) = face_observations([box], thermal, depth, intr, pose, 22.0)
    assert nearer.kind == "cool_face" and "30.497 °C < 30.500 °C" in nearer.reason, nearer.reason


def test_config_errors_are_clear():
    with pytest.raises(ValueError, match="skin_range_c"):
        PerceptionConfig(skin_range_c=(35.0, 30.0))
    with pytest.raises(ValueError, match="lying_merge_radius_m"):
        PerceptionConfig(lying_merge_radius_m=-1.0)
    with pytest.raises(ValueError, match="person_min_extent_m"):
        PerceptionConfig(person_min_extent_m=3.0)


def _person(xy, viewpoint, pan=0.0, cue="thermal"):
    from firebot.mission.perception import Observation

    position = np.array([xy[0], xy[1], 0.3])
    points = position[None, :] + np.random.default_rng(viewpoint).normal(0, 0.05, (20, 3))
    return Observation(cue, "person", "test", position, points, (0, 0, 10, 10), 33.0, 33.0,
                       kind="person", viewpoint=viewpoint, pan=pan, extent_m=0.9)  # fmt: skip


def test_one_body_seen_as_two_tracks_is_merged_into_one_survivor():
    """Head and legs of one lying body, first seen as two tracks 0.9 m apart, converge as more
    views arrive; once they lie within survivor_merge_radius_m they are one track (the older id),
    with every observation, and the change is reported as a merge."""
    tracker = SurvivorTracker(PerceptionConfig())
    tracker.add([_person((0.0, 0.0), 0)])
    tracker.add([_person((0.9, 0.0), 1)])
    assert len(tracker.unconfirmed()) == 2  # 0.9 m: beyond the merge radius (0.8 m)
    changes = tracker.add([_person((0.7, 0.0), 2)])  # track 1 moves to 0.8 m from track 0
    kinds = [kind for kind, _, _ in changes]
    assert "merge" in kinds
    (track,) = [t for t in tracker.tracks if t.verdict == "person"]
    assert track.id == 0 and track.merged_ids == [1] and len(track.observations) == 3
    second = SurvivorTracker(PerceptionConfig())
    second.add([_person((0.0, 0.0), 0)])
    second.add([_person((1.2, 0.0), 1)])  # two people a body's width and more apart stay two
    second.add([_person((1.1, 0.0), 2)])
    assert len([t for t in second.tracks if t.verdict == "person"]) == 2


def test_a_part_of_a_body_next_to_a_whole_one_is_the_same_person():
    """Feet seen as a 0.65 m region 1.0 m from a whole-body track are that person's (merged);
    the same two as whole bodies 1.0 m apart stay two people."""
    tracker = SurvivorTracker(PerceptionConfig())
    tracker.add([_person((0.0, 0.0), 0)])  # extent 0.9: a whole body
    feet = _person((1.0, 0.0), 1)
    feet.extent_m = 0.65
    changes = tracker.add([feet])
    assert "merge" in [kind for kind, _, _ in changes]
    assert len([t for t in tracker.tracks if t.verdict == "person"]) == 1
    second = SurvivorTracker(PerceptionConfig())
    second.add([_person((0.0, 0.0), 0)])
    second.add([_person((1.0, 0.0), 1)])
    assert len([t for t in second.tracks if t.verdict == "person"]) == 2


def test_a_pets_face_seen_from_afar_is_still_an_animal():
    """A pet's face 3 m away: blurred into the 22 °C room, most of its box reads 35.5 °C (the
    warm quantile is below ``face_max_c``) but its core reads 38 °C: rejected as an animal. A
    human face reads 34 °C with a 34.5 °C peak and stays a person."""
    intr = CameraIntrinsics.from_fovy(64, 48, 55.0)
    pose = CameraPose(np.array([0.0, 0.0, 0.5]), np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))
    depth = np.full((48, 64), 3.0, np.float32)
    thermal = np.full((48, 64), 22.0, np.float32)
    box = Detection((20.0, 10.0, 40.0, 30.0), 0.6)
    thermal[10:30, 20:40] = 35.5
    thermal[16:24, 26:34] = 38.0  # 16 % of the box
    assert np.quantile(thermal[10:30, 20:40], 0.75) < PerceptionConfig().face_max_c
    (pet,) = face_observations([box], thermal, depth, intr, pose, 22.0)
    assert pet.verdict == "reject" and pet.kind == "animal_face"
    thermal[10:30, 20:40] = 34.0
    thermal[18:22, 28:32] = 34.5
    (face,) = face_observations([box], thermal, depth, intr, pose, 22.0)
    assert face.verdict == "person" and face.kind == "face"


def _face(xy, viewpoint, verdict="person", kind="face"):
    from firebot.mission.perception import Observation

    position = np.array([xy[0], xy[1], 0.3])
    return Observation("face", verdict, "test", position, position[None, :], (0, 0, 10, 10), 34.0,
                       38.0 if kind == "animal_face" else 34.2, kind=kind, viewpoint=viewpoint,
                       extent_m=0.15)  # fmt: skip


def test_a_face_beside_a_face_too_warm_for_skin_is_the_animal_seen_from_farther():
    """Confirmed on its face alone, a track 0.4 m from a face rejected as an animal's (or 0.3 m
    from a pet's warm body) is vetoed with the reason; 1.5 m away, or with a person-sized skin
    region of its own, it stands."""
    tracker = SurvivorTracker(PerceptionConfig())
    tracker.add([_face((0.0, 0.0), 0)])
    tracker.add([_face((0.4, 0.0), 1, "reject", "animal_face")])
    (track,) = [t for t in tracker.tracks if t.verdict == "person"]
    assert track.confirmed and tracker.survivors() == []
    ((vetoed, why),) = tracker.vetoed()
    assert vetoed is track and "animal" in why
    far = SurvivorTracker(PerceptionConfig())
    far.add([_face((0.0, 0.0), 0)])
    far.add([_face((1.5, 0.0), 1, "reject", "animal_face")])
    assert len(far.survivors()) == 1
    beside_pet = SurvivorTracker(PerceptionConfig())
    beside_pet.add([_face((0.0, 0.0), 0)])
    beside_pet.add([_face((0.3, 0.0), 0, "reject", "pet")])  # the pet's warm body itself
    assert beside_pet.survivors() == [] and "no human form" in beside_pet.vetoed()[0][1]
    bodied = SurvivorTracker(PerceptionConfig())
    bodied.add([_face((0.0, 0.0), 0), _person((0.1, 0.0), 0)])
    bodied.add([_face((0.4, 0.0), 1, "reject", "animal_face")])
    assert len(bodied.survivors()) == 1


def test_legs_cut_off_by_the_view_belong_to_the_face_a_body_length_away():
    """A body seen only cut off by the view (legs, 1.0 m across, the head out of view) and a
    face 1.5 m from it are one survivor; had the body been seen whole (not cut), they are two."""
    tracker = SurvivorTracker(PerceptionConfig())
    legs = _person((0.0, 0.0), 0)
    legs.extent_m, legs.cut_off, legs.cut_top = 1.0, True, True
    tracker.add([legs])
    changes = tracker.add([_face((1.5, 0.0), 1)])
    assert "merge" in [kind for kind, _, _ in changes]
    assert len([t for t in tracker.tracks if t.verdict == "person"]) == 1
    second = SurvivorTracker(PerceptionConfig())
    whole = _person((0.0, 0.0), 0)
    whole.extent_m = 1.0
    second.add([whole])
    second.add([_face((1.5, 0.0), 1)])
    assert len([t for t in second.tracks if t.verdict == "person"]) == 2


def test_a_lying_survivors_legs_seen_apart_from_her_face_are_her_body_not_a_second_survivor():
    """Light seed 1: a side-lying survivor's face 0.37 m above the floor, and 1.34 m from it a
    0.6 m skin region whose top is 0.45 m (her legs, seen from other viewpoints), confirmed on
    its own. They are one survivor. The same region beside a sitting survivor's face (0.8 m up),
    a region reaching 0.8 m, a whole body (1.0 m across) or one with a hand of its own stay apart."""

    def legs(viewpoint, extent=0.6, top=0.45):
        ob = _person((1.34, 0.0), viewpoint)
        ob.extent_m, ob.top_m = extent, top
        return ob

    def face(z):
        ob = _face((0.0, 0.0), 9)
        ob.position = np.array([0.0, 0.0, z])
        return ob

    def people(face_z=0.37, **region):
        tracker = SurvivorTracker(PerceptionConfig())
        tracker.add([legs(0, **region)])
        tracker.add([legs(1, **region)])
        tracker.add([face(face_z)])
        return [t for t in tracker.tracks if t.verdict == "person"]

    (one,) = people()
    assert one.lying_head(0.6) and len(one.observations) == 3
    assert one.position[:2] == pytest.approx([0.0, 0.0])  # her face places her
    assert len(people(face_z=0.8)) == 2  # sitting: her head is no lying body's end
    assert len(people(top=0.8)) == 2
    assert len(people(extent=1.0)) == 2
    tracker = SurvivorTracker(PerceptionConfig())
    hand = _face((1.3, 0.1), 2, kind="hand")
    tracker.add([legs(0), hand])
    tracker.add([face(0.37)])
    assert len([t for t in tracker.tracks if t.verdict == "person"]) == 2


def test_a_regions_extent_and_rim_use_only_what_lies_at_its_range():
    """A 0.55 m pet's blurred rim lands on the wall 1.5 m behind it: the region's points split
    at the range gap and its largest group (the pet) measures it; a body lying end-on, whose
    range runs continuously over 1.7 m, stays whole. Hot border cells count as the region's rim
    only where their depth puts them beside it."""
    from firebot.mission.perception import _extent, _main_depth_cluster, _within

    rng = np.random.default_rng(0)
    pet = np.c_[rng.uniform(2.0, 2.2, 60), rng.uniform(-0.27, 0.27, 60), rng.uniform(0.1, 0.4, 60)]
    wall = np.c_[rng.uniform(3.6, 3.7, 15), rng.uniform(-0.3, 0.3, 15), rng.uniform(0.1, 0.5, 15)]
    region = np.vstack([pet, wall])
    assert _extent(region) > 1.3
    main = _main_depth_cluster(region, region[:, 0], 0.3)
    assert len(main) == 60 and _extent(main) < 0.6
    lying = np.c_[np.linspace(1.5, 3.2, 80), rng.uniform(-0.2, 0.2, 80), rng.uniform(0.05, 0.3, 80)]
    assert len(_main_depth_cluster(lying, lying[:, 0], 0.3)) == 80

    world = np.full((2, 3, 3), np.nan)
    world[0, 0] = (2.1, 0.3, 0.2)  # beside the pet
    world[0, 1] = (4.5, 0.3, 0.0)  # heated floor far behind it
    hot = np.array([[True, True, True], [False, False, False]])  # [0, 2] has no depth
    assert _within(world, hot, pet, 0.3).tolist() == [[True, False, False], [False, False, False]]


def test_a_face_beyond_the_depths_reach_is_ranged_by_its_size_not_by_nearer_depth():
    """Dense smoke: the face 2.5 m away has no depth, and the only depth in its box is the floor
    0.9 m in front. It is placed by its size (a 0.16 m face 30 px wide at f = 461 px) near
    2.5 m, marked so, not at 0.9 m."""
    intr = CameraIntrinsics.from_fovy(640, 480, 55.0)
    pose = CameraPose(np.array([0.0, 0.0, 0.5]), np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))
    depth = np.zeros((480, 640), np.float32)
    depth[126:130, 300:330] = 0.9  # near floor pixels at the box's bottom
    thermal = np.full((480, 640), 22.0, np.float32)
    thermal[100:126, 300:330] = 34.0
    z_true = intr.fx * 0.16 / 30.0
    box = Detection((300.0, 100.0, 330.0, 130.0), 0.8)
    (face,) = face_observations([box], thermal, depth, intr, pose, 22.0)
    assert face.verdict == "person" and face.placement == "face_size" and "size" in face.reason
    assert face.position[0] == pytest.approx(z_true, rel=0.01) and z_true > 2.0


def _wall_view(body_c: float, around_c: float):
    """A 640×480 view of a flat scene 2 m ahead: a 0.9 × 0.5 m patch at ``body_c`` in the middle,
    ``around_c`` round it, nothing hotter."""
    intr = CameraIntrinsics.from_fovy(640, 480, 55.0)
    pose = CameraPose(np.array([0.0, 0.0, 0.5]), np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))
    depth = np.full((480, 640), 2.0, np.float32)
    thermal = np.full((480, 640), 22.0, np.float32)
    half_w, half_h = int(0.45 * intr.fx / 2.0), int(0.25 * intr.fy / 2.0)
    cy, cx = 240 + 2 * half_h, 320  # the patch's bottom row 0.5 m below the camera: on the floor
    thermal[cy - 2 * half_h - 40:cy + 40, cx - half_w - 40:cx + half_w + 40] = around_c
    thermal[cy - 2 * half_h:cy, cx - half_w:cx + half_w] = body_c
    return thermal, depth, intr, pose


def test_a_skin_region_no_warmer_than_its_surroundings_is_not_a_body():
    """A 33 °C patch over a 22 °C room is a person region; the same patch inside a 37.6 °C surface
    (above the skin band, below the 38 °C of hot things: a stove's body seen through dense smoke,
    seed 1) reads −4.6 °C against its border and is rejected with the reason."""
    from firebot.mission.perception import thermal_regions

    body = [o for o in thermal_regions(*_wall_view(33.0, 22.0), 22.0) if o.cue == "thermal"]
    assert body and body[0].verdict == "person", [o.reason for o in body]
    rim = [o for o in thermal_regions(*_wall_view(33.0, 37.6), 22.0) if o.cue == "thermal"]
    assert rim and all(o.verdict == "reject" for o in rim)
    assert any(o.kind == "warm_surface" and "no warmer" in o.reason for o in rim), [o.reason for o in rim]


def test_a_fire_beyond_the_depths_reach_is_placed_where_it_meets_the_floor():
    """Dense smoke: no depth at all, a 500 °C fire 2 m ahead standing on the floor. It is still
    a fire, placed by its floor contact within 0.3 m of its base (its heated surroundings are
    only vetoed when the fire is known)."""
    from firebot.mission.perception import thermal_regions

    thermal, depth, intr, pose = _wall_view(500.0, 22.0)
    depth[:] = 0.0
    fires = [o for o in thermal_regions(thermal, depth, intr, pose, 22.0) if o.verdict == "fire"]
    assert len(fires) == 1 and fires[0].placement == "floor_contact" and "floor contact" in fires[0].reason
    assert abs(fires[0].position[0] - 2.0) < 0.3 and abs(fires[0].position[1]) < 0.1


def test_two_people_on_either_side_of_a_wall_stay_two():
    """Two survivors in neighbouring rooms, 0.6 m apart through the wall between them (seed 4),
    are two tracks with the plan's walls known; through a doorway the same two merge."""
    plan = {
        "extent": (0.0, 0.0, 4.0, 4.0),
        "rooms": [{"name": "west", "rect": (0.0, 0.0, 2.0, 4.0)},
                  {"name": "east", "rect": (2.0, 0.0, 4.0, 4.0)}],
        "walls": [{"center": (2.0, 3.0), "half": (0.06, 1.0), "yaw": 0.0}],  # a door below y = 2
        "doorways": [],
    }  # fmt: skip
    tracker = SurvivorTracker(PerceptionConfig())
    tracker.set_walls(plan)
    tracker.add([_person((1.7, 3.0), 0)])
    tracker.add([_person((2.3, 3.0), 1)])
    assert len([t for t in tracker.tracks if t.verdict == "person"]) == 2
    assert tracker.across_wall((1.7, 3.0), (2.3, 3.0)) and not tracker.across_wall((1.7, 1.0), (2.3, 1.0))
    assert not tracker.across_wall((2.0, 3.0), (1.5, 3.0))  # an end inside the wall (pose error)
    through_door = SurvivorTracker(PerceptionConfig())
    through_door.set_walls(plan)
    through_door.add([_person((1.7, 1.0), 0)])
    through_door.add([_person((2.3, 1.0), 1)])
    assert len([t for t in through_door.tracks if t.verdict == "person"]) == 1


def test_a_face_box_as_small_as_a_hand_is_a_hand():
    """At skin temperature, a 0.16 m face box 1.4 m away is a face; a 0.08 m one (a hand, which
    the CNN takes for a face next to sitting and lying people) is a hand: person evidence that
    does not place the survivor while a face does."""
    intr = CameraIntrinsics.from_fovy(640, 480, 55.0)
    pose = CameraPose(np.array([0.0, 0.0, 0.5]), np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))
    depth = np.full((480, 640), 1.4, np.float32)
    thermal = np.full((480, 640), 22.0, np.float32)
    thermal[200:260, 300:360] = 34.0
    for width_m, kind in ((0.16, "face"), (0.08, "hand")):
        px = width_m * intr.fx / 1.4
        box = Detection((300.0, 200.0, 300.0 + px, 200.0 + px), 0.8)
        (ob,) = face_observations([box], thermal, depth, intr, pose, 22.0)
        assert ob.kind == kind and ob.verdict == "person", ob.reason
    assert "hand" in ob.reason
    face, hand = _face((0.0, 0.0), 0), _face((0.5, 0.0), 1)
    hand.kind, hand.position = "hand", np.array([0.5, 0.0, 0.6])  # held higher than the head
    tracker = SurvivorTracker(PerceptionConfig())
    tracker.add([face, hand])
    (track,) = tracker.survivors()
    assert np.allclose(track.position[:2], (0.0, 0.0))


def test_a_face_ranged_only_by_its_size_is_a_candidate_not_a_survivor():
    """A face with no depth of its own (placement face_size) does not confirm a survivor alone:
    it is a candidate for a second look from near; with depth the same face confirms."""
    coarse = _face((2.0, 0.0), 0)
    coarse.placement = "face_size"
    tracker = SurvivorTracker(PerceptionConfig())
    tracker.add([coarse])
    assert tracker.survivors() == [] and len(tracker.relook_candidates()) == 1
    tracker.add([_face((2.1, 0.0), 1000)])
    assert len(tracker.survivors()) == 1


def test_a_ranged_face_above_a_body_part_placed_by_depth_from_elsewhere_is_the_head():
    """Dense smoke: a face at skin temperature beyond the depth's reach (ranged by its size)
    0.35 m from a partial region the depth placed from another viewpoint confirms the survivor,
    and the face places her head, not the part (dense seed 0: the parts 0.4-0.7 m off, the
    face 0.19 m). From the same viewpoint, 0.9 m from the part, or below it, it confirms
    nothing; where the depth placed a hand, a ranged face far from it does not move the
    position off the hand."""
    def partial(xy, viewpoint):
        ob = _person(xy, viewpoint)
        ob.kind, ob.extent_m = "partial", 0.46
        return ob

    def ranged(xy, viewpoint):
        ob = _face(xy, viewpoint)
        ob.placement = "face_size"
        return ob

    tracker = SurvivorTracker(PerceptionConfig())
    tracker.add([partial((3.0, 1.9), 4)])
    assert tracker.survivors() == []
    tracker.add([ranged((2.8, 2.2), 1006)])
    (track,) = tracker.survivors()
    assert np.allclose(track.position[:2], (2.8, 2.2))

    low = ranged((2.8, 2.2), 1006)
    low.position = np.array([2.8, 2.2, 0.0])  # below the placed part (0.3 m): not a head
    for face in (ranged((2.8, 2.2), 4), ranged((3.0, 2.8), 1006), low):
        alone = SurvivorTracker(PerceptionConfig())
        alone.add([partial((3.0, 1.9), 4)])
        alone.add([face])
        assert alone.survivors() == [], face.position

    with_hand = SurvivorTracker(PerceptionConfig())
    hand = _face((3.0, 2.0), 5, kind="hand")
    with_hand.add([partial((3.0, 1.7), 4), hand])
    with_hand.add([ranged((3.4, 1.3), 1006)])  # 0.57 m from the part, 0.81 m from the hand
    (track,) = with_hand.survivors()
    assert np.allclose(track.position[:2], (3.0, 2.0))


def test_a_hand_in_full_view_below_a_cut_off_body_does_not_place_the_head():
    """A sitting survivor seen from near: her hand on her lap in full view (0.26 m up) and her
    body cut by the view's edge (0.76 m up, dense seed 4). The cut view places her, not the
    hand; a hand at the body's height still does (a head seen in part reads as a hand)."""
    def cut_body(z):
        ob = _person((0.6, 1.2), 5)
        ob.extent_m, ob.cut_off = 0.63, True
        ob.position = np.array([0.6, 1.2, z])
        ob.points = ob.points - [0.0, 0.0, 0.3 - z]
        return ob

    for hand_z, expected in ((0.26, (0.6, 1.2)), (0.76, (0.42, 1.37))):
        hand = _face((0.42, 1.37), 5, kind="hand")
        hand.position = np.array([0.42, 1.37, hand_z])
        tracker = SurvivorTracker(PerceptionConfig())
        tracker.add([hand, cut_body(0.76)])
        (track,) = tracker.survivors()
        assert np.allclose(track.position[:2], expected, atol=0.01), (hand_z, track.position)


def test_a_body_touching_a_nearer_warm_thing_in_the_image_is_a_region_of_its_own():
    """A survivor slumped on a sofa 2.7 m away, seen beside a warm cabinet 1 m away with a hot
    core (seed 33): in the image the two are one skin-temperature region, which the cabinet
    measured, and the body was rejected with it as a hot thing's rim. Split at the range gap,
    the body is a person region at its own range, and the cabinet is still rejected. A blurred
    rim one cell wide on the wall behind a body is no region of its own."""
    from firebot.mission.perception import thermal_regions

    intr = CameraIntrinsics.from_fovy(640, 480, 55.0)
    pose = CameraPose(np.array([0.0, 0.0, 0.5]), np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))
    depth = np.full((480, 640), 4.0, np.float32)
    thermal = np.full((480, 640), 22.0, np.float32)
    depth[180:420, 150:330], thermal[180:420, 150:330] = 1.0, 35.0  # the cabinet
    thermal[260:330, 200:280] = 45.0  # its hot core
    depth[150:330, 330:470], thermal[150:330, 330:470] = 2.7, 31.0  # the body beside it
    found = [o for o in thermal_regions(thermal, depth, intr, pose, 22.0) if o.cue == "thermal"]
    people = [o for o in found if o.verdict == "person"]
    assert len(people) == 1, [o.reason for o in found]
    assert people[0].position[0] == pytest.approx(2.7, abs=0.05) and people[0].extent_m > 0.6
    assert any(o.verdict == "reject" and o.position[0] < 1.2 for o in found), [o.reason for o in found]

    rim = np.zeros((480, 640), bool)
    rim[146:334, 326:474] = True
    rim[150:330, 330:470] = False
    depth[rim], thermal[rim] = 4.0, 30.0  # the body's blur, on the wall behind
    again = [o for o in thermal_regions(thermal, depth, intr, pose, 22.0) if o.cue == "thermal"]
    assert not [o for o in again if o.position[0] > 3.5], [o.reason for o in again]


def test_a_warm_region_lying_on_a_wall_of_the_plan_is_the_wall():
    """A skin-temperature region whose points lie on the plan's wall (seed 37: 1.2 m across on
    the wall behind a slumped survivor) is rejected as the wall; a body sitting against the same
    wall, its front 0.3 m out, is still a person. Without the plan nothing is rejected so."""
    plan = {
        "extent": (0.0, 0.0, 4.0, 4.0),
        "rooms": [{"name": "west", "rect": (0.0, 0.0, 2.0, 4.0)},
                  {"name": "east", "rect": (2.0, 0.0, 4.0, 4.0)}],
        "walls": [{"center": (2.0, 2.0), "half": (0.06, 2.0), "yaw": 0.0}],
        "doorways": [],
    }  # fmt: skip
    on_wall = _person((1.92, 2.0), 0)
    on_wall.points[:, 0] = np.random.default_rng(1).uniform(1.88, 1.95, len(on_wall.points))
    tracker = SurvivorTracker(PerceptionConfig())
    tracker.set_walls(plan)
    (kind, track, ob), = tracker.add([on_wall])
    assert kind == "reject" and track.verdict == "reject" and ob.kind == "warm_wall", ob.reason
    assert "wall on the floor plan" in ob.reason
    changes = tracker.add([_person((1.64, 3.0), 1)])
    assert changes[0][0] == "detection" and changes[0][1].verdict == "person"
    plain = SurvivorTracker(PerceptionConfig())
    assert plain.add([on_wall])[0][0] == "detection"


def test_a_lying_bodys_head_is_the_skin_blob_at_an_end_of_its_length():
    """A body lying across the view 2 m away, 1.7 m long: a small skin blob at one end (the
    head) and a larger one in the middle (a hand by the hip). The head places it, not the
    larger hand (seed 5: placed 0.58 m off by such a blob); without the rule the hand does.
    A sitting body (top above ``lying_max_top_m``) keeps its largest blob."""
    from firebot.mission.perception import thermal_regions

    intr = CameraIntrinsics.from_fovy(640, 480, 55.0)
    pose = CameraPose(np.array([0.0, 0.0, 0.5]), np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))
    depth = np.full((480, 640), 6.5, np.float32)
    thermal = np.full((480, 640), 22.0, np.float32)
    depth[262:345, 124:516], thermal[262:345, 124:516] = 2.0, 30.0  # 0.05-0.41 m up, y ±0.85 m
    thermal[290:318, 124:150] = 34.5  # the head, at the +y end
    thermal[296:336, 296:346] = 34.5  # a larger hand, mid-body

    def person(config):
        found = thermal_regions(thermal, depth, intr, pose, 22.0, config)
        (ob,) = [o for o in found if o.verdict == "person"]
        return ob

    body = person(PerceptionConfig())
    assert body.top_m <= PerceptionConfig().lying_max_top_m and body.extent_m > 1.5
    assert body.position[1] > 0.6, body.position
    hand = person(PerceptionConfig(head_end_fraction=None))
    assert abs(hand.position[1]) < 0.2, hand.position
    sitting = person(PerceptionConfig(lying_max_top_m=0.3))
    assert abs(sitting.position[1]) < 0.2, sitting.position


def test_a_bodys_head_is_sought_only_at_the_bodys_own_range():
    """Seed 1: a relook from a survivor's feet sees her legs 1.2 m away and, beyond them, a
    radiator 2.5 m away whose blur lifts the cells between them to 33 °C. In the image those
    cells are part of her skin region; her legs measure it. The warmest blob, taken as her head,
    was that blur, and placed her on the radiator. Only the cells at her range may hold it."""
    from firebot.mission.perception import thermal_regions

    intr = CameraIntrinsics.from_fovy(640, 480, 55.0)
    pose = CameraPose(np.array([0.0, 0.0, 0.5]), np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))
    depth = np.full((480, 640), 6.0, np.float32)
    thermal = np.full((480, 640), 22.0, np.float32)
    depth[200:330, 60:330], thermal[200:330, 60:330] = 1.2, 29.0  # her legs
    depth[200:330, 330:350], thermal[200:330, 330:350] = 2.5, 33.0  # the radiator's blur
    depth[200:330, 350:450], thermal[200:330, 350:450] = 2.5, 40.0  # the radiator
    found = thermal_regions(thermal, depth, intr, pose, 22.0)
    people = [o for o in found if o.verdict == "person"]
    assert len(people) == 1, [o.reason for o in found]
    assert people[0].position[0] == pytest.approx(1.2, abs=0.1), people[0].position


def test_a_skin_region_warmer_than_skin_is_an_animals_body():
    """Seed 3: a dog (38.5 °C) 2.5 m away blurs below the 38 °C of hot things into a 0.6 m
    region at 33-37 °C, and a hand beside it confirmed it as a survivor. A region that warm is
    no clothed body (29-30 °C, its bare skin at most 34 °C): it is rejected as an animal. A body
    of the same size and shape at clothing temperature, with a skin-warm head, is a person."""
    from firebot.mission.perception import thermal_regions

    intr = CameraIntrinsics.from_fovy(640, 480, 55.0)
    pose = CameraPose(np.array([0.0, 0.0, 0.5]), np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))
    depth = np.full((480, 640), 6.0, np.float32)
    depth[260:335, 210:330] = 2.5  # 0.64 m across, 0.05-0.4 m above the floor

    def found(rim_c, core_c):
        thermal = np.full((480, 640), 22.0, np.float32)
        thermal[260:335, 210:330] = rim_c
        thermal[275:320, 240:300] = core_c
        return [o for o in thermal_regions(thermal, depth, intr, pose, 22.0) if o.cue == "thermal"]

    (pet,) = found(33.0, 37.2)
    assert pet.verdict == "reject" and pet.kind == "pet" and "animal" in pet.reason, pet.reason
    (body,) = found(29.2, 33.8)
    assert body.verdict == "person", body.reason


def test_a_hand_alone_beside_a_small_warm_region_is_no_survivor():
    """A CNN box the width of a hand at skin temperature and a 0.46 m partial region (seed 40: a
    warm pet, confirmed) do not confirm a survivor: the track is left for a second look. A hand
    with a person-sized region, or hands from two directions, still do."""
    def partial(xy, viewpoint):
        ob = _person(xy, viewpoint)
        ob.kind, ob.extent_m = "partial", 0.46
        return ob

    tracker = SurvivorTracker(PerceptionConfig())
    tracker.add([partial((1.0, 3.5), 0)])
    tracker.add([_face((1.05, 3.5), 1, kind="hand")])
    assert tracker.survivors() == []
    assert tracker.unconfirmed() and tracker.relook_candidates()

    with_body = SurvivorTracker(PerceptionConfig())
    with_body.add([_person((1.0, 3.5), 0)])
    with_body.add([_face((1.05, 3.5), 1, kind="hand")])
    assert len(with_body.survivors()) == 1

    two_hands = SurvivorTracker(PerceptionConfig())
    two_hands.add([_face((1.0, 3.5), 0, kind="hand")])
    two_hands.add([_face((1.05, 3.5), 1, kind="hand")])
    assert len(two_hands.survivors()) == 1


@pytest.mark.parametrize("hot_c, edge_c", [(600.0, 150.0), (78.0, 45.0)])
def test_a_fire_behind_a_body_is_placed_at_its_flames_and_the_body_is_not_its_rim(hot_c, edge_c):
    """Seed 51: flames 7 m away (beyond ``max_depth_m``) beside a survivor 2 m away in the image;
    the optics' blur lifts her edge to 150 °C. The fire is placed at its flames, not on her, and
    her region is a person, not the halo of a hot object. So too beside a 78 °C heated wall far
    behind her (seed 42). The same blurred edge on a hot thing at her own range (a fire or a
    radiator she lies against) still makes her region its rim."""
    from firebot.mission.perception import thermal_regions

    intr = CameraIntrinsics.from_fovy(640, 480, 55.0)
    pose = CameraPose(np.array([0.0, 0.0, 0.5]), np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))

    def view(flames_m):
        depth = np.full((480, 640), 7.5, np.float32)  # the far wall
        thermal = np.full((480, 640), 22.0, np.float32)
        depth[200:300, 220:400] = 2.0  # her body: 0.78 × 0.43 m at 2 m
        thermal[200:300, 220:400] = 30.0
        thermal[200:300, 392:400] = edge_c  # her edge beside the hot thing, blurred
        depth[180:300, 400:440] = flames_m
        thermal[180:300, 400:440] = hot_c
        return thermal_regions(thermal, depth, intr, pose, 22.0)

    out = view(7.0 if hot_c > 100 else 5.0)
    if hot_c > 100:
        (fire,) = [o for o in out if o.verdict == "fire"]
        assert fire.position[0] == pytest.approx(7.0, abs=0.3), fire.position
    body = [o for o in out if o.cue == "thermal"]
    assert body and body[0].verdict == "person", [o.reason for o in body]
    beside = [o for o in view(2.1) if o.cue == "thermal"]
    assert beside and beside[0].kind == "halo", [o.reason for o in beside]


def test_a_body_as_warm_as_the_fires_heated_surroundings_keeps_its_own_temperature():
    """Seed 53: a survivor 0.4 m in front of a wall that flames 2 m away heat to her clothing's
    30 °C. Her region is no warmer than its border, but its reading does not fall off away from
    the fire in view, so it is a person; the heated wall's reading does (−16 °C/m). Without the
    fire in view the same body is a warm surface, as before."""
    from firebot.mission.perception import _grid_points, thermal_regions

    intr = CameraIntrinsics.from_fovy(640, 480, 55.0)
    pose = CameraPose(np.array([0.0, 0.0, 0.5]), np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))

    def view(fire_in_view):
        depth = np.full((480, 640), 2.4, np.float32)  # the wall
        world, _, _, _ = _grid_points(depth, intr, pose, 1)
        fire_xy = np.array([2.4, 1.6])  # flames at the wall, left of the view's middle
        d = np.hypot(world[..., 0] - fire_xy[0], world[..., 1] - fire_xy[1])
        thermal = (22.0 + 800.0 * np.exp(-d / 0.6)).astype(np.float32)
        flames = (d < 0.3) & (world[..., 2] < 0.8)
        thermal[flames] = 600.0
        if not fire_in_view:  # the flames and the wall hotter than skin out of the view
            thermal = np.minimum(thermal, 37.0)
        body = (slice(220, 330), slice(380, 560))  # 0.8 × 0.5 m, 2.0-2.8 m from the flames
        depth[body] = 2.0
        thermal[body] = 30.0
        return thermal_regions(thermal, depth, intr, pose, 22.0)

    regions = [o for o in view(True) if o.cue == "thermal"]
    people = [o for o in regions if o.verdict == "person"]
    assert len(people) == 1 and "does not fall off" in people[0].reason, [o.reason for o in regions]
    assert people[0].position[0] == pytest.approx(2.0, abs=0.1)
    from firebot.mission.perception import fire_gradient_c_per_m

    cfg = PerceptionConfig()
    wall = np.c_[np.full(50, 2.4), np.linspace(-0.5, 0.3, 50), np.full(50, 0.5)]
    wall_c = 22.0 + 800.0 * np.exp(-np.hypot(wall[:, 0] - 2.4, wall[:, 1] - 1.6) / 0.6)
    assert fire_gradient_c_per_m(wall, wall_c, [[2.4, 1.6]], cfg) < -cfg.heated_min_gradient_c_per_m
    assert abs(fire_gradient_c_per_m(wall, np.full(50, 30.0), [[2.4, 1.6]], cfg)) < 0.1
    alone = [o for o in view(False) if o.cue == "thermal" and abs(o.position[0] - 2.0) < 0.1]
    assert alone and all(o.verdict == "reject" for o in alone), [o.reason for o in alone]


def test_a_pet_in_front_of_a_far_fire_is_still_a_hot_thing_whose_rim_is_no_body():
    """Seed 42: a 38.5 °C pet 1.5 m away overlaps a 740 °C fire 5 m behind it in the image, so
    the two are one hot region. The pet's hot body reaches beyond the blur of the flames, so its
    skin-warm rim is still the rim of a hot thing, not a body in front of a fire."""
    from firebot.mission.perception import _only_blur_here, thermal_regions

    intr = CameraIntrinsics.from_fovy(640, 480, 55.0)
    pose = CameraPose(np.array([0.0, 0.0, 0.5]), np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))
    depth = np.full((480, 640), 7.0, np.float32)
    thermal = np.full((480, 640), 22.0, np.float32)
    depth[120:200, 200:440] = 6.5  # the flames
    thermal[120:200, 200:440] = 740.0
    depth[180:300, 240:400] = 1.5  # the pet, in front of the flames' lower edge
    thermal[180:300, 240:400] = 38.6
    thermal[300:316, 240:400] = 33.0  # its blurred rim on the floor-level band below it
    depth[300:316, 240:400] = 1.5
    out = thermal_regions(thermal, depth, intr, pose, 22.0)
    rims = [o for o in out if o.cue == "thermal"]
    assert rims and all(o.verdict == "reject" and o.kind == "halo" for o in rims), [o.reason for o in rims]
    # the test itself: a hot region whose near cells reach past the blur is not blur alone
    part = np.zeros((10, 10), bool)
    part[0:5, :] = True
    cell_range = np.full((10, 10), 6.5)
    cell_range[3:5, :] = 1.5  # two rows of blur at the near range
    assert _only_blur_here(part, cell_range, 2.0, np.ones((3, 3), bool))
    part[0:9, :] = True
    cell_range[3:9, :] = 1.5  # six rows: a hot thing of its own
    assert not _only_blur_here(part, cell_range, 2.0, np.ones((3, 3), bool))


def test_a_face_on_a_wall_of_the_plan_is_no_persons_face(scene):
    """Seed 61: the CNN scored 0.53 on a pattern on a corridor wall heated to 32 °C and it was
    reported as a survivor. A face whose points lie on a wall of the plan is rejected; the same
    face 0.15 m out from the wall (a head against it) is still a person's."""
    building = scene[0]
    tracker = SurvivorTracker(PerceptionConfig())
    tracker.set_walls(building.layout.floor_plan())
    wall = next(w for w in building.layout.walls if w.half[0] > 1.0 and w.yaw == 0.0)
    surface_y = wall.center[1] + wall.half[1]  # its +y face

    def face_at(offset):
        ob = _face((wall.center[0], surface_y + offset), viewpoint=0)
        points = np.array([[wall.center[0] + dx, surface_y + offset, 0.4 + dz]
                           for dx in (-0.05, 0.0, 0.05) for dz in (-0.05, 0.0, 0.05)])
        return dataclasses.replace(ob, points=points, position=points.mean(axis=0))

    on_wall = tracker._on_a_wall(face_at(0.005))
    assert on_wall.verdict == "reject" and on_wall.kind == "wall_face", on_wall.reason
    out_from_it = tracker._on_a_wall(face_at(0.15))
    assert out_from_it.verdict == "person", out_from_it.reason


def test_a_piece_of_a_region_split_by_range_is_not_measured_against_its_other_pieces():
    """Seed 313 (not tuned on): the chest of a survivor lying on her back, 2.0 m away, and her
    legs nearer, 1.1-1.2 m away, are one skin-temperature region in the image, all at clothing
    temperature. Split by range, the chest's border was mostly her legs (+0.4 °C over them),
    and it was rejected as a surface no warmer than its surroundings. Skin-warm things nearer
    than it hide it; they are not its surroundings (a heated wall behind a body is:
    ``test_a_body_as_warm_as_the_fires_heated_surroundings_keeps_its_own_temperature``)."""
    from firebot.mission.perception import thermal_regions

    intr = CameraIntrinsics.from_fovy(640, 480, 55.0)
    pose = CameraPose(np.array([0.0, 0.0, 0.5]), np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))
    depth = np.full((480, 640), 6.5, np.float32)
    thermal = np.full((480, 640), 22.0, np.float32)
    depth[240:345, 150:450], thermal[240:345, 150:450] = 1.2, 29.0  # legs and arm, nearer
    depth[240:300, 200:400] = 2.0  # the chest, framed by them on three sides
    found = thermal_regions(thermal, depth, intr, pose, 22.0)
    chest = [o for o in found if o.position[0] == pytest.approx(2.0, abs=0.15)]
    assert chest and all(o.verdict == "person" for o in chest), [o.reason for o in found]
    assert chest[0].contrast_c > 5.0, chest[0].contrast_c


def test_a_near_bodys_reading_on_what_lies_behind_it_is_no_skin_region():
    """A body 2 m away and, beside it, the same 33 °C registered onto pixels the thermal camera
    cannot see (a nearer body's reading thrown onto the wall behind): given as ``occluded``,
    those pixels make no region, and the body is still found; not given, they are a second
    "person"."""
    from firebot.mission.perception import thermal_regions

    thermal, depth, intr, pose = _wall_view(33.0, 22.0)
    rows, cols = np.nonzero(thermal == 33.0)
    ghost = np.zeros(thermal.shape, bool)
    ghost[rows.min():rows.max() + 1, 10:cols.min() - 90] = True
    thermal[ghost] = 33.0
    def people(**kw):
        return [o for o in thermal_regions(thermal, depth, intr, pose, 22.0, **kw)
                if o.cue == "thermal" and o.verdict == "person"]  # fmt: skip

    assert len(people()) == 2
    (body,) = people(occluded=ghost)
    assert body.position[1] == pytest.approx(0.0, abs=0.1)  # the body in the middle, not the ghost
