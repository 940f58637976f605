"""The hexapod's MuJoCo model: the MJCF file, its names, its geometry and its standing pose.

The model is ``assets/hexapod.xml`` (MJCF written for firebot, SI units, angles in radians).
:class:`HexapodGeometry` mirrors the numbers in that file for inverse-kinematics code that should
not parse XML; ``tests/sim/test_sim_model.py`` checks the two agree by reading the compiled model.

Sign conventions (identical for left and right legs, so mirrored legs mirror each other):

* coxa  ``+`` swings the foot forward (towards the torso's +x); 0 = the leg's neutral direction,
* femur ``+`` lifts the femur (knee up); 0 = femur horizontal,
* tibia ``+`` folds the tibia down (knee flexes); 0 = tibia in line with the femur.

Terrain hook: :func:`model_xml` returns the MJCF text with extra ``<worldbody>`` geoms/bodies and
extra ``<asset>`` entries (e.g. an ``<hfield>``) inserted; :func:`load_model_from_string` compiles it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

HEXAPOD_XML: Path = Path(__file__).resolve().parent / "assets" / "hexapod.xml"

LEG_NAMES: tuple[str, ...] = ("L1", "L2", "L3", "R1", "R2", "R3")
"""Legs front to back; L = the torso's +y side."""
JOINT_KINDS: tuple[str, ...] = ("coxa", "femur", "tibia")
JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{kind}" for leg in LEG_NAMES for kind in JOINT_KINDS)
"""The 18 hinge joints, leg-major (L1_coxa, L1_femur, L1_tibia, L2_coxa, ..., R3_tibia)."""
ACTUATOR_NAMES: tuple[str, ...] = JOINT_NAMES
"""One position actuator per joint, same name and order as :data:`JOINT_NAMES`."""
FOOT_SITE_NAMES: tuple[str, ...] = tuple(f"{leg}_foot" for leg in LEG_NAMES)
FOOT_GEOM_NAMES: tuple[str, ...] = FOOT_SITE_NAMES
TOUCH_SENSOR_NAMES: tuple[str, ...] = tuple(f"{leg}_foot_touch" for leg in LEG_NAMES)
TORSO_BODY = "torso"
ROOT_JOINT = "root"
FLOOR_GEOM = "floor"
FRONT_CAMERA = "front_camera"
FRONT_CAMERA_SITE = "front_camera_site"
THERMAL_CAMERA = "thermal_camera"
THERMAL_CAMERA_SITE = "thermal_camera_site"
SIDE_CAMERA = "side_camera"
"""A camera that tracks the robot's centre of mass from the front-right side (for pictures)."""

_FLOOR_GEOM = re.compile(r'<geom name="floor"[^>]*/>')
_EXTRA_WORLDBODY_MARK = (
    "<!-- FIREBOT_EXTRA_WORLDBODY (model_xml() inserts terrain and obstacles here) -->"
)


@dataclass(frozen=True)
class HexapodGeometry:
    """The hexapod's dimensions as written in ``assets/hexapod.xml`` (SI units, radians).

    Frames: the torso frame has +x forward, +y to the left, +z up, origin at the box centre.
    Each leg's frame is the torso frame yawed by ``neutral_coxa_yaw`` about z at the hip, so its
    +x points outward along the leg when all its joint angles are 0.
    """

    torso_size: tuple[float, float, float] = (0.30, 0.16, 0.05)
    """Torso box length (x), width (y), thickness (z), m."""
    torso_mass: float = 1.2
    """kg."""
    hip_positions: tuple[tuple[float, float, float], ...] = (
        (0.12, 0.06, 0.0),
        (0.0, 0.08, 0.0),
        (-0.12, 0.06, 0.0),
        (0.12, -0.06, 0.0),
        (0.0, -0.08, 0.0),
        (-0.12, -0.06, 0.0),
    )
    """Coxa joint positions in the torso frame, m, in :data:`LEG_NAMES` order."""
    neutral_coxa_yaw: tuple[float, ...] = (
        math.pi / 4,
        math.pi / 2,
        3 * math.pi / 4,
        -math.pi / 4,
        -math.pi / 2,
        -3 * math.pi / 4,
    )
    """Direction of each leg at coxa angle 0, rad about torso +z from +x (front legs 45° forward)."""
    coxa_length: float = 0.045
    """Coxa joint to femur joint, m."""
    femur_length: float = 0.075
    """Femur joint to tibia joint, m."""
    tibia_length: float = 0.12
    """Tibia joint to the foot sphere's centre (the foot site), m."""
    foot_radius: float = 0.012
    """Foot sphere radius, m."""
    coxa_mass: float = 0.05
    femur_mass: float = 0.08
    tibia_mass: float = 0.06
    """Tibia capsule 0.05 kg + foot sphere 0.01 kg."""
    coxa_range: tuple[float, float] = (-math.radians(75), math.radians(75))
    femur_range: tuple[float, float] = (-math.radians(120), math.radians(120))
    """Includes the paper's learned joint span −120°…+120°."""
    tibia_range: tuple[float, float] = (-math.radians(150), math.radians(150))
    actuator_kp: float = 15.0
    """Position-servo stiffness, N·m/rad (a hobby servo's order of magnitude)."""
    actuator_torque_limit: float = 2.5
    """Servo torque saturation, N·m (about a 25 kg·cm hobby servo)."""
    joint_damping: float = 0.3
    """N·m·s/rad."""
    joint_armature: float = 0.002
    """Reflected rotor inertia, kg·m²."""
    foot_friction: float = 1.1
    """Sliding friction coefficient of the foot spheres."""
    floor_friction: float = 1.0
    timestep: float = 0.002
    """Physics timestep, s."""
    leg_names: tuple[str, ...] = field(default=LEG_NAMES)

    @property
    def joint_ranges(self) -> np.ndarray:
        """(18, 2) joint ranges in rad, leg-major like :data:`JOINT_NAMES`."""
        per_leg = np.array([self.coxa_range, self.femur_range, self.tibia_range])
        return np.tile(per_leg, (len(self.leg_names), 1))

    def coxa_yaw_sign(self, leg: int) -> float:
        """+1 if a positive coxa angle turns the leg counter-clockwise seen from above, else −1.

        Positive coxa is "foot forward" on both sides: clockwise on the left, counter-clockwise
        on the right (the left coxa axis is −z, the right one +z).
        """
        return -1.0 if self.leg_names[leg].startswith("L") else 1.0

    def foot_positions(self, angles: np.ndarray) -> np.ndarray:
        """Foot-site positions (6, 3) in the torso frame, m, for 18 joint angles (rad, leg-major)."""
        q = np.asarray(angles, dtype=float).reshape(len(self.leg_names), 3)
        legs = np.arange(len(self.leg_names))
        return self._feet(legs, q[:, 0], q[:, 1], q[:, 2])

    def foot_position(self, leg: int, angles: np.ndarray) -> np.ndarray:
        """Foot-site position (3,) in the torso frame, m, for one leg's (coxa, femur, tibia) rad."""
        coxa, femur, tibia = np.asarray(angles, dtype=float)
        return self._feet(np.array([leg]), *(np.array([a]) for a in (coxa, femur, tibia)))[0]

    def _feet(self, legs, coxa, femur, tibia) -> np.ndarray:
        neutral_yaw = np.asarray(self.neutral_coxa_yaw, dtype=float)[legs]
        yaw_sign = np.array([self.coxa_yaw_sign(int(i)) for i in legs])
        yaw = neutral_yaw + yaw_sign * coxa
        tibia_elevation = femur - tibia
        reach = (
            self.coxa_length
            + self.femur_length * np.cos(femur)
            + self.tibia_length * np.cos(tibia_elevation)
        )
        rise = self.femur_length * np.sin(femur) + self.tibia_length * np.sin(tibia_elevation)
        hips = np.asarray(self.hip_positions, dtype=float)[legs]
        return hips + np.stack([reach * np.cos(yaw), reach * np.sin(yaw), rise], axis=1)

    def planar_leg_angles(self, reach: float, drop: float) -> tuple[float, float]:
        """(femur, tibia) rad placing the foot ``reach`` m out from the hip and ``drop`` m below it.

        Knee-up solution of the femur–tibia two-link chain in the leg's vertical plane.
        """
        horizontal = reach - self.coxa_length
        vertical = -drop
        distance = math.hypot(horizontal, vertical)
        if (
            not abs(self.femur_length - self.tibia_length)
            <= distance
            <= (self.femur_length + self.tibia_length)
        ):
            raise ValueError(
                f"foot target reach={reach:.3f} m, drop={drop:.3f} m is out of the leg's workspace "
                f"(femur–foot distance {distance:.3f} m not in "
                f"[{abs(self.femur_length - self.tibia_length):.3f}, "
                f"{self.femur_length + self.tibia_length:.3f}] m)"
            )
        cos_femur = (self.femur_length**2 + distance**2 - self.tibia_length**2) / (
            2 * self.femur_length * distance
        )
        femur = math.atan2(vertical, horizontal) + math.acos(min(1.0, max(-1.0, cos_femur)))
        knee = np.array([self.femur_length * math.cos(femur), self.femur_length * math.sin(femur)])
        tibia_elevation = math.atan2(vertical - knee[1], horizontal - knee[0])
        return femur, femur - tibia_elevation


GEOMETRY = HexapodGeometry()
"""The geometry of the shipped model."""

STANDING_HEIGHT = 0.10
"""Default torso-centre height of the standing pose before settling, m."""
STANDING_REACH = 0.15
"""Default horizontal hip-to-foot distance of the standing pose, m."""


def standing_targets(
    height: float = STANDING_HEIGHT,
    reach: float = STANDING_REACH,
    geometry: HexapodGeometry = GEOMETRY,
) -> np.ndarray:
    """The 18 joint angles (rad, leg-major) that put all six feet on the floor, coxas neutral.

    ``height`` is the torso centre's height above a flat floor, ``reach`` the horizontal distance
    from each hip to its foot. The robot sags by a few millimetres under its weight (servo
    stiffness), so the settled height is slightly lower (see docs/hexapod_model.md).
    """
    femur, tibia = geometry.planar_leg_angles(reach, height - geometry.foot_radius)
    return np.tile([0.0, femur, tibia], len(geometry.leg_names))


def model_xml(
    extra_worldbody: str = "",
    extra_assets: str = "",
    floor_friction: float | None = None,
    floor: bool = True,
    xml_path: str | Path | None = None,
) -> str:
    """The hexapod's MJCF text, optionally with terrain added.

    ``extra_worldbody`` is MJCF inserted into ``<worldbody>`` (geoms or bodies, e.g. boxes as
    obstacles, or ``<geom type="hfield" hfield="..."/>``); ``extra_assets`` is inserted into
    ``<asset>`` (e.g. ``<hfield name="pits" nrow="64" ncol="64" size="2 2 0.1 0.05"/>``; set the
    heights afterwards through ``model.hfield_data``). Geoms added with the default
    ``contype=1 conaffinity=1`` collide with the robot. ``floor_friction`` replaces the floor's
    sliding friction; ``floor=False`` removes the floor plane (the terrain must then carry the
    robot, e.g. a heightfield with pits below z = 0). Compile the result with :func:`load_model_from_string`.
    """
    path = Path(xml_path) if xml_path is not None else HEXAPOD_XML
    if not path.is_file():
        raise FileNotFoundError(f"hexapod MJCF file not found: {path}")
    xml = path.read_text()
    if extra_worldbody:
        if _EXTRA_WORLDBODY_MARK not in xml:
            raise ValueError(f"{path} has no terrain insertion mark {_EXTRA_WORLDBODY_MARK!r}")
        xml = xml.replace(_EXTRA_WORLDBODY_MARK, extra_worldbody)
    if extra_assets:
        if "</asset>" not in xml:
            raise ValueError(f"{path} has no <asset> section to add {extra_assets[:40]!r}... to")
        xml = xml.replace("</asset>", f"{extra_assets}\n  </asset>", 1)
    if floor_friction is not None or not floor:
        match = _FLOOR_GEOM.search(xml)
        if match is None:
            raise ValueError(
                f'{path}: cannot find the one-line floor geom <geom name="floor" .../>'
            )
        if not floor:
            xml = xml[: match.start()] + xml[match.end() :]
        else:
            if not floor_friction > 0:
                raise ValueError(f"floor_friction must be > 0, got {floor_friction}")
            geom = re.sub(
                r'friction="[^" ]+', f'friction="{floor_friction:g}', match.group(0), count=1
            )
            xml = xml[: match.start()] + geom + xml[match.end() :]
    return xml


def load_model_from_string(xml: str) -> mujoco.MjModel:
    """Compile MJCF text (e.g. from :func:`model_xml`), with a clear error if it is invalid."""
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as error:  # MuJoCo reports XML and compile errors as ValueError
        raise ValueError(f"invalid hexapod MJCF: {error}") from error


def load_model(xml_path: str | Path | None = None) -> mujoco.MjModel:
    """Compile the hexapod (``assets/hexapod.xml`` by default) into a ``mujoco.MjModel``."""
    path = Path(xml_path) if xml_path is not None else HEXAPOD_XML
    if not path.is_file():
        raise FileNotFoundError(f"hexapod MJCF file not found: {path}")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as error:
        raise ValueError(f"invalid hexapod MJCF file {path}: {error}") from error
