"""Leg IK, the phase gait generator and presets, the pattern-step controller, the whole-body
Q-learner, and the ``firebot gait learn/reference`` commands (real MuJoCo model)."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from firebot.cli import main
from firebot.locomotion.gaits.generator import (
    PRESETS,
    GaitParams,
    PatternStepController,
    PhaseGaitGenerator,
    leg_phases,
    mask_to_pattern,
    pattern_label,
    pattern_to_mask,
    preset,
    stance_mask,
)
from firebot.locomotion.gaits.kinematics import (
    forward_kinematics,
    inverse_kinematics,
    neutral_foot_positions,
)
from firebot.locomotion.gaits.walker import MeasureConfig, Walker, measure_preset
from firebot.locomotion.gaits.whole_body import (
    PatternQConfig,
    PatternQLearner,
    learn_patterns,
)
from firebot.sim.model import FOOT_SITE_NAMES, GEOMETRY, JOINT_NAMES, load_model, standing_targets

TRIPOD_A = mask_to_pattern(np.array([1, 0, 1, 0, 1, 0], bool))  # L1, L3, R2
TRIPOD_B = mask_to_pattern(np.array([0, 1, 0, 1, 0, 1], bool))  # L2, R1, R3


def test_ik_matches_mujoco_foot_sites():
    """IK angles put MuJoCo's foot sites at random targets around the standing feet (< 1 µm)."""
    model = load_model()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    qadr = [model.jnt_qposadr[model.joint(n).id] for n in JOINT_NAMES]
    for _ in range(5):
        targets = neutral_foot_positions() + rng.uniform(-0.04, 0.04, (6, 3))
        data.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
        data.qpos[qadr] = inverse_kinematics(targets)
        mujoco.mj_kinematics(model, data)
        sites = np.array([data.site(n).xpos for n in FOOT_SITE_NAMES])
        np.testing.assert_allclose(sites, targets, atol=1e-6)


def test_ik_standing_pose_and_fk_roundtrip():
    """The neutral feet give the model's standing targets; FK(IK(p)) = p; fast FK = slow FK."""
    feet = neutral_foot_positions()
    np.testing.assert_allclose(inverse_kinematics(feet), standing_targets(), atol=1e-9)
    q = np.random.default_rng(1).uniform(-0.5, 0.5, 18) + standing_targets()
    fast = forward_kinematics(q)
    slow = np.array([GEOMETRY.foot_position(i, q[3 * i : 3 * i + 3]) for i in range(6)])
    np.testing.assert_allclose(fast, slow, atol=1e-12)


def test_ik_rejects_bad_targets():
    """Unreachable targets, wrong shapes and NaN give errors naming the problem."""
    feet = neutral_foot_positions()
    far = feet.copy()
    far[4, 1] -= 0.5
    with pytest.raises(ValueError, match="R2 is out of reach"):
        inverse_kinematics(far)
    with pytest.raises(ValueError, match=r"shape \(6, 3\)"):
        inverse_kinematics(feet[:5])
    bad = feet.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        inverse_kinematics(bad)


@pytest.mark.parametrize(
    ("name", "legs_down", "duty"),
    [("tripod", 3, 1 / 2), ("bipod", 2, 1 / 3), ("ripple", 4, 2 / 3), ("wave", 5, 5 / 6)],
)
def test_presets_keep_the_right_number_of_legs_down(name, legs_down, duty):
    """Sampled away from switching instants, each preset has a fixed count of stance legs."""
    params = GaitParams()
    g = preset(name)
    assert g.duty_factor == pytest.approx(duty)
    cycle = g.cycle_time(params)
    t = (np.arange(48) + 0.5) / 48 * cycle
    counts = stance_mask(leg_phases(t, g, params), g.duty_factor).sum(axis=1)
    assert set(counts.tolist()) == {legs_down}


def test_ideal_speed_ordering_and_unknown_gait():
    """At equal stride and swing time: bipod > tripod > ripple > wave; unknown names fail."""
    p = GaitParams()
    speeds = [preset(n).ideal_speed(p) for n in ("bipod", "tripod", "ripple", "wave")]
    assert speeds == sorted(speeds, reverse=True)
    assert preset("tripod").ideal_speed(p) == pytest.approx(p.stride_m / p.swing_time_s)
    with pytest.raises(ValueError, match="unknown gait 'gallop'"):
        preset("gallop")
    with pytest.raises(ValueError, match="swing_time_s"):
        GaitParams(swing_time_s=0.0)


def test_phase_generator_stance_moves_back_swing_lifts():
    """A stance foot moves back at constant speed on the ground; a swing foot lifts and returns."""
    params = GaitParams()
    feet = neutral_foot_positions()
    gen = PhaseGaitGenerator(PRESETS["tripod"], params, feet)
    t = np.linspace(0.0, 0.3, 31)[1:-1]  # first half cycle: L2, R1, R3 in stance (phase 0..1/2)
    x = np.array([gen.foot_targets(ti)[1, 0] for ti in t])
    z_swing = np.array([gen.foot_targets(ti)[0, 2] - feet[0, 2] for ti in t])
    np.testing.assert_allclose(np.diff(x), -params.stride_m / 30, atol=1e-12)
    assert np.all(z_swing > 0) and z_swing.max() == pytest.approx(params.step_height_m, rel=0.01)


def test_pattern_step_controller_reproduces_the_tripod_preset():
    """Alternating tripod patterns give exactly the tripod preset's foot paths."""
    params = GaitParams()
    feet = neutral_foot_positions()
    gen = PhaseGaitGenerator(PRESETS["tripod"], params, feet)
    psc = PatternStepController(params, feet)
    # Start where the preset is at t = 0: tripod B at the front (just landed), A at the rear.
    psc.reset(np.array([-0.5, 0.5, -0.5, 0.5, -0.5, 0.5]))
    for k in range(4):
        psc.begin_step(pattern_to_mask(TRIPOD_B if k % 2 == 0 else TRIPOD_A))
        for s in (0.25, 0.5, 1.0):
            t = (k + s) * params.swing_time_s
            np.testing.assert_allclose(psc.foot_targets(s), gen.foot_targets(t), atol=1e-12)
        psc.end_step()


def test_pattern_step_controller_stalls_on_a_retracted_stance_leg():
    """A leg kept in stance at the rear of its stroke allows no body advance."""
    psc = PatternStepController(GaitParams(), neutral_foot_positions())
    assert psc.begin_step(pattern_to_mask(TRIPOD_A)) == pytest.approx(0.5)
    psc.end_step()
    assert psc.begin_step(pattern_to_mask(TRIPOD_A)) == pytest.approx(0.0)
    assert pattern_label(TRIPOD_A) == "L1+L3+R2"
    with pytest.raises(ValueError, match="support pattern"):
        pattern_to_mask(64)


@pytest.mark.slow
def test_reference_gaits_walk_as_theory_says():
    """Simulated, equal stroke and swing time: tripod > ripple > wave; wave margin > 0 all cycle."""
    walker = Walker()
    measure = MeasureConfig(duration_s=3.6)
    m = {n: measure_preset(walker, preset(n), measure)[0] for n in ("tripod", "ripple", "wave")}
    assert m["tripod"]["forward_speed_m_s"] > m["ripple"]["forward_speed_m_s"]
    assert m["ripple"]["forward_speed_m_s"] > m["wave"]["forward_speed_m_s"] > 0.02
    assert m["wave"]["min_stability_margin_m"] > 0.0
    assert not any(v["fell"] for v in m.values())


@pytest.mark.slow
def test_turning_and_backwards():
    """A positive yaw rate turns the robot counter-clockwise; a negative stride walks backwards."""
    turn = measure_preset(
        Walker(params=GaitParams(yaw_rate_rad_s=0.4)),
        preset("tripod"),
        MeasureConfig(duration_s=2.4),
    )[0]
    back = measure_preset(
        Walker(params=GaitParams(stride_m=-0.06)), preset("tripod"), MeasureConfig(duration_s=2.4)
    )[0]
    assert turn["yaw_rate_rad_s"] > 0.2
    assert back["forward_speed_m_s"] < -0.1


def test_q_update_is_the_standard_rule():
    """One update is Q ← (1−α)Q + α(r + γ max Q(s′)), with α = 1/n on the first visit."""
    cfg = PatternQConfig(gamma=0.5, optimistic_q=2.0)
    learner = PatternQLearner(cfg, np.random.default_rng(0))
    learner.update(TRIPOD_A, TRIPOD_B, reward=1.0, next_state=TRIPOD_B, terminal=False)
    assert learner.q[TRIPOD_A, TRIPOD_B] == pytest.approx(1.0 + 0.5 * 2.0)
    learner.update(TRIPOD_A, TRIPOD_B, reward=0.0, next_state=TRIPOD_B, terminal=True)
    assert learner.q[TRIPOD_A, TRIPOD_B] == pytest.approx(0.5 * 2.0)  # α = 1/2
    with pytest.raises(ValueError, match="not in the action set"):
        learner.update(TRIPOD_A, 1, 0.0, 1, False)  # one leg down is not an allowed action


def test_planning_finds_the_best_two_cycle():
    """Value sweeps over a planted reward model make the greedy cycle the rewarded alternation."""
    learner = PatternQLearner(PatternQConfig(), np.random.default_rng(0))
    allowed = np.flatnonzero(learner.allowed)
    for s in allowed:
        for a in allowed:
            good = {s, a} == {TRIPOD_A, TRIPOD_B}
            learner.update(int(s), int(a), 1.0 if good else 0.1, int(a), terminal=False)
    learner.plan(100)
    assert set(learner.greedy_cycle()) == {TRIPOD_A, TRIPOD_B}


@pytest.mark.slow
def test_learning_is_deterministic_and_improves():
    """Same seed → identical Q-table; a short run already ends walking forward."""
    cfg = PatternQConfig(episodes=6, steps_per_episode=15)
    tables, progress = [], []
    for _ in range(2):
        learner, log = learn_patterns(Walker(), cfg, np.random.default_rng(3))
        tables.append(learner.q.copy())
        progress.append(log.episode_progress_m)
    np.testing.assert_array_equal(tables[0], tables[1])
    assert progress[0] == progress[1]
    assert max(progress[0]) > 0.05


@pytest.mark.slow
def test_cli_learn_and_reference(tmp_path):
    """`gait learn` (tiny budget) writes the results with every key; `gait reference` too."""
    out = tmp_path / "learn"
    rc = main(
        [
            "gait",
            "learn",
            "--seed",
            "0",
            "--out",
            str(out),
            "--episodes",
            "2",
            "--steps-per-episode",
            "6",
            "--measure-s",
            "0.9",
        ]
    )
    assert rc == 0
    results = json.loads((out / "results.json").read_text())
    keys = {
        "forward_speed_m_s",
        "min_stability_margin_m",
        "mean_stability_margin_m",
        "cost_of_transport",
        "max_tilt_deg",
        "fell",
    }
    assert keys <= set(results["learned"])
    assert set(results["references"]) == {"tripod", "bipod", "ripple", "wave"}
    assert all(keys <= set(m) for m in results["references"].values())
    for name in (
        "learning_curve.png",
        "gait_diagram.png",
        "comparison.csv",
        "q_table.npz",
        "config.json",
        "report.html",
        "speed_margin.png",
        "learned_gait.json",
    ):
        assert (out / name).is_file(), name
    ref = tmp_path / "ref"
    assert (
        main(["gait", "reference", "--gait", "ripple", "--out", str(ref), "--measure-s", "1.0"])
        == 0
    )
    assert json.loads((ref / "results.json").read_text())["forward_speed_m_s"] > 0


def test_cli_bad_input(tmp_path, capsys):
    """Unknown gait, negative seed, a file as output folder, gamma > 1 and a resume without a
    checkpoint give one-line errors (exit 2)."""
    assert main(["gait", "reference", "--gait", "gallop", "--out", str(tmp_path / "x")]) == 2
    assert "unknown gait 'gallop'" in capsys.readouterr().err
    assert main(["gait", "learn", "--seed", "-1", "--out", str(tmp_path / "y")]) == 2
    assert "--seed must be >= 0" in capsys.readouterr().err
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["gait", "learn", "--out", str(f), "--episodes", "1"]) == 2
    assert "is a file" in capsys.readouterr().err
    assert main(["gait", "learn", "--out", str(tmp_path / "z"), "--gamma", "2"]) == 2
    assert "gamma" in capsys.readouterr().err
    assert main(["gait", "learn", "--out", str(tmp_path / "w"), "--resume"]) == 2
    assert "no checkpoint" in capsys.readouterr().err


@pytest.mark.slow
def test_resume_from_checkpoint_equals_an_uninterrupted_run(tmp_path):
    """Learning 2 episodes, saving, and resuming to 4 gives the same Q-table as 4 in one go."""
    from firebot.locomotion.gaits.whole_body import load_checkpoint, save_checkpoint

    full = PatternQConfig(episodes=4, steps_per_episode=6)
    straight, _ = learn_patterns(Walker(), full, np.random.default_rng(5))
    half = PatternQConfig(episodes=2, steps_per_episode=6)
    path = tmp_path / "checkpoint.npz"
    learn_patterns(
        Walker(),
        half,
        np.random.default_rng(5),
        checkpoint=lambda _e, lrn, lg: save_checkpoint(path, lrn, lg),
    )
    learner, log = load_checkpoint(path, full)
    assert len(log.episode_return) == 2
    resumed, log = learn_patterns(Walker(), full, learner.rng, learner=learner, log=log)
    np.testing.assert_array_equal(resumed.q, straight.q)
    assert len(log.episode_return) == 4
    path.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="corrupt gait-learning checkpoint"):
        load_checkpoint(path, full)
