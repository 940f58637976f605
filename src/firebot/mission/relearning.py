"""When the robot is stranded in the building: online re-learning of its support patterns.

The mission's counterpart of :func:`firebot.locomotion.gaits.recovery.walk_and_recover` (the
``firebot gait recover`` machinery), run on the robot where it stands instead of on a test
strip, and judged by the robot's *own* measurements (leg odometry, gyro, the depth scans' slip
check and wall matching), never by the simulator's pose:

1. the tripod is stopped, all feet put down, and each tripod re-placed at its neutral stance
   (the :class:`~firebot.locomotion.gaits.generator.PatternStepController`'s start);
2. a :class:`~firebot.locomotion.gaits.whole_body.PatternQLearner` is given the tripod as its
   prior experience (the two tripod patterns alternating make a full stride per step; every
   other allowed 2-cycle is untried);
3. as in ``walk_and_recover``: bouts of a 2-cycle drawn by a Boltzmann distribution over the
   known cycle rewards (the fault's where tried, else the prior), at the gait's swing clearance
   or a higher one, value sweeps after each bout, then a greedy probe; the
   :class:`~firebot.locomotion.gaits.recovery.StuckMonitor`'s ``resumed`` on a probe ends it;
4. after ``budget_s`` of simulated time without ``resumed`` it gives up (the caller falls back to
   backing off and re-planning around the spot).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from firebot.locomotion.gaits.generator import (
    PatternStepController,
    mask_to_pattern,
    pattern_to_mask,
)
from firebot.locomotion.gaits.recovery import (
    RelearnConfig,
    StuckMonitor,
    StuckMonitorConfig,
    _sample_pair,
    cycle_rewards,
)
from firebot.locomotion.gaits.walker import StepOutcome
from firebot.locomotion.gaits.whole_body import PatternQConfig, PatternQLearner, step_reward


@dataclass(frozen=True)
class StrandedRelearnConfig:
    """Budget and schedule of re-learning where the robot got stuck."""

    budget_s: float = 20.0
    """Simulated time allowed for re-learning before the back-off fallback, s."""
    relearn: RelearnConfig = field(default_factory=lambda: RelearnConfig(bout_steps=6, probe_steps=14))
    """The recovery machinery's bout/probe schedule, temperature and extra clearances
    (``budget_s`` there is ignored: this config's budget applies)."""
    prior_tripod_reward: float = 1.0
    """Prior mean reward of the tripod 2-cycle (one full stride per pattern step)."""
    monitor: StuckMonitorConfig = field(default_factory=StuckMonitorConfig)
    """Windows of the probe's ``resumed`` judgement (default: the gait recover monitor's)."""


@dataclass
class RelearnOutcome:
    """What a re-learning episode did."""

    resumed: bool
    sim_time_s: float
    bouts: int
    steps: int
    progress_m: float
    """Forward progress by the robot's own estimate during re-learning, m."""
    step_height_m: float
    """Swing clearance of the best cycle found, m."""
    cycle: list[int]
    """The greedy 2-cycle (support patterns) at the end."""


def tripod_patterns() -> tuple[int, int]:
    """The two tripod support patterns (legs 0, 3, 4 vs 1, 2, 5 in LEG_NAMES order share a
    phase offset in ``PRESETS['tripod']``)."""
    from firebot.locomotion.gaits.generator import PRESETS

    offsets = np.asarray(PRESETS["tripod"].phase_offsets)
    first = offsets == offsets[0]
    return mask_to_pattern(first), mask_to_pattern(~first)


def relearn_where_stranded(robot, config: StrandedRelearnConfig, rng: np.random.Generator) -> RelearnOutcome:
    """Re-learn the support-pattern cycle online where ``robot`` (a mission Robot) stands."""
    params = robot.params
    stride = params.stride_m
    controller = PatternStepController(params, robot.driver.neutral)
    steps_per_pattern = max(1, int(round(params.swing_time_s / robot.control_dt)))
    expected = stride / params.swing_time_s
    monitor = StuckMonitor(expected, config.monitor)
    relearn = config.relearn
    t_start = robot.sim_time
    robot.stop()
    robot.restand()
    controller.reset()

    learner = PatternQLearner(PatternQConfig(), rng)
    a, b = tripod_patterns()
    learner.update(a, b, config.prior_tripod_reward, b, terminal=False)
    learner.update(b, a, config.prior_tripod_reward, a, terminal=False)
    prior = cycle_rewards(learner)
    prior[np.isnan(prior) & learner.allowed[:, None] & learner.allowed[None, :]] = 0.0
    learner.forget(relearn.forget_decay)
    clearances = (params.step_height_m, *relearn.extra_clearances_m)
    tables = [learner, *(copy.deepcopy(learner) for _ in relearn.extra_clearances_m)]
    valid_pair = learner.allowed[:, None] & learner.allowed[None, :]
    state = b  # all feet are down; the first bout or probe starts the tripod's other half
    odometer = 0.0
    steps = bouts = 0

    def step(action: int, learn: bool, level: int) -> bool:
        nonlocal state, odometer, steps
        before = robot.pose()
        controller.begin_step(pattern_to_mask(action), clearances[level])
        margins, tilts = [], []
        for k in range(1, steps_per_pattern + 1):
            robot.step_feet(controller.foot_targets(k / steps_per_pattern))
            margins.append(robot.support_margin())
            tilts.append(robot.tilt_deg())
        controller.end_step()
        if robot.sim_time >= robot.next_scan_time:
            robot.scan()
        after = robot.pose()
        progress = float((after.xy - before.xy) @ np.array([math.cos(after.yaw), math.sin(after.yaw)]))
        odometer += progress
        fell = robot.tilt_deg() > 45.0
        outcome = StepOutcome(progress, float(min(margins)), float(np.mean(margins)), float(max(tilts)),
                              fell, 0.0)  # fmt: skip
        if learn:
            reward, _ = step_reward(outcome, stride, learner.config.reward)
            tables[level].update(state, action, reward, action, terminal=fell,
                                 weight=relearn.experience_weight)  # fmt: skip
        state = action
        steps += 1
        return monitor.update(robot.sim_time - t_start, odometer, fell=fell) == "resumed"

    monitor.stranded = True  # the mission's monitor has fired: only "resumed" is awaited
    resumed, best = False, 0
    while not resumed and robot.sim_time - t_start < config.budget_s:
        values = np.stack([np.where(np.isfinite(c := cycle_rewards(t)), c, prior) for t in tables])
        values[:, ~valid_pair] = np.nan
        level, pair = _sample_pair(values.reshape(len(tables) * values.shape[1], -1),
                                   relearn.temperature, rng)  # fmt: skip
        level, first = divmod(level, values.shape[1])
        for k in range(relearn.bout_steps):
            step(first if k % 2 == 0 else pair, learn=k > 0, level=level)
        bouts += 1
        tables[level].plan(relearn.planning_sweeps)
        known = [cycle_rewards(t) for t in tables]
        best = int(np.argmax([np.nanmax(c) if np.isfinite(c).any() else -np.inf for c in known]))
        monitor.reset_history((robot.sim_time - t_start, odometer))
        for k in range(relearn.probe_steps):
            if step(tables[best].greedy(state, known_only=True), learn=k > 0, level=best):
                resumed = True
                break
        tables[best].plan(relearn.planning_sweeps)
    robot.resume_tripod(controller.foot_targets(1.0))
    return RelearnOutcome(resumed, robot.sim_time - t_start, bouts, steps, odometer,
                          float(clearances[best]), tables[best].greedy_cycle(state)[:2])  # fmt: skip

