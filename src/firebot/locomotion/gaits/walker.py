"""Running gaits on the simulated hexapod: foot targets → leg IK → servo targets → MuJoCo.

:class:`Walker` wraps a :class:`~firebot.sim.physics.HexapodPhysics` and runs either a periodic
preset (:class:`~firebot.locomotion.gaits.generator.PhaseGaitGenerator`) or one pattern step at a time
(:class:`~firebot.locomotion.gaits.generator.PatternStepController`), recording a
:class:`~firebot.locomotion.gaits.metrics.GaitTrace` of what the simulation did.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firebot.locomotion.gaits.generator import GaitParams, PatternStepController, PhaseGaitGenerator
from firebot.locomotion.gaits.kinematics import inverse_kinematics, neutral_foot_positions
from firebot.locomotion.gaits.metrics import (
    TRACE_SAMPLE_FIELDS,
    FallCriteria,
    GaitTrace,
    support_polygon_margin,
)
from firebot.sim.physics import HexapodPhysics


@dataclass(frozen=True)
class WalkerConfig:
    """How gaits are executed on the simulated robot."""

    control_substeps: int = 5
    """Physics steps (2 ms each) per servo-target update: a 100 Hz controller."""
    stand_height_m: float = 0.10
    """Torso-centre height the foot targets are planned for, m."""
    stand_reach_m: float = 0.15
    """Horizontal hip-to-foot distance of the neutral feet, m."""
    settle_time_s: float = 0.3
    """Standing still after a reset before a walk starts, s."""
    start_z_offset_m: float = 0.0
    """Start this much above the default standing height (terrain with a raised plateau), m."""
    monitor_every: int = 3
    """Control steps between samples of margin / tilt / fall during a pattern step."""

    def __post_init__(self) -> None:
        if self.control_substeps < 1:
            raise ValueError(f"control_substeps must be >= 1, got {self.control_substeps}")
        if self.settle_time_s < 0:
            raise ValueError(f"settle_time_s must be >= 0, got {self.settle_time_s}")


class _Recorder:
    def __init__(self) -> None:
        self.rows: dict[str, list[np.ndarray]] = {k: [] for k in TRACE_SAMPLE_FIELDS}

    def add(self, physics: HexapodPhysics) -> None:
        self.rows["time"].append(physics.sim_time)
        self.rows["torso_position"].append(physics.torso_position())
        self.rows["torso_rpy"].append(physics.torso_rpy())
        self.rows["center_of_mass"].append(physics.center_of_mass())
        self.rows["foot_positions"].append(physics.foot_positions())
        self.rows["foot_contacts"].append(physics.foot_contacts())
        self.rows["joint_torques"].append(physics.joint_torques())
        self.rows["joint_velocities"].append(physics.joint_velocities())

    def trace(self, mass: float) -> GaitTrace:
        return GaitTrace(**{k: np.asarray(v) for k, v in self.rows.items()}, mass=mass)


@dataclass
class StepOutcome:
    """What one pattern step did in the simulation."""

    progress_m: float
    """Torso displacement along its own heading (torso +x on the ground) during the step, m."""
    min_margin_m: float
    """Smallest static stability margin sampled during the step, m."""
    mean_margin_m: float
    max_tilt_deg: float
    fell: bool
    planned_advance: float
    """Body advance the controller planned, in strides (0…1)."""


class Walker:
    """Executes gaits on one simulated hexapod and records what happened."""

    def __init__(
        self,
        physics: HexapodPhysics | None = None,
        params: GaitParams | None = None,
        config: WalkerConfig | None = None,
        fall: FallCriteria | None = None,
    ):
        self.physics = physics if physics is not None else HexapodPhysics()
        self.params = params if params is not None else GaitParams()
        self.config = config if config is not None else WalkerConfig()
        self.fall = fall if fall is not None else FallCriteria()
        params, config = self.params, self.config
        self.neutral_feet = neutral_foot_positions(config.stand_height_m, config.stand_reach_m)
        self.mass = float(np.sum(self.physics.model.body_mass))
        self.control_dt = config.control_substeps * self.physics.timestep
        self.controller = PatternStepController(params, self.neutral_feet)
        self.steps_per_pattern = max(1, int(round(params.swing_time_s / self.control_dt)))
        self.recorder: _Recorder | None = None
        self.x_start = 0.0
        self.odometer_m = 0.0
        """Forward progress along the heading summed over pattern steps since the reset, m."""

    # ------------------------------------------------------------------ low level
    def _apply(self, feet: np.ndarray) -> None:
        self.physics.step(inverse_kinematics(feet), n_substeps=self.config.control_substeps)
        if self.recorder is not None:
            self.recorder.add(self.physics)

    def reset(self, record: bool = False) -> None:
        """Stand at the origin and settle; start recording a trace when ``record``."""
        self.physics.reset()
        if self.config.start_z_offset_m:
            position = self.physics.torso_position()
            position[2] += self.config.start_z_offset_m
            self.physics.set_torso_pose(position)
        self.controller.reset()
        self.recorder = None
        for _ in range(int(round(self.config.settle_time_s / self.control_dt))):
            self._apply(self.neutral_feet)
        self.recorder = _Recorder() if record else None
        if self.recorder is not None:
            self.recorder.add(self.physics)
        self.x_start = float(self.physics.torso_position()[0])
        self.odometer_m = 0.0

    def trace(self) -> GaitTrace:
        """The trace recorded since the last ``reset(record=True)``."""
        if self.recorder is None:
            raise ValueError("nothing recorded: call reset(record=True) before walking")
        return self.recorder.trace(self.mass)

    def tilt_now(self) -> float:
        """Angle of the torso's z axis from vertical, deg."""
        return float(np.degrees(np.arccos(np.clip(self.physics.torso_upright(), -1.0, 1.0))))

    def has_fallen(self) -> bool:
        return bool(
            self.physics.torso_height() < self.fall.min_torso_height_m
            or self.tilt_now() > self.fall.max_tilt_deg
        )

    def margin_now(self) -> float:
        feet = self.physics.foot_positions()[:, :2]
        contacts = self.physics.foot_contacts()
        return support_polygon_margin(self.physics.center_of_mass()[:2], feet[contacts], feet)

    # ------------------------------------------------------------------ gaits
    def walk_phase_gait(self, generator: PhaseGaitGenerator, duration_s: float) -> None:
        """Run a periodic gait for ``duration_s`` seconds (from its phase 0)."""
        n = int(round(duration_s / self.control_dt))
        for k in range(1, n + 1):
            self._apply(generator.foot_targets(k * self.control_dt))

    def pattern_step(self, stance: np.ndarray, step_height_m: float | None = None) -> StepOutcome:
        """Execute one pattern step (one swing time) with the legs in ``stance`` on the ground."""
        p0 = self.physics.torso_position()[:2]
        heading = self.physics.torso_rotation()[:2, 0]  # torso +x on the ground
        heading = heading / max(float(np.linalg.norm(heading)), 1e-9)
        advance = self.controller.begin_step(stance, step_height_m)
        margins, tilts = [], []
        fell = False
        n = self.steps_per_pattern
        for k in range(1, n + 1):
            self._apply(self.controller.foot_targets(k / n))
            if k % self.config.monitor_every == 0 or k == n:
                margins.append(self.margin_now())
                tilts.append(self.tilt_now())
                fell = fell or self.has_fallen()
        self.controller.end_step()
        # Progress along the robot's own heading: exploration can turn the robot round, and
        # walking forward must count as forward whichever way it faces.
        progress = float((self.physics.torso_position()[:2] - p0) @ heading)
        self.odometer_m += progress
        return StepOutcome(
            progress_m=progress,
            min_margin_m=float(np.min(margins)),
            mean_margin_m=float(np.mean(margins)),
            max_tilt_deg=float(np.max(tilts)),
            fell=fell,
            planned_advance=advance,
        )


@dataclass(frozen=True)
class MeasureConfig:
    """How a gait is measured: a warm-up, then a window of steady walking."""

    warmup_cycles: float = 1.0
    """Gait cycles walked before the measurement window starts (start-up transient)."""
    duration_s: float = 6.0
    """Length of the measurement window, s (the same for every gait compared)."""

    def __post_init__(self) -> None:
        if self.warmup_cycles < 0:
            raise ValueError(f"warmup_cycles must be >= 0, got {self.warmup_cycles}")
        if not self.duration_s > 0:
            raise ValueError(f"duration_s must be > 0, got {self.duration_s}")


def measure_preset(walker: Walker, pattern, measure: MeasureConfig) -> tuple[dict, GaitTrace]:
    """Walk the periodic ``pattern`` (a :class:`GaitPattern`) and return its metrics and the
    trace of the measurement window."""
    from firebot.locomotion.gaits.metrics import gait_metrics

    generator = PhaseGaitGenerator(pattern, walker.params, walker.neutral_feet)
    warmup = measure.warmup_cycles * pattern.cycle_time(walker.params)
    walker.reset(record=True)
    walker.walk_phase_gait(generator, warmup + measure.duration_s)
    trace = walker.trace().window(warmup)
    return gait_metrics(trace, fall=walker.fall), trace


def measure_pattern_cycle(
    walker: Walker,
    cycle: list[int],
    measure: MeasureConfig,
    lead_in: list[int] | None = None,
    step_height_m: float | None = None,
) -> tuple[dict, GaitTrace, np.ndarray]:
    """Repeat the support-pattern ``cycle`` (after the optional ``lead_in`` patterns) and return
    its metrics, the measurement-window trace and the commanded stance masks (steps, 6)."""
    from firebot.locomotion.gaits.generator import pattern_to_mask
    from firebot.locomotion.gaits.metrics import gait_metrics

    if not cycle:
        raise ValueError("the pattern cycle is empty")
    step_s = walker.params.swing_time_s
    warmup = measure.warmup_cycles * len(cycle) * step_s
    n_steps = int(np.ceil((warmup + measure.duration_s) / step_s))
    sequence = list(lead_in or []) + [cycle[k % len(cycle)] for k in range(n_steps)]
    walker.reset(record=True)
    commanded = []
    for pattern in sequence:
        mask = pattern_to_mask(pattern)
        commanded.append(mask)
        walker.pattern_step(mask, step_height_m)
    lead = len(lead_in or []) * step_s
    trace = walker.trace().window(lead + warmup)
    return gait_metrics(trace, fall=walker.fall), trace, np.array(commanded)
