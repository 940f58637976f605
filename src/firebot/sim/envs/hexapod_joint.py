"""``firebot/HexapodJoint-v0``: the paper's experiment, one learned joint angle on the full robot.

Description
-----------
The learned quantity is one joint angle θ with 13 states, −120° … +120° in 20° steps, as in the
paper. Every other joint follows a fixed coupling to θ (below), and the torso moves only because
feet push on the floor in MuJoCo: nothing scripts the body's motion. Each action moves θ by
±20°, sets the 18 servo targets the coupling gives, simulates ``step_duration_s`` and measures
how far the torso went along x.

The coupling (θ → 18 targets)
-----------------------------
The legs form two tripods, A = {L1, R2, L3} (holding the reference leg L1) and
B = {R1, L2, R3}. θ plays two roles:

* **Its value sets which tripod carries the body** (θ is the reference servo of a weight-shift
  linkage): tripod A's feet are raised by ``lift_height_m * clip((θc − θ) / lift_ramp_deg, 0, 1)``
  and B's by ``lift_height_m * clip((θ − θc) / lift_ramp_deg, 0, 1)``, with
  θc = ``weight_transfer_deg``. Above θc tripod A stands and B is in the air; below θc the
  reverse. The raised foot heights are turned into femur/tibia angles by the leg's inverse
  kinematics at the standing reach.
* **The direction of its last change, d = ±1, sets the coxa stroke**: tripod A's coxas are at
  −d·``stroke_deg`` (feet back when θ last rose), tripod B's at +d·``stroke_deg``. So a step
  that *reverses* θ's direction swings both tripods' feet through a full stroke (A backwards
  and B forwards, or the other way round); a step that *continues* in the same direction only
  shifts the weight. A limit step that leaves θ unchanged changes nothing.

Within a step the new lift targets are applied first and the new coxa targets
``lift_lead_s`` later, so a stroke happens on the tripod that has just been put down.
A reversing step walks forward only if the tripod whose feet sweep backwards is the one on the
floor at the new θ: a +20° reversal into θ > θc (A down, A's feet go back) or a −20°
reversal into θ < θc (B down, B's feet go back). The only two-state cycle of adjacent angles in
which *both* steps do that is the pair straddling θc; every other adjacent cycle pushes forward
on one step and backward on the other. The default θc = −30° puts that pair at −40°/−20°, where
the paper's robot found its gait, so the two can be compared like for like; that it walks, how
fast, and whether Q-learning finds it are outcomes of the physics and the learning, not of the
coupling (``weight_transfer_deg`` moves it: tested).

Action space
------------
``Discrete(2)``: 0 = θ + 20°, 1 = θ − 20°; at a limit (±120°) the angle stays.

Observation space
-----------------
``Discrete(13)``: the index of θ, 0 = −120° … 6 = 0° … 12 = +120° (:data:`THETA_DEG`).

Rewards (the paper's Table 2, plus its velocity bonus)
------------------------------------------------------
With Δx the torso's x displacement over the step and ε = ``unchanged_threshold_m``:

=====================  =========================================================  =======
term (``info`` key)     condition                                                  value
=====================  =========================================================  =======
``reward_behind_start`` the torso ends the step behind the episode's starting x     −100
                        by more than ε (this replaces the three terms below)
``reward_forward``      Δx > ε                                                      +20
``reward_backward``     Δx < −ε                                                     −5
``reward_unchanged``    |Δx| ≤ ε                                                    0
``reward_stall``        the last four angles repeat with period ≤ 2 (the policy     −10
                        has converged to a cycle) and the torso advanced ≤ ε over
                        the last two steps (the cycle does not advance)
``reward_velocity``     ``velocity_bonus_weight`` · Δx / ``step_duration_s``        k·v
=====================  =========================================================  =======

The reward is the sum of these terms (``info`` carries each, tested). Values are keyword
arguments.

Starting state
--------------
θ = 0°, reached as if by a downward step (d = −1: A's feet forward, B's back; A stands). The
robot is reset to its standing pose, optionally with uniform joint noise of
``reset_noise_scale`` rad drawn from ``self.np_random``, and settles for ``settle_s``.

Episode end
-----------
Terminated when the torso ends a step behind its starting x (the −100 case; the failure that
ends a trial, so the penalty is paid once and does not leak into the values of every state
visited while behind: ``terminate_when_behind_start=False`` keeps going) or turns over (its up
axis's z below ``min_upright``). Truncation is left to ``TimeLimit`` (the registration's
``max_episode_steps``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from firebot.sim.model import (
    GEOMETRY,
    LEG_NAMES,
    SIDE_CAMERA,
    STANDING_HEIGHT,
    STANDING_REACH,
    HexapodGeometry,
)
from firebot.sim.physics import HexapodPhysics

THETA_DEG: np.ndarray = np.arange(-120, 121, 20)
"""The 13 states of θ, degrees (the paper's joint range in 20° steps)."""
THETA_STEP_DEG = 20
ACTION_DELTA_DEG: tuple[int, int] = (+THETA_STEP_DEG, -THETA_STEP_DEG)
"""Action 0 raises θ by 20°, action 1 lowers it."""
START_INDEX = int(np.flatnonzero(THETA_DEG == 0)[0])
TRIPOD_A: tuple[str, ...] = ("L1", "R2", "L3")
TRIPOD_B: tuple[str, ...] = ("R1", "L2", "R3")

THETA_SUCCESSOR: np.ndarray = np.stack(
    [np.minimum(np.arange(13) + 1, 12), np.maximum(np.arange(13) - 1, 0)], axis=1
)
"""(13, 2): the state index each action leads to from each state (a limit maps to itself)."""


@dataclass(frozen=True)
class JointCoupling:
    """The fixed map from (θ, direction of its last change) to the 18 servo targets."""

    stroke_deg: float = 15.0
    """Coxa stroke half-amplitude, degrees: each tripod's coxas sit at ±stroke_deg."""
    lift_height_m: float = 0.03
    """How far a fully raised tripod's feet are lifted above the standing foot height, m."""
    weight_transfer_deg: float = -30.0
    """θc: above it tripod A carries the body, below it tripod B."""
    lift_ramp_deg: float = 20.0
    """|θ − θc| over which a tripod's lift ramps from 0 to ``lift_height_m``, degrees."""

    def __post_init__(self) -> None:
        if not 0 < self.stroke_deg < 75:
            raise ValueError(
                f"stroke_deg must be in (0, 75) (the coxa range), got {self.stroke_deg}"
            )
        if not 0 <= self.lift_height_m < 0.08:
            raise ValueError(f"lift_height_m must be in [0, 0.08), got {self.lift_height_m}")
        if not self.lift_ramp_deg > 0:
            raise ValueError(f"lift_ramp_deg must be > 0, got {self.lift_ramp_deg}")


def tripod_lifts(theta_deg: float, coupling: JointCoupling) -> tuple[float, float]:
    """(lift of tripod A, lift of tripod B), m, at angle θ."""
    theta_c, ramp = coupling.weight_transfer_deg, coupling.lift_ramp_deg
    lift_a = coupling.lift_height_m * float(np.clip((theta_c - theta_deg) / ramp, 0.0, 1.0))
    lift_b = coupling.lift_height_m * float(np.clip((theta_deg - theta_c) / ramp, 0.0, 1.0))
    return lift_a, lift_b


def coupling_targets(
    theta_deg: float,
    direction: int,
    coupling: JointCoupling | None = None,
    geometry: HexapodGeometry = GEOMETRY,
) -> np.ndarray:
    """The 18 servo targets (rad, leg-major) for angle θ whose last change had sign ``direction``."""
    coupling = coupling if coupling is not None else JointCoupling()
    if direction not in (-1, 1):
        raise ValueError(f"direction must be +1 or -1, got {direction!r}")
    lift_a, lift_b = tripod_lifts(theta_deg, coupling)
    stroke = math.radians(coupling.stroke_deg)
    foot_depth = STANDING_HEIGHT - geometry.foot_radius  # foot centre below the hip when standing
    targets = np.empty(3 * len(LEG_NAMES))
    for leg, name in enumerate(LEG_NAMES):
        in_a = name in TRIPOD_A
        femur, tibia = geometry.planar_leg_angles(
            STANDING_REACH, foot_depth - (lift_a if in_a else lift_b)
        )
        # coxa + swings the foot forward on both sides: A's feet go back when θ rises
        coxa = -direction * stroke if in_a else direction * stroke
        targets[3 * leg : 3 * leg + 3] = (coxa, femur, tibia)
    return targets


class HexapodJointEnv(gym.Env):
    """The paper's one-joint Q-learning task on the simulated hexapod (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(
        self,
        step_duration_s: float = 0.2,
        lift_lead_s: float = 0.06,
        stroke_deg: float = 15.0,
        lift_height_m: float = 0.03,
        weight_transfer_deg: float = -30.0,
        lift_ramp_deg: float = 20.0,
        forward_reward: float = 20.0,
        backward_reward: float = -5.0,
        behind_start_reward: float = -100.0,
        unchanged_reward: float = 0.0,
        stall_reward: float = -10.0,
        velocity_bonus_weight: float = 20.0,
        unchanged_threshold_m: float = 0.005,
        settle_s: float = 0.4,
        initial_direction: int = -1,
        reset_noise_scale: float = 0.0,
        min_upright: float = 0.3,
        terminate_when_behind_start: bool = True,
        render_mode: str | None = None,
    ) -> None:
        self.coupling = JointCoupling(stroke_deg, lift_height_m, weight_transfer_deg, lift_ramp_deg)
        if not step_duration_s > 0:
            raise ValueError(f"step_duration_s must be > 0, got {step_duration_s}")
        if not 0 <= lift_lead_s < step_duration_s:
            raise ValueError(
                f"lift_lead_s must be in [0, step_duration_s={step_duration_s}), got {lift_lead_s}"
            )
        if initial_direction not in (-1, 1):
            raise ValueError(f"initial_direction must be +1 or -1, got {initial_direction!r}")
        if unchanged_threshold_m < 0 or reset_noise_scale < 0 or settle_s < 0:
            raise ValueError("unchanged_threshold_m, reset_noise_scale and settle_s must be >= 0")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.physics = HexapodPhysics()
        dt = self.physics.timestep
        self._n_substeps = max(1, round(step_duration_s / dt))
        self._n_lead = round(lift_lead_s / dt)
        self._n_settle = round(settle_s / dt)
        self.step_duration_s = self._n_substeps * dt
        self.rewards = {
            "forward": float(forward_reward),
            "backward": float(backward_reward),
            "behind_start": float(behind_start_reward),
            "unchanged": float(unchanged_reward),
            "stall": float(stall_reward),
        }
        self.velocity_bonus_weight = float(velocity_bonus_weight)
        self.unchanged_threshold_m = float(unchanged_threshold_m)
        self.initial_direction = int(initial_direction)
        self.reset_noise_scale = float(reset_noise_scale)
        self.min_upright = float(min_upright)
        self.terminate_when_behind_start = bool(terminate_when_behind_start)
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Discrete(len(THETA_DEG))
        self.action_space = gym.spaces.Discrete(2)
        self._index = START_INDEX
        self._direction = self.initial_direction
        self._x_start = 0.0
        self._theta_history: list[int] = []
        self._x_history: list[float] = []

    # ------------------------------------------------------------------ helpers
    @property
    def theta_deg(self) -> int:
        return int(THETA_DEG[self._index])

    @property
    def direction(self) -> int:
        """Sign of θ's last change (+1 up, −1 down)."""
        return self._direction

    def targets(self, index: int | None = None, direction: int | None = None) -> np.ndarray:
        """Servo targets (18,) rad of state ``index`` (default: current) and ``direction``."""
        index = self._index if index is None else index
        direction = self._direction if direction is None else direction
        return coupling_targets(float(THETA_DEG[index]), direction, self.coupling)

    def _torso_x(self) -> float:
        return float(self.physics.torso_position()[0])

    def _info(self) -> dict[str, Any]:
        return {
            "theta_deg": self.theta_deg,
            "direction": self._direction,
            "x_position": self._torso_x(),
            "x_start": self._x_start,
            "torso_height": self.physics.torso_height(),
            "sim_time": self.physics.sim_time,
        }

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.physics.reset(qpos_noise=self.reset_noise_scale, rng=self.np_random)
        self._index = START_INDEX
        self._direction = self.initial_direction
        if self._n_settle:
            self.physics.step(self.targets(), self._n_settle)
        self._x_start = self._torso_x()
        self._theta_history = [self._index]
        self._x_history = [self._x_start]
        return self._index, self._info()

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action must be 0 (+20 deg) or 1 (-20 deg), got {action!r}")
        action = int(action)
        x_before = self._torso_x()
        new_index = int(THETA_SUCCESSOR[self._index, action])
        if new_index != self._index:  # at a limit the angle (and so every target) stays
            new_direction = 1 if new_index > self._index else -1
            if self._n_lead:
                # first shift the weight (lift targets of the new θ, old coxa stroke) ...
                self.physics.step(self.targets(new_index, self._direction), self._n_lead)
            self._index, self._direction = new_index, new_direction
            # ... then swing the coxas
            self.physics.step(self.targets(), self._n_substeps - self._n_lead)
        else:
            self.physics.step(self.targets(), self._n_substeps)
        x_after = self._torso_x()
        dx = x_after - x_before
        self._theta_history = (self._theta_history + [self._index])[-4:]
        self._x_history = (self._x_history + [x_after])[-4:]

        reward_info = self._reward_terms(dx, x_after)
        reward = float(sum(reward_info.values()))
        terminated = bool(self.physics.torso_upright() < self.min_upright) or (
            self.terminate_when_behind_start and reward_info["reward_behind_start"] != 0.0
        )
        info = {**self._info(), "x_displacement": dx, **reward_info}
        return self._index, reward, terminated, False, info

    def _reward_terms(self, dx: float, x_after: float) -> dict[str, float]:
        eps = self.unchanged_threshold_m
        terms = {f"reward_{k}": 0.0 for k in ("behind_start", "forward", "backward", "unchanged")}
        if x_after < self._x_start - eps:
            terms["reward_behind_start"] = self.rewards["behind_start"]
        elif dx > eps:
            terms["reward_forward"] = self.rewards["forward"]
        elif dx < -eps:
            terms["reward_backward"] = self.rewards["backward"]
        else:
            terms["reward_unchanged"] = self.rewards["unchanged"]
        thetas, xs = self._theta_history, self._x_history
        in_cycle = len(thetas) == 4 and thetas[3] == thetas[1] and thetas[2] == thetas[0]
        advanced = len(xs) == 4 and xs[3] - xs[1] > eps
        terms["reward_stall"] = self.rewards["stall"] if in_cycle and not advanced else 0.0
        terms["reward_velocity"] = self.velocity_bonus_weight * dx / self.step_duration_s
        return terms

    def render(self):
        if self.render_mode == "rgb_array":
            return self.physics.render(SIDE_CAMERA, width=480, height=360)
        return None

    def close(self) -> None:
        self.physics.close()
