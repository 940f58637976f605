"""Static human figures: Gymnasium's humanoid scaled to an adult, posed, and frozen in that pose.

The figure is ``gymnasium/envs/mujoco/assets/humanoid.xml`` loaded as an ``MjSpec``. Its actuators,
tendons, lights, cameras, floor and assets are removed, every length is scaled so the standing
figure is ``height_m`` tall, and a face plate (a thin box named ``face`` on the front of the head,
the head's +x) is added. To pose it, MuJoCo itself runs the forward kinematics of the jointed
figure with the pose's joint angles; each body's pose relative to its parent is then written back
into the spec and every joint is deleted. The result has no degrees of freedom: attached to the
building it is welded to the world and cannot sag or move, and it never collides with other
static geoms (MuJoCo skips static–static pairs), only with the robot.

Figure frame: origin on the floor under the centre of the posed figure's bounding box, z up; the
figure's front (where a standing figure faces) is +x before the pose's orientation is applied.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

FACE_GEOM = "face"
HEAD_GEOM = "head"
TORSO_GEOM = "torso1"
SKIN_GEOMS = ("head", "face", "right_hand", "left_hand")
"""Humanoid geoms that are bare skin; the others are clothed."""

POSES = ("lying_back", "lying_side", "face_down", "sitting_wall", "slumped_furniture")
"""Survivor poses (issue 12)."""
STANDING = "standing"
"""The mannequin's pose."""


def _rot_y(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


# Orientation of the torso (the humanoid's root) and joint angles in degrees, per pose. Signs were
# checked on renders: hip_y < 0 swings the thigh forward, knee < 0 folds the shin back.
# Arms hanging at the sides: the shoulder angles that put each hand lowest (a grid search over the
# humanoid's two shoulder hinges, whose axes are oblique).
_ARMS_DOWN = {"right_shoulder1": 35, "right_shoulder2": -85, "left_shoulder1": -40,
              "left_shoulder2": 80}  # fmt: skip
_POSE_TABLE: dict[str, tuple[np.ndarray, dict[str, float]]] = {
    STANDING: (np.eye(3), _ARMS_DOWN),
    # front (+x) → up, head → −x
    "lying_back": (_rot_y(-90), _ARMS_DOWN),
    # left side down, front → +y, head → −x; knees drawn up (recovery position)
    "lying_side": (
        np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]),
        {**_ARMS_DOWN, "right_hip_y": -50, "right_knee": -80, "left_hip_y": -30, "left_knee": -60},
    ),
    # front → down, head → +x
    "face_down": (_rot_y(90), {**_ARMS_DOWN, "right_hip_x": -10}),
    # seated on the floor, back (−x) against a wall, legs out, knees slightly up
    "sitting_wall": (
        _rot_y(-8),
        {**_ARMS_DOWN, "right_hip_y": -95, "left_hip_y": -95, "right_knee": -25, "left_knee": -25},
    ),
    # seated against furniture, torso slumped forward and to the side, head hanging
    "slumped_furniture": (
        _rot_y(25) @ np.array([[1, 0, 0], [0, math.cos(0.35), -math.sin(0.35)],
                               [0, math.sin(0.35), math.cos(0.35)]]),  # fmt: skip
        {**_ARMS_DOWN, "abdomen_y": -30, "right_hip_y": -80, "left_hip_y": -80,
         "right_knee": -40, "left_knee": -20},  # fmt: skip
    ),
}


def humanoid_xml_path() -> Path:
    import gymnasium

    path = Path(gymnasium.__file__).parent / "envs" / "mujoco" / "assets" / "humanoid.xml"
    if not path.is_file():
        raise FileNotFoundError(f"Gymnasium's humanoid model not found at {path}; reinstall gymnasium")
    return path


@dataclass(frozen=True)
class PosedFigure:
    """Where the parts of a posed figure are, in the figure frame (see the module docstring), m."""

    pose: str
    head_center: np.ndarray
    """(3,) centre of the head sphere."""
    face_center: np.ndarray
    """(3,) centre of the face plate."""
    face_normal: np.ndarray
    """(3,) unit vector out of the face (where the face looks)."""
    torso_center: np.ndarray
    """(3,) centre of the chest capsule."""
    half_extent: np.ndarray
    """(3,) half-size of the bounding box; its centre is (0, 0, half_extent[2])."""
    body_poses: dict[str, tuple[np.ndarray, np.ndarray]]
    """Body name → (pos (3,), quat (4,) wxyz) relative to its parent body (torso: to the frame)."""


def _stripped_humanoid() -> mujoco.MjSpec:
    """The humanoid with only its bodies, joints and geoms, free joint removed, torso at the origin."""
    spec = mujoco.MjSpec.from_file(str(humanoid_xml_path()))
    for kind in ("actuators", "tendons", "lights", "cameras", "materials", "textures", "keys"):
        for element in list(getattr(spec, kind)):
            spec.delete(element)
    spec.delete(spec.geom("floor"))
    spec.delete(spec.joint("root"))
    spec.default.geom.material = ""
    spec.nuser_geom = 0
    for geom in spec.geoms:
        geom.userdata = []
        geom.material = ""
    spec.body("torso").pos = [0.0, 0.0, 0.0]
    return spec


def _scale(spec: mujoco.MjSpec, factor: float) -> None:
    for body in spec.bodies[1:]:
        body.pos = np.asarray(body.pos) * factor
    for joint in spec.joints:
        joint.pos = np.asarray(joint.pos) * factor
    for geom in spec.geoms:
        geom.pos = np.asarray(geom.pos) * factor
        geom.size = np.asarray(geom.size) * factor
        if not np.isnan(geom.fromto[0]):
            geom.fromto = np.asarray(geom.fromto) * factor


def _world_aabb(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """(low (3,), high (3,)) of all geoms' world-aligned boxes."""
    rot = data.geom_xmat.reshape(-1, 3, 3)  # (G, 3, 3)
    centre = data.geom_xpos + np.einsum("gij,gj->gi", rot, model.geom_aabb[:, :3])
    half = np.einsum("gij,gj->gi", np.abs(rot), model.geom_aabb[:, 3:])
    return (centre - half).min(axis=0), (centre + half).max(axis=0)


@functools.lru_cache(maxsize=1)
def _scale_factor(height_m: float) -> float:
    spec = _stripped_humanoid()
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    low, high = _world_aabb(model, data)
    return height_m / float(high[2] - low[2])


def _add_face_plate(spec: mujoco.MjSpec, factor: float) -> None:
    head = spec.geom(HEAD_GEOM)
    radius = float(head.size[0])
    # the plate's front (+x) face carries the face texture; it sits just in front of the
    # sphere (any deeper and the sphere's front pokes through the middle of the face)
    spec.body("torso").add_geom(
        name=FACE_GEOM,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=np.asarray(head.pos) + [1.0 * radius + 0.004 * factor, 0.0, -0.05 * radius],
        size=[0.004 * factor, 0.62 * radius, 0.78 * radius],
    )


def _jointed_figure(height_m: float) -> tuple[mujoco.MjSpec, float]:
    factor = _scale_factor(height_m)
    spec = _stripped_humanoid()
    _scale(spec, factor)
    _add_face_plate(spec, factor)
    return spec, factor


@functools.lru_cache(maxsize=16)
def posed_figure(pose: str, height_m: float = 1.7) -> PosedFigure:
    """Forward kinematics of the figure in ``pose`` (cached: one small compile per pose)."""
    if pose not in _POSE_TABLE:
        raise ValueError(f"unknown figure pose {pose!r}; choose from {sorted(_POSE_TABLE)}")
    orientation, angles = _POSE_TABLE[pose]
    spec, _ = _jointed_figure(height_m)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.asarray(orientation, dtype=float).ravel())
    spec.body("torso").quat = quat
    model = spec.compile()
    data = mujoco.MjData(model)
    for joint_name, degrees in angles.items():
        joint = model.joint(joint_name)
        low, high = np.degrees(joint.range)  # the humanoid's limits keep each pose anatomical
        data.qpos[joint.qposadr[0]] = math.radians(float(np.clip(degrees, low, high)))
    mujoco.mj_kinematics(model, data)
    low, high = _world_aabb(model, data)
    offset = np.array([(low[0] + high[0]) / 2, (low[1] + high[1]) / 2, low[2]])

    body_poses: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for body_id in range(1, model.nbody):
        parent = model.body_parentid[body_id]
        pos_world, quat_world = data.xpos[body_id], data.xquat[body_id]
        if parent == 0:
            rel_pos, rel_quat = pos_world - offset, quat_world.copy()
        else:
            inv_parent = np.zeros(4)
            mujoco.mju_negQuat(inv_parent, data.xquat[parent])
            rel_pos = np.zeros(3)
            mujoco.mju_rotVecQuat(rel_pos, pos_world - data.xpos[parent], inv_parent)
            rel_quat = np.zeros(4)
            mujoco.mju_mulQuat(rel_quat, inv_parent, quat_world)
        body_poses[model.body(body_id).name] = (rel_pos, rel_quat)

    def geom_centre(name: str) -> np.ndarray:
        return data.geom_xpos[model.geom(name).id] - offset

    face_rot = data.geom_xmat[model.geom(FACE_GEOM).id].reshape(3, 3)
    return PosedFigure(
        pose=pose,
        head_center=geom_centre(HEAD_GEOM),
        face_center=geom_centre(FACE_GEOM),
        face_normal=face_rot[:, 0].copy(),
        torso_center=geom_centre(TORSO_GEOM),
        half_extent=(high - low) / 2,
        body_poses=body_poses,
    )


def static_figure_spec(pose: str, height_m: float = 1.7) -> mujoco.MjSpec:
    """A fresh spec of the figure frozen in ``pose`` (no joints), in the figure frame."""
    figure = posed_figure(pose, height_m)
    spec, _ = _jointed_figure(height_m)
    for joint in list(spec.joints):
        spec.delete(joint)
    for name, (pos, quat) in figure.body_poses.items():
        body = spec.body(name)
        body.pos, body.quat = pos, quat
    spec.compiler.degree = False
    return spec
