"""The sensor head: the head's physics, frame sets, depth model, registration, colour fusion."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from firebot.sim.cameras import (
    RGBDCameraConfig,
    SensorHead,
    SensorHeadConfig,
    write_viewpoints,
)
from firebot.sim.head import HeadConfig, robot_spec_with_head
from firebot.sim.model import ACTUATOR_NAMES, load_model
from firebot.sim.physics import HexapodPhysics
from firebot.sim.sensor_scene import SensorSceneConfig, build_sensor_test_scene
from firebot.sim.thermal_registration import mask_iou, register_thermal, registration_maps


def _walker_api():
    from firebot.locomotion.gaits.generator import preset
    from firebot.locomotion.gaits.walker import MeasureConfig, Walker, measure_preset
    return preset, MeasureConfig, Walker, measure_preset


@pytest.fixture(scope="module")
def scene():
    return build_sensor_test_scene()


@pytest.fixture(scope="module")
def head(scene):
    physics = HexapodPhysics(scene.model)
    sensor_head = SensorHead(scene.model, physics.data, SensorHeadConfig(truth=True))
    yield sensor_head
    sensor_head.close()


def test_head_has_its_mass_and_servos_and_the_tripod_still_walks():
    """The head adds 0.272 kg and two servos after the 18 leg servos; the tripod gait walks at
    ≥ 85 % of its head-less speed with it and does not fall."""
    model = robot_spec_with_head().compile()
    bare = load_model()
    assert model.nu == bare.nu + 2
    names = [model.actuator(i).name for i in range(model.nu)]
    assert names[:18] == list(ACTUATOR_NAMES) and names[18:] == ["head_pan", "head_tilt"]
    added = float(model.body_mass.sum() - bare.body_mass.sum())
    assert added == pytest.approx(HeadConfig().total_mass_kg) and added == pytest.approx(0.272)
    camera = model.camera("head_rgbd_camera").id
    data = mujoco.MjData(model)
    physics = HexapodPhysics(model)
    data = physics.data
    assert 0.38 < data.cam_xpos[camera][2] < 0.5
    preset, MeasureConfig, Walker, measure_preset = _walker_api()
    measure = MeasureConfig(warmup_cycles=0.5, duration_s=2.5)
    results = {}
    for label, m in (("bare", bare), ("head", model)):
        metrics, _ = measure_preset(Walker(HexapodPhysics(m)), preset("tripod"), measure)
        results[label] = metrics
    assert results["bare"]["forward_speed_m_s"] > 0.05
    assert results["head"]["forward_speed_m_s"] >= 0.85 * results["bare"]["forward_speed_m_s"]
    assert not results["head"]["fell"]
    assert results["head"]["max_tilt_deg"] < 15


def test_frame_set_shapes_and_same_seed_same_frames(scene, head):
    """Shapes and dtypes of a frame set; the same rng seed gives identical images bit for bit,
    another seed different noise."""
    scene.place_person(head.data, 2.0)
    head.set_head(0.0, 0.25)
    first = head.capture(scene, rng=11)
    second = head.capture(scene, rng=11)
    other = head.capture(scene, rng=12)
    assert first.rgb.shape == (480, 640, 3) and first.rgb.dtype == np.uint8
    assert first.depth.shape == (480, 640) and first.depth.dtype == np.float32
    assert first.thermal_counts.shape == (120, 160) and first.thermal_counts.dtype == np.uint16
    assert first.thermal_c.shape == (120, 160) and first.thermal_c.dtype == np.float32
    assert first.thermal_display.shape == (120, 160) and first.thermal_display.dtype == np.uint8
    assert first.thermal_intrinsics.horizontal_fov_deg == pytest.approx(57.0, abs=0.2)
    assert first.rgbd_intrinsics.horizontal_fov_deg == pytest.approx(69.4, abs=0.2)
    for name in ("rgb", "depth", "thermal_counts", "thermal_c", "thermal_display"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))
    assert not np.array_equal(first.depth, other.depth)
    assert not np.array_equal(first.thermal_counts, other.thermal_counts)
    # the survivor's face is warmer than the floor around it, the hot box the hottest thing
    face = first.truth.thermal_geoms == scene.model.geom("person_face").id
    floor = first.truth.thermal_geoms == scene.model.geom("floor").id
    assert face.sum() > 20
    assert np.median(first.thermal_c[face]) > np.median(first.thermal_c[floor]) + 5
    assert first.thermal_c.max() > 500 and first.thermal_gain == "low"


def test_depth_noise_grows_as_z_squared_and_missing_pixels_are_zero(scene):
    """Depth error std on the wall matches σ_z = z²·0.08/(337·0.05) within 20 % at two
    distances; rays beyond max range and dark pixels read 0."""
    physics = HexapodPhysics(scene.model)
    scene.place_person(physics.data, 20.0)  # out of the way
    config = SensorHeadConfig(truth=True, rgbd=RGBDCameraConfig(max_range_m=5.5))
    head = SensorHead(scene.model, physics.data, config)
    try:
        head.set_head(0.0, -0.3)  # look up at the wall, 6 m ahead
        stds = []
        for x in (1.5, 4.0):
            physics.set_torso_pose(np.array([x, 0.0, 0.1]))
            head.set_head(0.0, -0.3)
            frame = head.capture(scene, rng=3)
            wall = (frame.truth.rgbd_geoms == scene.model.geom("wall").id) & (frame.depth > 0)
            z = frame.truth.rgbd_depth[wall]
            error = frame.depth[wall] - z
            expected = config.rgbd.depth_noise_std(z)
            stds.append(float(np.std(error)))
            assert np.std(error) == pytest.approx(np.sqrt(np.mean(expected**2)), rel=0.2)
        assert stds[0] > 2 * stds[1]  # the wall is 4.5 m away, then 2 m
        # at x = 0 the wall is 6 m away: beyond 5.5 m max range → 0
        physics.set_torso_pose(np.array([0.0, 0.0, 0.1]))
        head.set_head(0.0, -0.3)
        frame = head.capture(scene, rng=3)
        far = frame.truth.rgbd_depth > 5.5
        assert far.sum() > 1000 and np.all(frame.depth[far] == 0)
        dark = frame.rgb.mean(axis=2) < 5
        assert np.all(frame.depth[dark] == 0)
    finally:
        head.close()


def test_registration_maps_survivor_masks_with_iou_over_0_8(scene, head):
    """Survivor at 1–4 m (three lateral offsets): the thermal camera's survivor mask, registered
    onto the colour pixels with the measured depth, overlaps the colour camera's mask with mean
    IoU ≥ 0.8, and better than ignoring the 3 cm baseline."""
    person_ids = np.array(scene.person_geom_ids)
    ious, naive = [], []
    for distance in (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0):
        for lateral in (-0.4, 0.0, 0.4):
            scene.place_person(head.data, distance, lateral)
            head.set_head(0.0, float(np.arctan2(0.3, distance)))
            frame = head.capture(scene, rng=0)
            truth = frame.truth
            registered, inside = register_thermal(
                truth.thermal_geoms,
                frame.depth,
                frame.rgbd_intrinsics,
                frame.rgbd_pose,
                frame.thermal_intrinsics,
                frame.thermal_pose,
                hole_depth_m=float(np.median(frame.depth[frame.depth > 0])),
                nearest=True,
            )
            colour_mask = np.isin(truth.rgbd_geoms, person_ids)
            thermal_mask = np.isin(registered, person_ids)
            # only where the thermal camera sees at all (its field of view is narrower)
            ious.append(mask_iou(colour_mask & inside, thermal_mask))
            # the naive alternative: as if both cameras sat at the same place (infinite depth)
            far = np.full_like(frame.depth, 1e6)
            cols, rows, _ = registration_maps(
                far, frame.rgbd_intrinsics, frame.rgbd_pose, frame.thermal_intrinsics, frame.thermal_pose
            )
            from firebot.sim.thermal_registration import warp

            naive_labels = warp(truth.thermal_geoms, cols, rows, nearest=True)
            naive.append(mask_iou(colour_mask & inside, np.isin(naive_labels, person_ids) & inside))
    ious = np.array(ious)
    assert np.mean(ious) >= 0.8
    assert np.min(ious) >= 0.7
    assert np.mean(ious) > np.mean(naive)


def test_what_the_thermal_camera_cannot_see_past_a_near_body_is_marked_occluded(scene, head):
    """A survivor 0.7 m away: where the colour camera sees past her head to the room and the
    thermal camera, 3 cm off, sees her (a band along her edge), the z-buffer flags the pixels as
    occluded, and ``register_frame`` says so with the pair. No pixel that shows her in both
    cameras is flagged, and next to nothing else (the far wall at 6 m, whose depth noise is
    ±0.17 m, is not)."""
    from firebot.sim.cameras import register_frame
    from firebot.sim.thermal_registration import thermal_occlusion

    person_ids = np.array(scene.person_geom_ids)
    scene.place_person(head.data, 0.7, 0.0)
    head.set_head(0.0, 0.0)
    frame = head.capture(scene, rng=0)
    args = (frame.rgbd_intrinsics, frame.rgbd_pose, frame.thermal_intrinsics, frame.thermal_pose)
    labels, inside = register_thermal(frame.truth.thermal_geoms, frame.depth, *args, nearest=True)
    colour = np.isin(frame.truth.rgbd_geoms, person_ids) & inside
    # her label on what lies behind her: the thermal camera sees her where the colour one does not
    behind = np.isin(labels, person_ids) & ~colour & (frame.depth > np.median(frame.depth[colour]) + 0.3)
    occluded = thermal_occlusion(frame.depth, *args)
    assert behind.sum() > 200  # the case exists at this range
    assert (behind & occluded).sum() >= 0.9 * behind.sum()
    assert (occluded & ~behind).sum() <= 0.05 * behind.sum() and not (colour & occluded).any()
    pair = register_frame(frame)
    assert pair.occluded is not None and np.array_equal(pair.occluded, occluded)
    with pytest.raises(ValueError, match="does not match the colour camera"):
        thermal_occlusion(np.ones((10, 10)), *args)


def test_bad_inputs_fail_with_clear_errors(scene, head):
    """A model without the head, a wrong depth shape, a head angle out of range: ValueError."""
    bare = load_model()
    with pytest.raises(ValueError, match="robot_spec_with_head"):
        SensorHead(bare, mujoco.MjData(bare))
    with pytest.raises(ValueError, match="does not match the colour camera"):
        registration_maps(
            np.ones((10, 10)), head.rgbd_intrinsics, None, head.thermal_intrinsics, None
        )
    with pytest.raises(ValueError, match="outside"):
        head.set_head(0.0, 2.0)
    with pytest.raises(ValueError, match="smoke must be one of"):
        build_sensor_test_scene(SensorSceneConfig(smoke="heavy"))


def test_write_viewpoints_writes_every_image_and_the_index(tmp_path):
    """write_viewpoints writes the six images per viewpoint and an index.html that shows them."""
    from PIL import Image

    index = write_viewpoints(build_sensor_test_scene(), tmp_path, n=2, seed=0)
    html = index.read_text()
    for k in range(2):
        for name in ("visible.png", "depth.png", "thermal.png", "registered_thermal.png", "fused.png"):
            assert (tmp_path / f"view_{k}" / name).stat().st_size > 1000
            assert f"view_{k}/{name}" in html
        counts = np.array(Image.open(tmp_path / f"view_{k}" / "thermal.tiff"))
        assert counts.dtype == np.uint16 and counts.shape == (120, 160) and counts.max() < 2**14
