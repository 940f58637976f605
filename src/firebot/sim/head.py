"""A pan–tilt sensor head on a short mast, added to the hexapod with ``mujoco.MjSpec``.

The shipped MJCF (``assets/hexapod.xml``) is left as it is; :func:`robot_spec_with_head` returns
its spec with, on the torso:

* ``head_mast``: a carbon tube (capsule, fixed to the torso) from the torso's top to the pan axis,
* body ``head_pan`` on hinge ``head_pan`` (axis torso +z, **positive = look left**),
* body ``head_tilt`` on hinge ``head_tilt`` (axis pan-body +y, **positive = look down**),
* on the tilt body the colour + depth camera :data:`RGBD_CAMERA` (a RealSense D435-like module)
  and the thermal camera :data:`THERMAL_CAMERA` (a FLIR Lepton 3.5 on its breakout board)
  ``thermal_offset_m`` to its left, both looking along the tilt body's +x,
* position actuators ``head_pan`` and ``head_tilt`` (after the 18 leg actuators, so leg actuator
  indices are unchanged; :class:`~firebot.sim.physics.HexapodPhysics` looks actuators up by name).

Every part has its real mass, so the head's weight and its raised centre of mass are in the
physics (``tests/sim/test_cameras.py`` checks the tripod gait still walks with it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from firebot.sim.model import HEXAPOD_XML, TORSO_BODY

RGBD_CAMERA = "head_rgbd_camera"
"""The colour + aligned depth camera on the tilt body."""
THERMAL_CAMERA = "head_thermal_camera"
"""The LWIR camera on the tilt body, ``thermal_offset_m`` to the colour camera's left."""
PAN_JOINT = PAN_ACTUATOR = "head_pan"
TILT_JOINT = TILT_ACTUATOR = "head_tilt"
HEAD_GEOM_PREFIX = "head_"
"""Every geom the head adds is named ``head_*`` (the mast, brackets and camera housings)."""

# MuJoCo cameras look along their own −z with +y up; this frame makes a camera look along the
# body's +x with the image's up along the body's +z (the same as xyaxes="0 -1 0 0 0 1").
_CAMERA_LOOKS_ALONG_X = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _camera_quat() -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, _CAMERA_LOOKS_ALONG_X.reshape(-1))
    return quat


@dataclass(frozen=True)
class HeadConfig:
    """Where the head sits and what it weighs. Masses from the parts' datasheets."""

    mast_x_m: float = 0.06
    """Mast foot on the torso's top, forward of the torso centre, m (in front of the middle hips
    so the camera looks past the torso's front edge when tilted down)."""
    mast_height_m: float = 0.27
    """Torso top (z = 0.025 m in the torso frame) to the pan axis, m: with the torso ~0.1 m off the
    floor, the cameras sit ≈ 0.42 m above it."""
    mast_radius_m: float = 0.008
    mast_mass_kg: float = 0.05
    """A 16 mm carbon tube with its clamps, kg."""
    pan_servo_mass_kg: float = 0.06
    """A small metal-gear pan servo (e.g. a 60 g class servo), kg."""
    tilt_servo_mass_kg: float = 0.06
    rgbd_mass_kg: float = 0.072
    """Intel RealSense D435: 72 g (D400 series datasheet)."""
    thermal_mass_kg: float = 0.03
    """FLIR Lepton 3.5 (0.9 g) on a PureThermal-type breakout board, ≈ 30 g."""
    thermal_offset_m: float = 0.03
    """Thermal camera's optical centre to the colour camera's, along the tilt body's +y (left), m."""
    rgbd_fovy_deg: float = 54.9
    """Vertical field of view of the 640×480 colour stream: the D435's 69.4° horizontal (D400
    datasheet, RGB sensor) at 4:3, 2·atan(0.75·tan(34.7°))."""
    thermal_fovy_deg: float = 44.3
    """Lepton 3.5: 57° horizontal (datasheet), 160×120 → 2·atan(0.75·tan(28.5°)) vertical."""
    servo_kp: float = 4.0
    """Head servo stiffness, N·m/rad (the head's inertia is ~1e-4 kg·m²: stiff and fast)."""
    servo_torque_limit: float = 1.0
    """N·m (≈ 10 kg·cm, a 60 g servo)."""
    joint_damping: float = 0.05
    """N·m·s/rad: settles the head in ≈ 0.1 s without ringing."""
    joint_armature: float = 0.0005
    pan_range_rad: tuple[float, float] = (-math.radians(150), math.radians(150))
    tilt_range_rad: tuple[float, float] = (-math.radians(30), math.radians(75))
    """Up to 30° up, 75° down (positive = down)."""

    def __post_init__(self) -> None:
        for name in ("mast_height_m", "mast_radius_m", "mast_mass_kg", "rgbd_mass_kg"):
            if not getattr(self, name) > 0:
                raise ValueError(f"HeadConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in ("pan_range_rad", "tilt_range_rad"):
            low, high = getattr(self, name)
            if not low < high:
                raise ValueError(f"HeadConfig.{name} must be (low, high) with low < high")

    @property
    def total_mass_kg(self) -> float:
        return (
            self.mast_mass_kg
            + self.pan_servo_mass_kg
            + self.tilt_servo_mass_kg
            + self.rgbd_mass_kg
            + self.thermal_mass_kg
        )


def add_head(spec: mujoco.MjSpec, config: HeadConfig | None = None) -> mujoco.MjSpec:
    """Add the mast, the pan–tilt joints, the two cameras and the two head servos to ``spec``.

    ``spec`` must contain the hexapod's ``torso`` body. Returns ``spec`` (modified in place).
    """
    config = config or HeadConfig()
    torso = spec.body(TORSO_BODY)
    if torso is None:
        raise ValueError(f"the spec has no body named {TORSO_BODY!r}; add_head needs the hexapod")
    if spec.camera(RGBD_CAMERA) is not None:
        raise ValueError("the spec already has a sensor head (camera 'head_rgbd_camera')")
    torso_top = 0.025  # half the torso box's 0.05 m thickness
    dark = [0.12, 0.12, 0.13, 1.0]
    torso.add_geom(
        name="head_mast",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[config.mast_x_m, 0, torso_top, config.mast_x_m, 0, torso_top + config.mast_height_m],
        size=[config.mast_radius_m, 0, 0],
        mass=config.mast_mass_kg,
        rgba=dark,
        # the mast is part of the robot: it touches the world (contype 2 / conaffinity 1 like the
        # robot class) but never the robot's own links
        contype=2,
        conaffinity=1,
    )
    pan = torso.add_body(name="head_pan", pos=[config.mast_x_m, 0, torso_top + config.mast_height_m])
    pan.add_joint(
        name=PAN_JOINT,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[0, 0, 1],
        range=list(config.pan_range_rad),
        damping=config.joint_damping,
        armature=config.joint_armature,
    )
    # pan servo body + the bracket, centred on the axis
    pan.add_geom(
        name="head_pan_servo",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0, 0, 0.012],
        size=[0.02, 0.02, 0.012],
        mass=config.pan_servo_mass_kg,
        rgba=dark,
        contype=0,
        conaffinity=0,
    )
    tilt = pan.add_body(name="head_tilt", pos=[0, 0, 0.035])
    tilt.add_joint(
        name=TILT_JOINT,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[0, 1, 0],
        range=list(config.tilt_range_rad),
        damping=config.joint_damping,
        armature=config.joint_armature,
    )
    tilt.add_geom(
        name="head_tilt_servo",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0, -0.03, 0],
        size=[0.012, 0.01, 0.02],
        mass=config.tilt_servo_mass_kg,
        rgba=dark,
        contype=0,
        conaffinity=0,
    )
    # D435 housing: 90 × 25 × 25 mm; its colour lens near its middle, just in front of the face
    tilt.add_geom(
        name="head_rgbd_housing",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0.0, 0.0, 0.0],
        size=[0.0125, 0.045, 0.0125],
        mass=config.rgbd_mass_kg,
        rgba=[0.55, 0.56, 0.6, 1.0],
        contype=0,
        conaffinity=0,
    )
    tilt.add_geom(
        name="head_thermal_housing",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0.0, config.thermal_offset_m, 0.022],
        size=[0.01, 0.0125, 0.0095],
        mass=config.thermal_mass_kg,
        rgba=[0.1, 0.3, 0.15, 1.0],
        contype=0,
        conaffinity=0,
    )
    quat = _camera_quat()
    # cameras 1 mm in front of their housings' faces (so the housing is never in their view)
    lens_x = 0.0135
    tilt.add_camera(name=RGBD_CAMERA, pos=[lens_x, 0, 0], quat=quat, fovy=config.rgbd_fovy_deg)
    tilt.add_camera(
        name=THERMAL_CAMERA,
        pos=[lens_x, config.thermal_offset_m, 0],
        quat=quat,
        fovy=config.thermal_fovy_deg,
    )
    for name, ctrl_range in ((PAN_ACTUATOR, config.pan_range_rad), (TILT_ACTUATOR, config.tilt_range_rad)):
        actuator = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_position(kp=config.servo_kp)
        actuator.ctrlrange = list(ctrl_range)
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-config.servo_torque_limit, config.servo_torque_limit]
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    return spec


def robot_spec_with_head(config: HeadConfig | None = None) -> mujoco.MjSpec:
    """The hexapod's spec (``assets/hexapod.xml``) with the pan–tilt sensor head added.

    Compile with ``spec.compile()``; add terrain or a building to the spec before compiling.
    """
    spec = mujoco.MjSpec.from_file(str(HEXAPOD_XML))
    return add_head(spec, config)


def head_joint_qpos(model: mujoco.MjModel) -> tuple[int, int]:
    """``qpos`` addresses of the pan and tilt joints (ValueError if the model has no head)."""
    addresses = []
    for name in (PAN_JOINT, TILT_JOINT):
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if joint < 0:
            raise ValueError(
                f"the model has no joint {name!r}: build it from firebot.sim.head.robot_spec_with_head()"
            )
        addresses.append(int(model.jnt_qposadr[joint]))
    return addresses[0], addresses[1]
