"""Stranded detection and immediate online re-learning of the support-pattern policy.

:class:`StuckMonitor` is pure logic on (time, forward position) samples: it raises an alarm when
the torso's progress over a sliding window of a few gait cycles falls below a fraction of the
speed the gait is expected to make (or the robot falls), and reports progress as resumed when a
longer window again reaches a (higher) fraction of it. Two thresholds and two windows give
hysteresis, so normal step-to-step speed ripple never trips it.

:func:`walk_and_recover` walks the learned greedy gait online; when the monitor fires it keeps
walking while it re-learns: the Q-table's stored experience is set aside (it still ranks which
two-step cycles to re-try first), the fault's experience is weighted in 3x, whole cycles are
explored in rhythm at the gait's own swing clearance or a higher one (one Q-table per clearance,
since a higher step clears an obstacle or a pit's rim), and value sweeps run after every bout.
Each bout is followed by a greedy probe; the monitor's "resumed" on a probe ends re-learning.
"""

from __future__ import annotations

import copy
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from firebot.locomotion.gaits.generator import pattern_to_mask
from firebot.locomotion.gaits.walker import Walker
from firebot.locomotion.gaits.whole_body import PatternQLearner, step_reward


@dataclass(frozen=True)
class StuckMonitorConfig:
    """When the robot counts as stranded, and when as walking again."""

    window_s: float = 1.8
    """Sliding window for the alarm, s (three tripod cycles at the default swing time)."""
    alarm_fraction: float = 0.5
    """Alarm when the windowed speed is below this fraction of the expected speed."""
    resume_window_s: float = 3.6
    """Window over which resumed progress is judged, s."""
    resume_fraction: float = 0.75
    """Progress resumes when the windowed speed reaches this fraction of the expected speed
    (above the acceptance's 60 % so that a barely-better gait does not end re-learning)."""

    def __post_init__(self) -> None:
        if not 0 < self.window_s <= self.resume_window_s:
            raise ValueError(
                f"need 0 < window_s <= resume_window_s, got {self.window_s}, {self.resume_window_s}"
            )
        if not 0 < self.alarm_fraction < self.resume_fraction:
            raise ValueError(
                "need 0 < alarm_fraction < resume_fraction (hysteresis), got "
                f"{self.alarm_fraction}, {self.resume_fraction}"
            )


class StuckMonitor:
    """Watches forward progress; ``update`` returns ``"alarm"``, ``"resumed"`` or ``None``."""

    def __init__(self, expected_speed_m_s: float, config: StuckMonitorConfig | None = None):
        if not expected_speed_m_s > 0:
            raise ValueError(f"expected speed must be > 0 m/s, got {expected_speed_m_s}")
        self.expected = float(expected_speed_m_s)
        self.config = config if config is not None else StuckMonitorConfig()
        self.history: deque[tuple[float, float]] = deque()
        self.stranded = False
        self.alarm_time: float | None = None
        self.resume_time: float | None = None

    def reset_history(self, anchor: tuple[float, float] | None = None) -> None:
        """Forget the samples (e.g. after the robot is put back on its feet elsewhere), keeping
        ``anchor`` (time s, position m) as the first sample of the new history."""
        self.history.clear()
        if anchor is not None:
            self.history.append((float(anchor[0]), float(anchor[1])))

    def windowed_speed(self, window_s: float) -> float | None:
        """Mean forward speed over (at least) the last ``window_s`` seconds, or None before that
        much history exists."""
        if not self.history:
            return None
        t_now, x_now = self.history[-1]
        start = None
        for t, x in self.history:  # oldest first: keep the newest sample still window_s old
            if t_now - t >= window_s - 1e-6:
                start = (t, x)
            else:
                break
        if start is None:
            return None
        return (x_now - start[1]) / (t_now - start[0])

    def update(self, t: float, x: float, fell: bool = False) -> str | None:
        """Add a sample (time s, forward position m); returns an event when the state changes."""
        self.history.append((float(t), float(x)))
        keep = max(self.config.window_s, self.config.resume_window_s) + 1.0
        while self.history and self.history[-1][0] - self.history[0][0] > keep:
            self.history.popleft()
        if not self.stranded:
            speed = self.windowed_speed(self.config.window_s)
            if fell or (speed is not None and speed < self.config.alarm_fraction * self.expected):
                self.stranded = True
                self.alarm_time = float(t)
                return "alarm"
            return None
        speed = self.windowed_speed(self.config.resume_window_s)
        if speed is not None and speed >= self.config.resume_fraction * self.expected:
            self.stranded = False
            self.resume_time = float(t)
            return "resumed"
        return None


@dataclass(frozen=True)
class RelearnConfig:
    """Online re-learning after the monitor fires."""

    temperature: float = 0.1
    """Boltzmann temperature of the choice of the 2-cycle (s, a) explored in a bout."""
    experience_weight: float = 3.0
    """Weight of the fault's experience in the update (and in the value sweeps)."""
    forget_decay: float = 0.0
    """Stored experience is multiplied by this at the alarm (0: only the fault's experience
    counts; the intact experience still ranks which cycles to try first)."""
    bout_steps: int = 8
    """Exploring pattern steps per bout (a 2-cycle held for bout_steps / 2 repetitions), each
    bout followed by value sweeps and a greedy probe."""
    probe_steps: int = 12
    """Greedy pattern steps per probe (long enough for the monitor's resume window)."""
    planning_sweeps: int = 30
    extra_clearances_m: tuple[float, ...] = (0.07,)
    """Swing clearances besides the gait's own that the re-learner may try, m (a higher step
    clears an obstacle or a pit's rim; each gets its own Q-table)."""
    budget_s: float = 600.0
    """Simulated time allowed for re-learning, s (the acceptance's 10 minutes)."""


@dataclass
class RecoveryLog:
    time_s: list[float] = field(default_factory=list)
    x_m: list[float] = field(default_factory=list)
    """Odometer: forward progress along the robot's heading since the start, m."""
    phase: list[str] = field(default_factory=list)
    """Per pattern step: 'intact', 'fault', 'explore', 'probe', 'after'."""
    stance: list[np.ndarray] = field(default_factory=list)
    fault_time_s: float | None = None
    detect_time_s: float | None = None
    resume_time_s: float | None = None
    falls: int = 0
    false_alarms: int = 0
    """Alarms raised while walking intact, before a dead-leg fault (should stay 0)."""
    final_step_height_m: float | None = None
    """Swing clearance of the re-learned gait, m (None when re-learning never started)."""
    final_state: int = 0
    """The support pattern the robot was in when the walk ended (start of the greedy cycle)."""


def cycle_rewards(learner: PatternQLearner) -> np.ndarray:
    """(64, 64) mean reward of each 2-cycle s → a → s, (R(s, a) + R(a, s)) / 2, NaN if untried."""
    reward = learner.mean_reward()
    cycle = 0.5 * (reward + reward.T)
    np.fill_diagonal(cycle, np.nan)
    return cycle


def _sample_pair(
    values: np.ndarray, temperature: float, rng: np.random.Generator
) -> tuple[int, int]:
    """A 2-cycle (s, a) drawn with probability proportional to exp(value / temperature)."""
    valid = np.isfinite(values)
    logits = np.where(valid, values / temperature, -np.inf)
    logits -= logits[valid].max()
    p = np.exp(logits).ravel()
    index = int(rng.choice(p.size, p=p / p.sum()))
    return divmod(index, values.shape[1])


def walk_and_recover(
    walker: Walker,
    learner: PatternQLearner,
    monitor: StuckMonitor,
    start_state: int,
    inject_fault,
    fault_after_s: float,
    config: RelearnConfig,
    rng: np.random.Generator,
    terrain_fault: bool = False,
) -> RecoveryLog:
    """Walk greedily, inject the fault after ``fault_after_s`` (``inject_fault()``; for terrain
    the robot simply walks into it), detect, re-learn online until progress resumes."""
    log = RecoveryLog()
    stride = walker.params.stride_m
    walker.reset()
    state = start_state
    t_origin = walker.physics.sim_time
    odometer = 0.0  # forward progress along the heading, summed over steps (survives resets)

    clearances = (walker.params.step_height_m, *config.extra_clearances_m)
    tables = [learner]  # one Q-table per swing clearance once re-learning starts

    def step(action: int, phase: str, learn: bool, weight: float, level: int = 0) -> bool:
        nonlocal state
        outcome = walker.pattern_step(pattern_to_mask(action), clearances[level])
        if learn:
            reward, _ = step_reward(outcome, stride, learner.config.reward)
            tables[level].update(
                state, action, reward, action, terminal=outcome.fell, weight=weight
            )
        t = walker.physics.sim_time - t_origin
        nonlocal odometer
        odometer += outcome.progress_m
        x = odometer
        log.time_s.append(t)
        log.x_m.append(x)
        log.phase.append(phase)
        log.stance.append(pattern_to_mask(action))
        event = monitor.update(t, x, fell=outcome.fell)
        state = action
        log.final_state = state
        if outcome.fell:
            log.falls += 1
            walker.reset()  # stand the robot back up (it is not asked to self-right)
            walker.controller.reset()
            monitor.reset_history((t, odometer))
            state = start_state
        if event == "alarm" and log.detect_time_s is None and log.fault_time_s is not None:
            log.detect_time_s = t
        if event == "resumed" and log.detect_time_s is not None:
            log.resume_time_s = t
            return True
        return False

    # Intact walking, then the fault.
    while walker.physics.sim_time - t_origin < fault_after_s:
        step(learner.greedy(state), "intact", learn=False, weight=1.0)
        if monitor.stranded and not terrain_fault:
            log.false_alarms += 1  # fired before any fault: reported, and the walk goes on
            monitor.stranded = False
    log.fault_time_s = walker.physics.sim_time - t_origin
    if inject_fault is not None:
        inject_fault()
    # Walk the unchanged gait until the monitor fires (or give up after the budget).
    while log.detect_time_s is None:
        if walker.physics.sim_time - t_origin - log.fault_time_s > config.budget_s:
            return log
        step(learner.greedy(state), "fault", learn=True, weight=1.0)
    # Re-learn online. The intact experience is the prior for which 2-cycles to try first,
    # for the gait's own swing clearance and for each extra one (same prior: untried).
    prior = cycle_rewards(learner)
    learner.forget(config.forget_decay)
    tables.extend(copy.deepcopy(learner) for _ in config.extra_clearances_m)
    valid_pair = learner.allowed[:, None] & learner.allowed[None, :]
    relearn_start = walker.physics.sim_time - t_origin
    resumed, best = False, 0
    while not resumed and walker.physics.sim_time - t_origin - relearn_start < config.budget_s:
        # Explore a whole 2-cycle (s, a) at one clearance, drawn by a Boltzmann distribution
        # over its mean reward (the fault's where tried, else the prior): what worked before
        # the fault is re-tried first, and a cycle held for a few repetitions is judged in its
        # own rhythm, not by one transitional step (whose update is skipped for that reason).
        values = np.stack(
            [np.where(np.isfinite(c := cycle_rewards(t)), c, prior) for t in tables]
        )  # (levels, 64, 64)
        values[:, ~valid_pair] = np.nan
        level, pair = _sample_pair(
            values.reshape(len(tables) * values.shape[1], -1), config.temperature, rng
        )
        level, first = divmod(level, values.shape[1])
        second = pair
        for k in range(config.bout_steps):
            action = first if k % 2 == 0 else second
            step(action, "explore", learn=k > 0, weight=config.experience_weight, level=level)
        tables[level].plan(config.planning_sweeps)
        # Judge the probe on greedy steps only, trusting only the fault's experience, at the
        # clearance whose best tried cycle is the most rewarding.
        known = [cycle_rewards(t) for t in tables]
        best = int(np.argmax([np.nanmax(c) if np.isfinite(c).any() else -np.inf for c in known]))
        monitor.reset_history((walker.physics.sim_time - t_origin, odometer))
        for k in range(config.probe_steps):
            action = tables[best].greedy(state, known_only=True)
            if step(action, "probe", learn=k > 0, weight=config.experience_weight, level=best):
                resumed = True
                break
        tables[best].plan(config.planning_sweeps)
    # The caller's learner becomes the chosen clearance's table.
    for key in ("q", "visits", "reward_sum", "terminal_count", "weight_sum", "known_only"):
        setattr(learner, key, copy.deepcopy(getattr(tables[best], key)))
    log.final_step_height_m = float(clearances[best])
    return log
