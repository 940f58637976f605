"""What the hexapod measures, by name: a thin wrapper of ``MjModel``/``MjData`` (dm_control style).

:class:`HexapodPhysics` owns one model and one data, resolves every name to an index once, and
exposes the robot's state as arrays in SI units. It knows nothing of rewards; tasks and
Gymnasium environments are built on top of it.

Frames: *world* is z-up with the floor at z = 0 and the robot starting at the origin facing +x.
*torso* is the torso's body frame (+x forward, +y left, +z up).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from firebot.sim.model import (
    ACTUATOR_NAMES,
    FOOT_SITE_NAMES,
    FRONT_CAMERA,
    JOINT_NAMES,
    ROOT_JOINT,
    STANDING_HEIGHT,
    TORSO_BODY,
    TOUCH_SENSOR_NAMES,
    load_model,
    standing_targets,
)

N_JOINTS = len(JOINT_NAMES)
N_LEGS = len(FOOT_SITE_NAMES)
CONTACT_FORCE_THRESHOLD = 1e-3
"""Touch-sensor reading (N) above which a foot counts as in contact (readings are 0 in the air)."""


def _name_to_id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    index = mujoco.mj_name2id(model, obj, name)
    if index < 0:
        raise ValueError(
            f"the hexapod model has no {obj.name.removeprefix('mjOBJ_').lower()} named {name!r}"
        )
    return index


def quat_to_rpy(quat: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad, intrinsic z-y'-x'' / aerospace order) of a unit quaternion (w, x, y, z)."""
    # Python floats and ``math``: the robot reads its tilt at every physics step (the gyro's
    # heading rate), and numpy's scalar calls cost 3x as much for the same values
    w, x, y, z = (float(v) for v in quat)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    # clamp: rounding can push the argument just past ±1 at ±90° pitch
    pitch = math.asin(min(max(2.0 * (w * y - z * x), -1.0), 1.0))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


class HexapodPhysics:
    """The simulated hexapod: reset, step with joint targets, read its state by name.

    Units: positions m, angles rad, linear velocities m/s, angular velocities rad/s, torques N·m,
    forces N, time s. Joint-indexed arrays have 18 entries in :data:`~firebot.sim.model.JOINT_NAMES`
    order (leg-major L1_coxa … R3_tibia); leg-indexed arrays have 6 rows in ``LEG_NAMES`` order.
    """

    def __init__(self, model: mujoco.MjModel | None = None) -> None:
        self.model = model if model is not None else load_model()
        self.data = mujoco.MjData(self.model)
        m = self.model
        joint_ids = [_name_to_id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        self._joint_qpos = np.array([m.jnt_qposadr[j] for j in joint_ids])
        self._joint_dof = np.array([m.jnt_dofadr[j] for j in joint_ids])
        self._actuators = np.array(
            [_name_to_id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in ACTUATOR_NAMES]
        )
        self._foot_sites = np.array(
            [_name_to_id(m, mujoco.mjtObj.mjOBJ_SITE, n) for n in FOOT_SITE_NAMES]
        )
        touch_ids = [_name_to_id(m, mujoco.mjtObj.mjOBJ_SENSOR, n) for n in TOUCH_SENSOR_NAMES]
        self._touch_adr = np.array([m.sensor_adr[s] for s in touch_ids])
        self._torso = _name_to_id(m, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY)
        root = _name_to_id(m, mujoco.mjtObj.mjOBJ_JOINT, ROOT_JOINT)
        self._root_qpos = int(m.jnt_qposadr[root])
        self._root_dof = int(m.jnt_dofadr[root])
        self.ctrl_range = m.actuator_ctrlrange[self._actuators].copy()  # (18, 2) rad
        self.standing = standing_targets()  # (18,) rad
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self.reset()

    # ------------------------------------------------------------------ control
    @property
    def timestep(self) -> float:
        """Physics timestep, s."""
        return float(self.model.opt.timestep)

    @property
    def sim_time(self) -> float:
        """Simulated time since the last reset, s."""
        return float(self.data.time)

    def reset(
        self,
        qpos_noise: float = 0.0,
        rng: np.random.Generator | int | None = None,
        qvel_noise: float = 0.0,
        targets: np.ndarray | None = None,
    ) -> None:
        """Put the robot in its standing pose at the origin, facing +x, feet on the floor.

        ``qpos_noise`` (rad) adds uniform noise in [−qpos_noise, qpos_noise] to each joint angle,
        ``qvel_noise`` (rad/s) adds Gaussian noise of that std to each joint velocity, both drawn
        from ``rng`` (a Generator or a seed). ``targets`` (18 rad) replaces the standing pose.
        """
        if qpos_noise < 0 or qvel_noise < 0:
            raise ValueError(
                f"noise scales must be >= 0, got qpos_noise={qpos_noise}, qvel_noise={qvel_noise}"
            )
        pose = self.standing if targets is None else self._check_targets(targets)
        mujoco.mj_resetData(self.model, self.data)
        q0 = self._root_qpos
        self.data.qpos[q0 : q0 + 3] = (0.0, 0.0, STANDING_HEIGHT)
        self.data.qpos[q0 + 3 : q0 + 7] = (1.0, 0.0, 0.0, 0.0)
        self.data.qpos[self._joint_qpos] = pose
        if qpos_noise > 0 or qvel_noise > 0:
            generator = np.random.default_rng(rng)
            self.data.qpos[self._joint_qpos] += generator.uniform(-qpos_noise, qpos_noise, N_JOINTS)
            self.data.qvel[self._joint_dof] += qvel_noise * generator.standard_normal(N_JOINTS)
        self.data.ctrl[self._actuators] = pose
        mujoco.mj_forward(self.model, self.data)

    def _check_targets(self, targets: np.ndarray) -> np.ndarray:
        targets = np.asarray(targets, dtype=float)
        if targets.shape != (N_JOINTS,):
            raise ValueError(f"joint targets must have shape ({N_JOINTS},), got {targets.shape}")
        if not np.all(np.isfinite(targets)):
            raise ValueError(f"joint targets must be finite, got {targets}")
        return targets

    def step(self, targets: np.ndarray, n_substeps: int = 1) -> None:
        """Set the 18 servo targets (rad; clamped to the ctrl range) and advance ``n_substeps`` steps."""
        if n_substeps < 1:
            raise ValueError(f"n_substeps must be >= 1, got {n_substeps}")
        self.data.ctrl[self._actuators] = self._check_targets(targets)
        mujoco.mj_step(self.model, self.data, nstep=int(n_substeps))

    def set_torso_pose(
        self, position: np.ndarray | None = None, quat: np.ndarray | None = None
    ) -> None:
        """Place the torso at ``position`` (m, world) with orientation ``quat`` (w, x, y, z), zero velocity."""
        q0 = self._root_qpos
        if position is not None:
            self.data.qpos[q0 : q0 + 3] = np.asarray(position, dtype=float).reshape(3)
        if quat is not None:
            quat = np.asarray(quat, dtype=float).reshape(4)
            norm = np.linalg.norm(quat)
            if not norm > 0:
                raise ValueError("torso quaternion must be non-zero")
            self.data.qpos[q0 + 3 : q0 + 7] = quat / norm
        self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------ torso
    def torso_position(self) -> np.ndarray:
        """Torso centre (3,), m, world frame."""
        return self.data.xpos[self._torso].copy()

    def torso_height(self) -> float:
        """Torso centre's z, m (height above the flat floor at z = 0)."""
        return float(self.data.xpos[self._torso, 2])

    def torso_quat(self) -> np.ndarray:
        """Torso orientation (4,) as a unit quaternion (w, x, y, z), world frame."""
        return self.data.xquat[self._torso].copy()

    def torso_rpy(self) -> np.ndarray:
        """Torso roll, pitch, yaw (3,), rad."""
        return quat_to_rpy(self.data.xquat[self._torso])

    def torso_rotation(self) -> np.ndarray:
        """Torso rotation matrix (3, 3), columns = torso axes in world frame."""
        return self.data.xmat[self._torso].reshape(3, 3).copy()

    def torso_upright(self) -> float:
        """z-component of the torso's up axis: 1 upright, 0 on its side, −1 upside down."""
        return float(self.data.xmat[self._torso, 8])

    def gravity_in_torso(self) -> np.ndarray:
        """Unit gravity direction (3,) in the torso frame; (0, 0, −1) when level."""
        return -self.data.xmat[self._torso].reshape(3, 3)[2].copy()

    def torso_velocity(self) -> np.ndarray:
        """Torso linear velocity (3,), m/s, world frame."""
        d0 = self._root_dof
        return self.data.qvel[d0 : d0 + 3].copy()

    def torso_angular_velocity(self) -> np.ndarray:
        """Torso angular velocity (3,), rad/s, torso frame."""
        d0 = self._root_dof
        return self.data.qvel[d0 + 3 : d0 + 6].copy()

    def center_of_mass(self) -> np.ndarray:
        """Whole-robot centre of mass (3,), m, world frame."""
        return self.data.subtree_com[self._torso].copy()

    # ------------------------------------------------------------------ joints and feet
    def joint_angles(self) -> np.ndarray:
        """Joint angles (18,), rad."""
        return self.data.qpos[self._joint_qpos].copy()

    def joint_velocities(self) -> np.ndarray:
        """Joint angular velocities (18,), rad/s."""
        return self.data.qvel[self._joint_dof].copy()

    def joint_targets(self) -> np.ndarray:
        """Current servo targets (18,), rad (the ctrl vector, after clamping by MuJoCo)."""
        low, high = self.ctrl_range.T
        return np.clip(self.data.ctrl[self._actuators], low, high)

    def joint_torques(self) -> np.ndarray:
        """Servo torques (18,), N·m (actuator forces, limited to the actuator force range)."""
        return self.data.actuator_force[self._actuators].copy()

    def foot_positions(self) -> np.ndarray:
        """Foot-sphere centres (6, 3), m, world frame."""
        return self.data.site_xpos[self._foot_sites].copy()

    def foot_contact_forces(self) -> np.ndarray:
        """Normal contact force on each foot (6,), N, from the touch sensors."""
        return self.data.sensordata[self._touch_adr].copy()

    def foot_contacts(self) -> np.ndarray:
        """Whether each foot touches something (6,), bool."""
        return self.data.sensordata[self._touch_adr] > CONTACT_FORCE_THRESHOLD

    # ------------------------------------------------------------------ rendering
    def render(self, camera: str = FRONT_CAMERA, width: int = 320, height: int = 240) -> np.ndarray:
        """An RGB image (height, width, 3) uint8 from a named camera (offscreen, ``MUJOCO_GL=egl``)."""
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            raise ValueError(f"the hexapod model has no camera named {camera!r}")
        key = (int(height), int(width))
        if key not in self._renderers:
            try:
                self._renderers[key] = mujoco.Renderer(self.model, height=key[0], width=key[1])
            except Exception as error:  # GL back-ends fail with several exception types
                raise RuntimeError(
                    f"offscreen rendering unavailable ({error}); install Mesa EGL and set MUJOCO_GL=egl"
                ) from error
        renderer = self._renderers[key]
        renderer.update_scene(self.data, camera=camera)
        return renderer.render().copy()

    def close(self) -> None:
        """Free the offscreen renderers."""
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()
