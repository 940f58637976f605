"""``firebot/Hexapod-v0``: the whole hexapod, 18 continuous servo targets, a dense walking reward."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from firebot.sim.model import SIDE_CAMERA, load_model_from_string, model_xml
from firebot.sim.physics import N_JOINTS, HexapodPhysics

OBSERVATION_LAYOUT: dict[str, slice] = {
    "torso_height": slice(0, 1),
    "torso_quat": slice(1, 5),
    "joint_angles": slice(5, 23),
    "torso_velocity": slice(23, 26),
    "torso_angular_velocity": slice(26, 29),
    "joint_velocities": slice(29, 47),
    "foot_contacts": slice(47, 53),
}
"""Where each quantity sits in the observation vector (see :class:`HexapodEnv`)."""
OBSERVATION_SIZE = 53
_OBSERVATION_LIMITS: dict[str, float] = {
    "torso_height": 10.0,  # m
    "torso_quat": 1.0,
    "joint_angles": float(np.pi),  # rad; the joint ranges (at most ±150°) lie inside
    "torso_velocity": 10.0,  # m/s
    "torso_angular_velocity": 50.0,  # rad/s
    "joint_velocities": 100.0,  # rad/s
    "foot_contacts": 1.0,
}
"""Symmetric bounds of each observation block; values are clipped to them (finite bounds, because
Gymnasium's checker warns on infinite ones; a standing or walking robot stays far inside)."""
OBSERVATION_HIGH = np.concatenate(
    [
        np.full(block.stop - block.start, _OBSERVATION_LIMITS[name])
        for name, block in OBSERVATION_LAYOUT.items()
    ]
)
OBSERVATION_LOW = -OBSERVATION_HIGH
OBSERVATION_LOW[OBSERVATION_LAYOUT["foot_contacts"]] = 0.0


class HexapodEnv(gym.Env):
    """The firebot hexapod learning to walk forward (+x) on flat ground.

    ## Description
    A 2.34 kg six-legged robot (a 0.30 × 0.16 × 0.05 m torso and six legs of three hinge joints:
    coxa yaw, femur pitch, tibia pitch) driven by 18 position servos (kp 15 N·m/rad, ±2.5 N·m).
    The goal is to move forward along the world's +x axis without falling or flipping over.
    The model, its dimensions and sign conventions are in ``docs/hexapod_model.md``.

    ## Action Space
    ``Box(-1, 1, shape=(18,), dtype=float32)``: normalised servo targets, leg-major (L1_coxa,
    L1_femur, L1_tibia, L2_coxa, …, R3_tibia). Action ``a`` commands the angle
    ``a · half_range`` rad, where the (symmetric) joint ranges are coxa ±1.309 rad (±75°),
    femur ±2.094 (±120°), tibia ±2.618 (±150°); ``env.unwrapped.action_to_targets`` and
    ``targets_to_action`` convert. The standing pose is ``env.unwrapped.standing_action``.
    (Normalised rather than radians because Gymnasium's checker asks for a [−1, 1] Box.)

    ## Observation Space
    ``Box(OBSERVATION_LOW, OBSERVATION_HIGH, shape=(53,), dtype=float64)``, laid out as
    :data:`OBSERVATION_LAYOUT`; each block is clipped to finite bounds (height ±10 m, velocities
    ±10 m/s, ±50 rad/s torso, ±100 rad/s joints, angles ±π) that a working robot never reaches:

    | index | observation | unit |
    |---|---|---|
    | 0 | torso centre height z | m |
    | 1–4 | torso orientation quaternion (w, x, y, z), world frame | – |
    | 5–22 | joint angles, leg-major | rad |
    | 23–25 | torso linear velocity, world frame | m/s |
    | 26–28 | torso angular velocity, torso frame | rad/s |
    | 29–46 | joint angular velocities, leg-major | rad/s |
    | 47–52 | foot contacts L1…R3 (1.0 touching, 0.0 in the air) | – |

    The torso's x and y are not observed (the policy should not depend on where it is).

    ## Rewards
    ``reward = reward_forward + reward_healthy + reward_ctrl``, each in ``info``:

    - ``reward_forward = forward_reward_weight · x_velocity``, the torso's mean x velocity (m/s)
      over the step (Δx / dt),
    - ``reward_healthy = healthy_reward`` while the robot is healthy, else 0,
    - ``reward_ctrl = −ctrl_cost_weight · ‖action − standing_action‖²`` (normalised action
      units): deviating from the standing pose costs, which keeps the servos near that pose.

    ## Starting State
    Standing at the origin facing +x, torso at z = 0.10 m, every joint at its standing angle plus
    uniform noise in [−reset_noise_scale, reset_noise_scale] rad, joint velocities plus Gaussian
    noise of std ``reset_noise_scale`` rad/s (drawn from ``self.np_random``).

    ## Episode End
    - Termination (if ``terminate_when_unhealthy``): the robot is unhealthy, i.e. its torso height
      leaves ``healthy_z_range`` (fallen) or the z-component of its up axis drops below
      ``min_upright`` (tipped over / flipped), or the state is not finite.
    - Truncation: after ``max_episode_steps`` (1000 steps = 20 s at the default frame_skip),
      set by the registration through ``TimeLimit``.

    ## Arguments
    ``gymnasium.make("firebot/Hexapod-v0", forward_reward_weight=..., ...)`` with the keywords of
    ``__init__`` below; ``render_mode="rgb_array"`` renders ``camera_name`` at ``width × height``.
    ``extra_worldbody``/``extra_assets`` add terrain MJCF, ``floor_friction`` changes the floor's
    sliding friction and ``floor=False`` removes it (see :func:`firebot.sim.model.model_xml`).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        forward_reward_weight: float = 10.0,
        healthy_reward: float = 0.5,
        ctrl_cost_weight: float = 0.5,
        terminate_when_unhealthy: bool = True,
        healthy_z_range: tuple[float, float] = (0.04, 0.30),
        min_upright: float = 0.1,
        reset_noise_scale: float = 0.05,
        frame_skip: int = 10,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 400,
        camera_name: str = SIDE_CAMERA,
        extra_worldbody: str = "",
        extra_assets: str = "",
        floor_friction: float | None = None,
        floor: bool = True,
    ) -> None:
        if frame_skip < 1:
            raise ValueError(f"frame_skip must be >= 1, got {frame_skip}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        low_z, high_z = healthy_z_range
        if not low_z < high_z:
            raise ValueError(
                f"healthy_z_range must be (low, high) with low < high, got {healthy_z_range}"
            )
        if reset_noise_scale < 0:
            raise ValueError(f"reset_noise_scale must be >= 0, got {reset_noise_scale}")
        self._forward_reward_weight = forward_reward_weight
        self._healthy_reward = healthy_reward
        self._ctrl_cost_weight = ctrl_cost_weight
        self._terminate_when_unhealthy = terminate_when_unhealthy
        self._healthy_z_range = (float(low_z), float(high_z))
        self._min_upright = min_upright
        self._reset_noise_scale = reset_noise_scale
        self.frame_skip = int(frame_skip)
        self.render_mode = render_mode
        self.width, self.height, self.camera_name = int(width), int(height), camera_name

        model = load_model_from_string(
            model_xml(
                extra_worldbody=extra_worldbody,
                extra_assets=extra_assets,
                floor_friction=floor_friction,
                floor=floor,
            )
        )
        self.physics = HexapodPhysics(model)
        low, high = self.physics.ctrl_range.T
        if not np.allclose(low, -high):
            raise ValueError(
                "HexapodEnv assumes symmetric joint ranges; the model's ctrlrange is not"
            )
        self._half_range = high.copy()  # (18,) rad
        self.standing_action = self.targets_to_action(self.physics.standing)
        self.metadata = {**type(self).metadata, "render_fps": int(round(1.0 / self.dt))}

        self.action_space = spaces.Box(-1.0, 1.0, shape=(N_JOINTS,), dtype=np.float32)
        self.observation_space = spaces.Box(OBSERVATION_LOW, OBSERVATION_HIGH, dtype=np.float64)

    def action_to_targets(self, action: np.ndarray) -> np.ndarray:
        """Servo targets (18,) rad for a normalised action in [−1, 1] (clipped)."""
        return np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) * self._half_range

    def targets_to_action(self, targets: np.ndarray) -> np.ndarray:
        """The normalised action (18,) float32 that commands ``targets`` rad."""
        return (np.asarray(targets, dtype=np.float64) / self._half_range).astype(np.float32)

    @property
    def dt(self) -> float:
        """Control period, s (timestep × frame_skip)."""
        return self.physics.timestep * self.frame_skip

    @property
    def is_healthy(self) -> bool:
        """Torso height within healthy_z_range, upright enough, and a finite state."""
        physics = self.physics
        low_z, high_z = self._healthy_z_range
        finite = bool(
            np.all(np.isfinite(physics.data.qpos)) and np.all(np.isfinite(physics.data.qvel))
        )
        return (
            finite
            and low_z <= physics.torso_height() <= high_z
            and physics.torso_upright() >= self._min_upright
        )

    def _get_obs(self) -> np.ndarray:
        physics = self.physics
        observation = np.concatenate(
            [
                [physics.torso_height()],
                physics.torso_quat(),
                physics.joint_angles(),
                physics.torso_velocity(),
                physics.torso_angular_velocity(),
                physics.joint_velocities(),
                physics.foot_contacts().astype(np.float64),
            ]
        )
        return np.clip(observation, OBSERVATION_LOW, OBSERVATION_HIGH)

    def _get_rew(self, x_velocity: float, action: np.ndarray) -> tuple[float, dict[str, float]]:
        forward = self._forward_reward_weight * x_velocity
        healthy = self._healthy_reward if self.is_healthy else 0.0
        deviation = action.astype(np.float64) - self.standing_action.astype(np.float64)
        ctrl = -self._ctrl_cost_weight * float(np.sum(deviation**2))
        reward_info = {
            "reward_forward": float(forward),
            "reward_healthy": float(healthy),
            "reward_ctrl": ctrl,
        }
        return float(forward + healthy + ctrl), reward_info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        action = np.asarray(action, dtype=np.float32)
        if action.shape != (N_JOINTS,):
            raise ValueError(f"action must have shape ({N_JOINTS},), got {action.shape}")
        x_before = self.physics.torso_position()[0]
        self.physics.step(self.action_to_targets(action), self.frame_skip)
        position = self.physics.torso_position()
        x_velocity = (position[0] - x_before) / self.dt

        reward, reward_info = self._get_rew(x_velocity, action)
        terminated = self._terminate_when_unhealthy and not self.is_healthy
        info = {
            "x_position": float(position[0]),
            "y_position": float(position[1]),
            "torso_height": float(position[2]),
            "distance_from_origin": float(np.linalg.norm(position[:2])),
            "x_velocity": float(x_velocity),
            "foot_contacts": self.physics.foot_contacts(),
            **reward_info,
        }
        return self._get_obs(), reward, bool(terminated), False, info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        noise = self._reset_noise_scale
        self.physics.reset(qpos_noise=noise, qvel_noise=noise, rng=self.np_random)
        position = self.physics.torso_position()
        info = {
            "x_position": float(position[0]),
            "y_position": float(position[1]),
            "torso_height": float(position[2]),
            "distance_from_origin": float(np.linalg.norm(position[:2])),
            "foot_contacts": self.physics.foot_contacts(),
        }
        return self._get_obs(), info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return self.physics.render(self.camera_name, self.width, self.height)

    def close(self) -> None:
        self.physics.close()
