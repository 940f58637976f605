"""HexapodPhysics: standing still, named readings, reset noise, input checks, rendering."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from firebot.sim.model import GEOMETRY, STANDING_HEIGHT
from firebot.sim.physics import HexapodPhysics, quat_to_rpy


@pytest.fixture()
def physics() -> HexapodPhysics:
    return HexapodPhysics()


def test_stands_still_for_ten_seconds(physics):
    """Constant standing targets: over 10 s from reset the torso drifts < 2 mm and its height changes < 2 mm.

    Measured from the reset state itself (no settling period is excluded): the feet start exactly
    on the floor and the sag under the robot's weight is part of the measured height change.
    """
    start = physics.torso_position()
    n_steps = round(10.0 / physics.timestep)
    for _ in range(n_steps // 10):
        physics.step(physics.standing, 10)
    end = physics.torso_position()
    assert physics.sim_time == pytest.approx(10.0)
    assert np.linalg.norm(end[:2] - start[:2]) < 2e-3
    assert abs(end[2] - start[2]) < 2e-3
    assert physics.foot_contacts().all()
    assert physics.torso_upright() > 0.9999


def test_standing_readings_are_consistent(physics):
    """At rest the feet are on the floor, contact forces carry the robot's weight and torques stay in limits."""
    for _ in range(100):
        physics.step(physics.standing, 10)
    feet = physics.foot_positions()
    assert feet.shape == (6, 3)
    np.testing.assert_allclose(feet[:, 2], GEOMETRY.foot_radius, atol=1.5e-3)
    weight = mujoco.mj_getTotalmass(physics.model) * -physics.model.opt.gravity[2]
    assert physics.foot_contact_forces().sum() == pytest.approx(weight, rel=0.02)
    torques = physics.joint_torques()
    assert torques.shape == (18,)
    assert np.all(np.abs(torques) <= GEOMETRY.actuator_torque_limit + 1e-9)
    assert np.abs(torques[1::3]).min() > 0.05  # femurs hold the body up
    np.testing.assert_allclose(physics.joint_velocities(), 0.0, atol=1e-3)
    np.testing.assert_allclose(physics.torso_velocity(), 0.0, atol=1e-4)
    np.testing.assert_allclose(physics.torso_rpy(), 0.0, atol=1e-3)
    np.testing.assert_allclose(physics.gravity_in_torso(), [0, 0, -1], atol=1e-3)
    com = physics.center_of_mass()
    np.testing.assert_allclose(com[:2], 0.0, atol=1e-3)
    assert 0.08 < com[2] < STANDING_HEIGHT


def _posture_run(changes: dict[str, float]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Torso position, rpy and feet (L1…R3) over 2 s holding the standing pose plus ``changes``."""
    from firebot.sim.model import JOINT_NAMES

    physics = HexapodPhysics()
    targets = physics.standing.copy()
    for joint, delta in changes.items():
        targets[JOINT_NAMES.index(joint)] += delta
    trajectory = []
    for _ in range(100):
        physics.step(targets, 10)
        feet = physics.foot_positions()
        trajectory.append((physics.torso_position(), physics.torso_rpy(), feet))
    return trajectory


def test_mirrored_commands_give_mirrored_motion():
    """The same joint offsets on the right legs as on the left give the mirror-image motion (y, roll, yaw flip)."""
    left = _posture_run({"L1_coxa": 0.4, "L2_femur": 0.5, "L3_tibia": -0.3})
    right = _posture_run({"R1_coxa": 0.4, "R2_femur": 0.5, "R3_tibia": -0.3})
    mirror = np.array([1.0, -1.0, 1.0])
    swap_sides = [3, 4, 5, 0, 1, 2]
    moved = np.abs(left[-1][1]).max()
    assert moved > 0.02  # the posture change really tilts the body
    for (pos_l, rpy_l, feet_l), (pos_r, rpy_r, feet_r) in zip(left, right, strict=True):
        np.testing.assert_allclose(pos_l, pos_r * mirror, atol=1e-5)
        np.testing.assert_allclose(rpy_l, rpy_r * np.array([-1.0, 1.0, -1.0]), atol=1e-5)
        np.testing.assert_allclose(feet_l, (feet_r * mirror)[swap_sides], atol=1e-5)


def test_feet_leave_contact_in_the_air(physics):
    """Lifting the robot 0.3 m clears every foot contact; putting it back down restores them."""
    physics.set_torso_pose(position=[0.0, 0.0, 0.4])
    physics.step(physics.standing, 1)
    assert not physics.foot_contacts().any()
    physics.reset()
    physics.step(physics.standing, 5)
    assert physics.foot_contacts().all()


def test_torso_rpy_of_known_rotations(physics):
    """A 30° roll and a 90° yaw read back as such; the upside-down torso has upright −1."""
    roll = np.deg2rad(30)
    quat = [np.cos(roll / 2), np.sin(roll / 2), 0, 0]
    np.testing.assert_allclose(quat_to_rpy(quat), [roll, 0, 0], atol=1e-12)
    yaw = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]
    np.testing.assert_allclose(quat_to_rpy(yaw), [0, 0, np.pi / 2], atol=1e-12)
    physics.set_torso_pose(position=[0, 0, 0.5], quat=[0, 1, 0, 0])
    assert physics.torso_upright() == pytest.approx(-1.0)
    np.testing.assert_allclose(physics.gravity_in_torso(), [0, 0, 1], atol=1e-12)


def test_reset_noise_is_seeded(physics):
    """Reset noise is reproducible for a seed, differs across seeds, and is zero without noise."""
    physics.reset(qpos_noise=0.05, qvel_noise=0.1, rng=3)
    a = physics.joint_angles()
    physics.reset(qpos_noise=0.05, qvel_noise=0.1, rng=3)
    np.testing.assert_array_equal(a, physics.joint_angles())
    physics.reset(qpos_noise=0.05, rng=4)
    assert not np.allclose(a, physics.joint_angles())
    assert np.abs(physics.joint_angles() - physics.standing).max() <= 0.05
    physics.reset()
    np.testing.assert_array_equal(physics.joint_angles(), physics.standing)
    assert physics.sim_time == 0.0


def test_servos_track_targets(physics):
    """A new L1 coxa target moves that joint (only) and the servo torque is kp·(target − angle)."""
    targets = physics.standing.copy()
    targets[0] = 0.3
    for _ in range(25):
        physics.step(targets, 10)
    angle = physics.joint_angles()[0]
    # the loaded foot's friction resists the swing, so a few degrees of servo error remain
    assert 0.25 < angle < 0.3
    # actuator_force is from the start of the last physics step, hence the small tolerance
    assert physics.joint_torques()[0] == pytest.approx(
        GEOMETRY.actuator_kp * (0.3 - angle), rel=1e-3
    )
    assert np.abs(physics.joint_angles()[3:] - physics.standing[3:]).max() < 0.05


def test_open_loop_tripod_walks_forward(physics):
    """A plain open-loop tripod (+coxa = foot forward in swing) carries the robot forward, upright."""
    stand = physics.standing.reshape(6, 3)
    phase = np.array([0, np.pi, 0, np.pi, 0, np.pi])  # tripods (L1, L3, R2) and (L2, R1, R3)
    frequency, coxa_amplitude, femur_lift = 1.5, 0.35, 0.45  # Hz, rad, rad
    for _ in range(150):  # 3 s
        angle = 2 * np.pi * frequency * physics.sim_time + phase
        targets = stand.copy()
        targets[:, 0] = -coxa_amplitude * np.cos(angle)  # swings forward while sin(angle) > 0
        targets[:, 1] += femur_lift * np.clip(np.sin(angle), 0, None)
        physics.step(targets.ravel(), 10)
    position = physics.torso_position()
    assert position[0] > 0.5  # ≈ 0.3 m/s
    assert abs(position[1]) < 0.2 * position[0]
    assert physics.torso_upright() > 0.95


@pytest.mark.parametrize(
    ("targets", "message"),
    [(np.zeros(17), r"shape \(18,\)"), (np.full(18, np.nan), "finite")],
)
def test_step_rejects_bad_targets(physics, targets, message):
    """Wrongly shaped or non-finite joint targets raise a ValueError naming the problem."""
    with pytest.raises(ValueError, match=message):
        physics.step(targets)


def test_step_and_reset_reject_bad_arguments(physics):
    """n_substeps < 1, negative noise and an unknown camera are refused."""
    with pytest.raises(ValueError, match="n_substeps must be >= 1"):
        physics.step(physics.standing, 0)
    with pytest.raises(ValueError, match="noise scales must be >= 0"):
        physics.reset(qpos_noise=-1.0)
    with pytest.raises(ValueError, match="no camera named 'nope'"):
        physics.render("nope")


def _egl_or_skip(physics: HexapodPhysics) -> None:
    try:
        physics.render("front_camera", 16, 16)
    except RuntimeError as error:
        pytest.skip(f"offscreen rendering (MUJOCO_GL=egl) unavailable here: {error}")


def test_render_cameras(physics):
    """The side camera sees the red torso; the front camera sees the floor ahead, not the robot."""
    _egl_or_skip(physics)
    side = physics.render("side_camera", 320, 200)
    assert side.shape == (200, 320, 3) and side.dtype == np.uint8
    red = (side[..., 0] > 150) & (side[..., 1] < 100) & (side[..., 2] < 100)
    assert red.mean() > 0.02  # the torso fills a good part of the picture
    front = physics.render("front_camera", 160, 120)
    assert front.shape == (120, 160, 3)
    front_red = (front[..., 0] > 150) & (front[..., 1] < 100) & (front[..., 2] < 100)
    assert front_red.mean() < 0.01
    assert front.std() > 5  # not a blank frame
    physics.close()


def test_picture_script(tmp_path, physics):
    """The README picture script writes a 640×400 PNG and refuses a directory as output."""
    from PIL import Image

    from firebot.sim import picture

    with pytest.raises(IsADirectoryError, match="is a directory"):
        picture.main([str(tmp_path)])
    _egl_or_skip(physics)
    out = tmp_path / "robot.png"
    assert picture.main([str(out)]) == 0
    with Image.open(out) as image:
        assert image.size == (640, 400)
