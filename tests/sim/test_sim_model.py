"""The hexapod MJCF: names, geometry dataclass vs compiled model, mirror symmetry, terrain hook."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from firebot.sim import model as sim_model
from firebot.sim.model import (
    ACTUATOR_NAMES,
    FOOT_SITE_NAMES,
    GEOMETRY,
    JOINT_NAMES,
    LEG_NAMES,
    TOUCH_SENSOR_NAMES,
    load_model,
    load_model_from_string,
    model_xml,
    standing_targets,
)

MIRROR = np.diag([1.0, -1.0, 1.0])
PAIRS = [("L1", "R1"), ("L2", "R2"), ("L3", "R3")]


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model()


def _id(model, obj, name):
    index = mujoco.mj_name2id(model, obj, name)
    assert index >= 0, name
    return index


def _leg_qpos(model, leg):
    return [
        model.jnt_qposadr[_id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{leg}_{k}")]
        for k in sim_model.JOINT_KINDS
    ]


def test_names_and_order(model):
    """The model has 18 joints/actuators in leg-major order, 6 foot sites, 6 touch sensors, the cameras."""
    assert model.nu == 18 and model.njnt == 19  # 18 hinges + the free root joint
    assert [model.actuator(i).name for i in range(model.nu)] == list(ACTUATOR_NAMES)
    assert JOINT_NAMES[:3] == ("L1_coxa", "L1_femur", "L1_tibia") and JOINT_NAMES[-1] == "R3_tibia"
    for i in range(model.nu):  # actuator i drives joint i
        assert model.joint(model.actuator_trnid[i, 0]).name == JOINT_NAMES[i]
    for name in FOOT_SITE_NAMES:
        _id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    assert [model.sensor(i).name for i in range(model.nsensor)] == list(TOUCH_SENSOR_NAMES)
    for name in ("front_camera", "thermal_camera", "side_camera"):
        _id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    for name in ("front_camera_site", "thermal_camera_site"):
        _id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    assert model.joint("root").type == mujoco.mjtJoint.mjJNT_FREE


def test_geometry_dataclass_matches_compiled_model(model):
    """Every HexapodGeometry number equals what MuJoCo compiled from the XML."""
    g = GEOMETRY
    torso = model.body("torso")
    np.testing.assert_allclose(model.geom("torso").size, np.array(g.torso_size) / 2)
    np.testing.assert_allclose(torso.mass, g.torso_mass)
    for i, leg in enumerate(LEG_NAMES):
        coxa = model.body(f"{leg}_coxa")
        np.testing.assert_allclose(coxa.pos, g.hip_positions[i], atol=1e-12)
        yaw = 2 * np.arctan2(coxa.quat[3], coxa.quat[0])
        np.testing.assert_allclose(yaw, g.neutral_coxa_yaw[i], atol=1e-6)
        np.testing.assert_allclose(model.body(f"{leg}_femur").pos, [g.coxa_length, 0, 0])
        np.testing.assert_allclose(model.body(f"{leg}_tibia").pos, [g.femur_length, 0, 0])
        np.testing.assert_allclose(model.site(f"{leg}_foot").pos, [g.tibia_length, 0, 0])
        np.testing.assert_allclose(model.geom(f"{leg}_foot").size[0], g.foot_radius)
        np.testing.assert_allclose(model.geom(f"{leg}_foot").friction[0], g.foot_friction)
        np.testing.assert_allclose(coxa.mass, g.coxa_mass)
        np.testing.assert_allclose(model.body(f"{leg}_femur").mass, g.femur_mass)
        np.testing.assert_allclose(model.body(f"{leg}_tibia").mass, g.tibia_mass)
    np.testing.assert_allclose(model.jnt_range[1:], g.joint_ranges, atol=1e-6)
    np.testing.assert_allclose(model.actuator_ctrlrange, g.joint_ranges, atol=1e-6)
    np.testing.assert_allclose(model.actuator_gainprm[:, 0], g.actuator_kp)
    np.testing.assert_allclose(
        model.actuator_forcerange, [[-g.actuator_torque_limit, g.actuator_torque_limit]] * 18
    )
    np.testing.assert_allclose(model.dof_damping[6:], g.joint_damping)
    np.testing.assert_allclose(model.dof_armature[6:], g.joint_armature)
    np.testing.assert_allclose(model.geom("floor").friction[0], g.floor_friction)
    np.testing.assert_allclose(model.opt.timestep, g.timestep)
    np.testing.assert_allclose(model.body_subtreemass[torso.id], 1.2 + 6 * (0.05 + 0.08 + 0.06))


def test_forward_kinematics_matches_mujoco(model):
    """HexapodGeometry.foot_position equals MuJoCo's foot-site position at random joint angles."""
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for _ in range(20):
        angles = rng.uniform(GEOMETRY.joint_ranges[:, 0], GEOMETRY.joint_ranges[:, 1])
        data.qpos[:7] = (0, 0, 0, 1, 0, 0, 0)
        data.qpos[7:] = angles  # hinge qpos follow the root in JOINT_NAMES order
        mujoco.mj_kinematics(model, data)
        for leg in range(6):
            expected = data.site(FOOT_SITE_NAMES[leg]).xpos
            np.testing.assert_allclose(
                GEOMETRY.foot_position(leg, angles[3 * leg : 3 * leg + 3]), expected, atol=1e-9
            )


def test_sign_conventions(model):
    """From the straight leg, +coxa moves every foot forward, +femur lifts it, +tibia lowers it."""
    data = mujoco.MjData(model)
    for leg in range(6):
        data.qpos[:] = 0.0
        data.qpos[3] = 1.0
        mujoco.mj_kinematics(model, data)
        base = data.site(FOOT_SITE_NAMES[leg]).xpos.copy()
        for joint, axis, sign in ((0, 0, +1), (1, 2, +1), (2, 2, -1)):
            data.qpos[7:] = 0.0
            data.qpos[7 + 3 * leg + joint] = 0.1
            mujoco.mj_kinematics(model, data)
            moved = data.site(FOOT_SITE_NAMES[leg]).xpos - base
            assert sign * moved[axis] > 0.003, (LEG_NAMES[leg], joint, moved)


def test_left_right_mirror_symmetry(model):
    """Left and right legs have equal masses and inertias and mirror each other at equal joint angles."""
    for left, right in PAIRS:
        for part in ("coxa", "femur", "tibia"):
            bl, br = model.body(f"{left}_{part}"), model.body(f"{right}_{part}")
            np.testing.assert_allclose(bl.mass, br.mass)
            np.testing.assert_allclose(bl.inertia, br.inertia, rtol=1e-12)
            jl, jr = model.joint(f"{left}_{part}"), model.joint(f"{right}_{part}")
            np.testing.assert_allclose(jl.range, jr.range)
            np.testing.assert_allclose(jl.damping, jr.damping)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    for _ in range(10):
        data.qpos[:7] = (0, 0, 0.2, 1, 0, 0, 0)
        for left, right in PAIRS:
            angles = rng.uniform(-1.0, 1.0, 3)
            data.qpos[_leg_qpos(model, left)] = angles
            data.qpos[_leg_qpos(model, right)] = angles  # same angles on both sides
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        for left, right in PAIRS:
            for part in ("coxa", "femur", "tibia"):
                np.testing.assert_allclose(
                    data.body(f"{left}_{part}").xipos,
                    MIRROR @ data.body(f"{right}_{part}").xipos,
                    atol=1e-12,
                )
            np.testing.assert_allclose(
                data.site(f"{left}_foot").xpos, MIRROR @ data.site(f"{right}_foot").xpos, atol=1e-12
            )
    # the torso's own centre of mass and inertia lie on the symmetry plane
    assert abs(model.body("torso").ipos[1]) < 1e-12


def test_standing_targets_put_feet_on_the_floor():
    """The standing pose places every foot sphere's bottom at z = 0 with the torso at 0.10 m."""
    stand = standing_targets()
    assert stand.shape == (18,)
    for leg in range(6):
        foot = GEOMETRY.foot_position(leg, stand[3 * leg : 3 * leg + 3])
        np.testing.assert_allclose(
            foot[2] + sim_model.STANDING_HEIGHT - GEOMETRY.foot_radius, 0.0, atol=1e-12
        )
        assert np.hypot(*(foot[:2] - GEOMETRY.hip_positions[leg][:2])) == pytest.approx(
            sim_model.STANDING_REACH
        )
    low, high = GEOMETRY.joint_ranges.T
    assert np.all((stand > low) & (stand < high))


def test_unreachable_foot_target_raises():
    """planar_leg_angles names the workspace when the foot target is out of reach."""
    with pytest.raises(ValueError, match="out of the leg's workspace"):
        GEOMETRY.planar_leg_angles(reach=0.5, drop=0.1)


def test_missing_xml_raises(tmp_path):
    """A missing MJCF file gives a FileNotFoundError naming the path."""
    with pytest.raises(FileNotFoundError, match="hexapod MJCF file not found"):
        load_model(tmp_path / "nope.xml")
    with pytest.raises(FileNotFoundError, match="nope.xml"):
        model_xml(xml_path=tmp_path / "nope.xml")


def test_bad_xml_raises(tmp_path):
    """A corrupt MJCF file gives a ValueError that says it is invalid."""
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><geom type='sphere'/></worldbody")
    with pytest.raises(ValueError, match="invalid hexapod MJCF file"):
        load_model(bad)
    with pytest.raises(ValueError, match="invalid hexapod MJCF"):
        load_model_from_string("<mujoco><body/>")


def test_terrain_hook_adds_colliding_geoms():
    """A box added through model_xml collides with the robot: the foot standing over it rests on it."""
    stand = standing_targets()
    foot = GEOMETRY.foot_position(0, stand[:3]) + [0, 0, sim_model.STANDING_HEIGHT]
    step_height = 0.02
    box = f'<geom name="step" type="box" pos="{foot[0]} {foot[1]} {step_height / 2}" size="0.03 0.03 {step_height / 2}"/>'
    hfield = '<hfield name="pits" nrow="4" ncol="4" size="1 1 0.1 0.05"/>'
    model = load_model_from_string(
        model_xml(extra_worldbody=box, extra_assets=hfield, floor_friction=0.6)
    )
    assert model.nhfield == 1
    np.testing.assert_allclose(model.geom("floor").friction[0], 0.6)
    from firebot.sim.physics import HexapodPhysics

    physics = HexapodPhysics(model)
    physics.set_torso_pose(position=[0, 0, sim_model.STANDING_HEIGHT + step_height])
    for _ in range(100):
        physics.step(stand, 10)
    feet_z = physics.foot_positions()[:, 2]
    assert feet_z[0] == pytest.approx(step_height + GEOMETRY.foot_radius, abs=2e-3)
    step_id, foot_id = model.geom("step").id, model.geom("L1_foot").id
    touching = {frozenset((c.geom1, c.geom2)) for c in physics.data.contact[: physics.data.ncon]}
    assert frozenset((step_id, foot_id)) in touching


def test_model_xml_rejects_bad_friction():
    """A non-positive floor friction is refused with a clear message."""
    with pytest.raises(ValueError, match="floor_friction must be > 0"):
        model_xml(floor_friction=0.0)


def test_model_xml_can_remove_the_floor():
    """floor=False drops the floor plane: with nothing else below it the robot falls through z = 0."""
    from firebot.sim.physics import HexapodPhysics

    model = load_model_from_string(model_xml(floor=False))
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor") == -1
    physics = HexapodPhysics(model)
    for _ in range(50):
        physics.step(physics.standing, 10)
    assert physics.torso_height() < -0.5
