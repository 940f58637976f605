"""Stuck monitor (synthetic progress and 60 s of real flat walking), faults, online re-learning."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from firebot.cli import main
from firebot.locomotion.gaits.generator import mask_to_pattern, pattern_to_mask
from firebot.locomotion.gaits.recovery import (
    RelearnConfig,
    StuckMonitor,
    StuckMonitorConfig,
    walk_and_recover,
)
from firebot.locomotion.gaits.terrain import (
    build_physics,
    kill_leg,
    parse_fault,
    pit_heights,
    restore_leg,
)
from firebot.locomotion.gaits.walker import MeasureConfig, Walker, measure_pattern_cycle
from firebot.locomotion.gaits.whole_body import STANDING_PATTERN, PatternQConfig, PatternQLearner

TRIPOD_A = mask_to_pattern(np.array([1, 0, 1, 0, 1, 0], bool))
TRIPOD_B = mask_to_pattern(np.array([0, 1, 0, 1, 0, 1], bool))


def _feed(monitor: StuckMonitor, times: np.ndarray, xs: np.ndarray) -> list[tuple[float, str]]:
    events = []
    for t, x in zip(times, xs, strict=True):
        event = monitor.update(t, x)
        if event:
            events.append((float(t), event))
    return events


def test_monitor_alarms_soon_after_progress_stops_and_resumes_with_hysteresis():
    """Walking at the expected speed: quiet; stopped at 10 s: alarm within one window; resumed."""
    t = np.arange(0.0, 30.0, 0.3)
    speed = np.where(t < 10.0, 0.2, np.where(t < 20.0, 0.0, 0.2))
    x = np.concatenate([[0.0], np.cumsum(speed[:-1] * 0.3)])
    monitor = StuckMonitor(0.2, StuckMonitorConfig())
    events = _feed(monitor, t, x)
    assert [e for _, e in events] == ["alarm", "resumed"]
    alarm_t, resume_t = events[0][0], events[1][0]
    assert 10.0 < alarm_t <= 10.0 + monitor.config.window_s
    assert 20.0 < resume_t <= 20.0 + monitor.config.resume_window_s + 0.3


def test_monitor_ignores_speed_ripple_and_validates_config():
    """A speed oscillating ±40 % around the expected value never alarms; bad configs fail."""
    t = np.arange(0.0, 60.0, 0.01)
    x = 0.2 * t + 0.4 * 0.2 / (2 * np.pi / 0.6) * np.sin(2 * np.pi * t / 0.6)
    assert _feed(StuckMonitor(0.2), t, x) == []
    with pytest.raises(ValueError, match="hysteresis"):
        StuckMonitorConfig(alarm_fraction=0.8, resume_fraction=0.6)
    with pytest.raises(ValueError, match="expected speed"):
        StuckMonitor(0.0)


@pytest.mark.slow
def test_no_false_alarm_over_60_s_of_flat_walking():
    """60 s of simulated tripod walking on flat ground: the monitor never fires."""
    walker = Walker()
    walker.reset()
    monitor = StuckMonitor(walker.params.stride_m / walker.params.swing_time_s)
    odometer, events = 0.0, []
    for k in range(int(60.0 / walker.params.swing_time_s)):
        outcome = walker.pattern_step(pattern_to_mask(TRIPOD_A if k % 2 == 0 else TRIPOD_B))
        odometer += outcome.progress_m
        event = monitor.update(walker.physics.sim_time, odometer, fell=outcome.fell)
        if event:
            events.append(event)
    assert walker.physics.sim_time >= 60.0
    assert events == []
    assert odometer > 10.0  # it really walked (about 0.2 m/s)


def test_parse_fault_and_errors():
    """Fault strings parse; unknown faults and bad legs are named in the error."""
    assert parse_fault("dead-leg:R2").leg == "R2"
    assert parse_fault("pit").is_terrain
    with pytest.raises(ValueError, match="unknown fault 'lava'"):
        parse_fault("lava")
    with pytest.raises(ValueError, match="dead-leg fault needs a leg"):
        parse_fault("dead-leg:R9")
    with pytest.raises(ValueError, match="takes no argument"):
        parse_fault("pit:deep")


def test_dead_leg_produces_no_torque_and_can_be_restored():
    """After kill_leg the leg's three servos give zero torque; restore_leg brings them back."""
    physics = build_physics(None)
    saved = kill_leg(physics.model, "R2")
    targets = physics.standing.copy()
    targets[12:15] += 0.5  # R2's joints asked to move
    physics.step(targets, n_substeps=20)
    np.testing.assert_allclose(physics.joint_torques()[12:15], 0.0)
    assert np.abs(physics.joint_torques()[:12]).max() > 0.01
    restore_leg(physics.model, "R2", saved)
    physics.step(targets, n_substeps=5)
    assert np.abs(physics.joint_torques()[12:15]).max() > 0.01


def test_terrain_faults_build():
    """Obstacle, icy ramp and pit compile; the ramp's friction wins at contact; the pit is low."""
    obstacle = build_physics(parse_fault("obstacle"))
    assert mujoco.mj_name2id(obstacle.model, mujoco.mjtObj.mjOBJ_GEOM, "obstacle") >= 0
    ramp = build_physics(parse_fault("slippery"))
    gid = mujoco.mj_name2id(ramp.model, mujoco.mjtObj.mjOBJ_GEOM, "slippery_patch")
    assert ramp.model.geom_priority[gid] > 0 and ramp.model.geom_friction[gid, 0] < 0.1
    pit = build_physics(parse_fault("pit"))
    heights = pit_heights(parse_fault("pit"))
    assert heights.min() == 0.0 and heights.max() == 1.0
    np.testing.assert_allclose(pit.model.hfield_data, heights.ravel())


def _planted_intact_learner(walker: Walker, rng: np.random.Generator) -> PatternQLearner:
    """Intact experience of the tripod and of every other 3/3 split, walked in rhythm."""
    learner = PatternQLearner(PatternQConfig(), rng)
    from firebot.locomotion.gaits.whole_body import step_reward

    splits = [p for p in range(64) if bin(p).count("1") == 3 and p < 63 - p]
    for first in splits:
        walker.reset()
        state = STANDING_PATTERN
        for k in range(4):
            action = first if k % 2 == 0 else 63 - first
            outcome = walker.pattern_step(pattern_to_mask(action))
            reward, _ = step_reward(outcome, walker.params.stride_m, learner.config.reward)
            learner.update(state, action, reward, action, terminal=outcome.fell)
            state = action
    learner.plan(50)
    return learner


@pytest.mark.slow
def test_dead_leg_relearning_beats_the_unchanged_gait():
    """With R2 dead, online re-learning from intact experience detects the fault and ends
    at least 1.5x faster than the unchanged gait (reduced budget)."""
    rng = np.random.default_rng(0)
    walker = Walker()
    learner = _planted_intact_learner(walker, rng)
    cycle = learner.greedy_cycle()
    assert set(cycle) == {TRIPOD_A, TRIPOD_B}
    measure = MeasureConfig(duration_s=3.0)
    intact = measure_pattern_cycle(walker, cycle, measure)[0]["forward_speed_m_s"]
    kill_leg(walker.physics.model, "R2")
    unchanged = measure_pattern_cycle(walker, cycle, measure)[0]["forward_speed_m_s"]
    monitor = StuckMonitor(intact)
    log = walk_and_recover(
        walker,
        learner,
        monitor,
        STANDING_PATTERN,
        None,
        fault_after_s=0.0,
        config=RelearnConfig(budget_s=120.0),
        rng=rng,
    )
    assert log.detect_time_s is not None and log.detect_time_s < 5.0
    relearned = measure_pattern_cycle(
        walker,
        learner.greedy_cycle(log.final_state),
        measure,
        step_height_m=log.final_step_height_m,
    )[0]
    assert relearned["forward_speed_m_s"] >= 1.5 * unchanged


@pytest.mark.slow
def test_cli_recover_writes_results(tmp_path):
    """`gait recover` with a tiny budget writes results.json with the required keys."""
    out = tmp_path / "rec"
    rc = main(
        [
            "gait",
            "recover",
            "--fault",
            "dead-leg:R2",
            "--seed",
            "0",
            "--out",
            str(out),
            "--episodes",
            "2",
            "--budget-s",
            "6",
            "--measure-s",
            "1.2",
        ]
    )
    assert rc == 0
    results = json.loads((out / "results.json").read_text())
    for key in (
        "detect_time_s",
        "recover_time_s",
        "speed_intact_m_s",
        "speed_fault_no_relearn_m_s",
        "speed_relearned_m_s",
    ):
        assert key in results
    assert (out / "gait_diagram.png").is_file() and (out / "recovery.png").is_file()
    assert main(["gait", "recover", "--fault", "lava", "--out", str(tmp_path / "x")]) == 2
