"""Leg inverse kinematics for the hexapod, vectorised over the six legs.

Conventions are the model's (see :mod:`firebot.sim.model`): torso frame +x forward, +y left,
+z up; coxa ``+`` swings the foot forward on both sides, femur ``+`` lifts the knee, tibia ``+``
folds the tibia down. :meth:`HexapodGeometry.foot_position` is the slow, obvious forward
kinematics the tests check :func:`inverse_kinematics` against.
"""

from __future__ import annotations

import numpy as np

from firebot.sim.model import GEOMETRY, STANDING_HEIGHT, STANDING_REACH, HexapodGeometry


def _leg_arrays(geometry: HexapodGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    hips = np.asarray(geometry.hip_positions, dtype=float)  # (6, 3)
    neutral_yaw = np.asarray(geometry.neutral_coxa_yaw, dtype=float)  # (6,)
    yaw_sign = np.array([geometry.coxa_yaw_sign(i) for i in range(len(geometry.leg_names))])
    return hips, neutral_yaw, yaw_sign


def neutral_foot_positions(
    height: float = STANDING_HEIGHT,
    reach: float = STANDING_REACH,
    geometry: HexapodGeometry = GEOMETRY,
) -> np.ndarray:
    """(6, 3) foot-site positions in the torso frame of the standing pose (coxas neutral).

    ``height`` is the torso centre's height above the floor, ``reach`` the horizontal
    hip-to-foot distance; the same pose as :func:`firebot.sim.model.standing_targets`.
    """
    hips, neutral_yaw, _ = _leg_arrays(geometry)
    feet = hips.copy()
    feet[:, 0] += reach * np.cos(neutral_yaw)
    feet[:, 1] += reach * np.sin(neutral_yaw)
    feet[:, 2] = -(height - geometry.foot_radius)
    return feet


def forward_kinematics(angles: np.ndarray, geometry: HexapodGeometry = GEOMETRY) -> np.ndarray:
    """(6, 3) foot positions in the torso frame for 18 joint angles (rad, leg-major)."""
    return geometry.foot_positions(angles)


def inverse_kinematics(feet: np.ndarray, geometry: HexapodGeometry = GEOMETRY) -> np.ndarray:
    """18 joint angles (rad, leg-major) placing each foot site at ``feet`` (6, 3), torso frame.

    The knee-up solution of each leg's femur–tibia chain. Raises ``ValueError`` naming the leg
    when a target is out of reach or needs a joint beyond its range.
    """
    feet = np.asarray(feet, dtype=float)
    n_legs = len(geometry.leg_names)
    if feet.shape != (n_legs, 3):
        raise ValueError(f"foot targets must have shape ({n_legs}, 3), got {feet.shape}")
    if not np.all(np.isfinite(feet)):
        raise ValueError("foot targets contain NaN or infinite values")
    hips, neutral_yaw, yaw_sign = _leg_arrays(geometry)
    delta = feet - hips  # (6, 3)
    yaw = np.arctan2(delta[:, 1], delta[:, 0])
    # Wrap the yaw difference to (-pi, pi] so rear legs (neutral yaw +-135 deg) do not jump.
    coxa = yaw_sign * np.angle(np.exp(1j * (yaw - neutral_yaw)))
    horizontal = np.hypot(delta[:, 0], delta[:, 1]) - geometry.coxa_length
    vertical = delta[:, 2]
    distance = np.hypot(horizontal, vertical)
    femur_l, tibia_l = geometry.femur_length, geometry.tibia_length
    reachable = (distance >= abs(femur_l - tibia_l)) & (distance <= femur_l + tibia_l)
    if not np.all(reachable):
        leg = int(np.flatnonzero(~reachable)[0])
        raise ValueError(
            f"foot target {feet[leg].round(4).tolist()} of leg {geometry.leg_names[leg]} is out "
            f"of reach (femur-to-foot distance {distance[leg]:.3f} m, leg spans "
            f"[{abs(femur_l - tibia_l):.3f}, {femur_l + tibia_l:.3f}] m)"
        )
    # Law of cosines at the femur joint: the knee sits above the femur-to-foot line.
    cos_femur = (femur_l**2 + distance**2 - tibia_l**2) / (2 * femur_l * distance)
    femur = np.arctan2(vertical, horizontal) + np.arccos(np.clip(cos_femur, -1.0, 1.0))
    knee_h, knee_v = femur_l * np.cos(femur), femur_l * np.sin(femur)
    tibia = femur - np.arctan2(vertical - knee_v, horizontal - knee_h)
    angles = np.stack([coxa, femur, tibia], axis=1)  # (6, 3)
    ranges = geometry.joint_ranges.reshape(n_legs, 3, 2)
    outside = (angles < ranges[..., 0] - 1e-9) | (angles > ranges[..., 1] + 1e-9)
    if np.any(outside):
        leg, joint = (int(i) for i in np.argwhere(outside)[0])
        kind = ("coxa", "femur", "tibia")[joint]
        raise ValueError(
            f"foot target {feet[leg].round(4).tolist()} needs {geometry.leg_names[leg]}_{kind} = "
            f"{np.degrees(angles[leg, joint]):.1f} deg, outside its range "
            f"{np.degrees(ranges[leg, joint]).round(1).tolist()} deg"
        )
    return angles.reshape(-1)
