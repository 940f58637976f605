"""firebot/HexapodJoint-v0: API conformance, Table 2 reward terms, and what the physics does."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import firebot  # noqa: F401  (registers the envs)
from firebot.sim.envs.hexapod_joint import (
    START_INDEX,
    THETA_DEG,
    TRIPOD_A,
    TRIPOD_B,
    HexapodJointEnv,
    coupling_targets,
)
from firebot.sim.model import GEOMETRY, LEG_NAMES

REWARD_KEYS = (
    "reward_behind_start",
    "reward_forward",
    "reward_backward",
    "reward_unchanged",
    "reward_stall",
    "reward_velocity",
)


def walk_to(env: HexapodJointEnv, theta: int) -> None:
    """Step θ from its current value to ``theta`` one 20° step at a time."""
    while env.theta_deg != theta:
        env.step(0 if theta > env.theta_deg else 1)


def cycle_speed(env: HexapodJointEnv, low: int, steps: int = 10) -> float:
    """Torso speed (m/s) while alternating θ between ``low`` and ``low + 20`` after reaching it."""
    env.reset(seed=0)
    walk_to(env, low)
    x0 = env.physics.torso_position()[0]
    for _ in range(steps):
        env.step(0 if env.theta_deg == low else 1)
    return (env.physics.torso_position()[0] - x0) / (steps * env.step_duration_s)


@pytest.fixture(scope="module")
def env():
    environment = HexapodJointEnv(terminate_when_behind_start=False)
    yield environment
    environment.close()


def test_check_env_passes_with_warnings_as_errors():
    """Gymnasium's env checker finds nothing to complain about, for the class and the registered id."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(HexapodJointEnv(), skip_render_check=True)
        registered = gym.make("firebot/HexapodJoint-v0")
        check_env(registered.unwrapped, skip_render_check=True)
    assert registered.observation_space == gym.spaces.Discrete(13)
    assert registered.action_space == gym.spaces.Discrete(2)


def test_states_are_the_papers_13_angles_and_limits_hold(env):
    """θ runs −120…+120 in 20° steps; +20 at +120 leaves θ (and the torso) where they were."""
    assert list(THETA_DEG) == list(range(-120, 121, 20))
    obs, info = env.reset(seed=0)
    assert obs == START_INDEX and info["theta_deg"] == 0
    walk_to(env, 120)
    obs, _, _, _, info = env.step(0)
    assert obs == 12 and info["theta_deg"] == 120
    assert abs(info["x_displacement"]) < env.unchanged_threshold_m
    with pytest.raises(ValueError, match="action must be 0"):
        env.step(2)


@pytest.mark.parametrize("seed", [0, 1])
def test_reward_terms_are_in_info_and_sum_to_the_reward(seed):
    """Over random actions every step's reward equals the sum of its Table 2 terms + velocity bonus."""
    environment = HexapodJointEnv(terminate_when_behind_start=False)
    environment.reset(seed=seed)
    environment.action_space.seed(seed)
    seen = set()
    for _ in range(25):
        _, reward, _, _, info = environment.step(environment.action_space.sample())
        terms = [info[k] for k in REWARD_KEYS]
        assert reward == pytest.approx(sum(terms))
        categorical = [k for k in REWARD_KEYS[:4] if info[k] != 0.0]
        assert len(categorical) <= 1  # behind-start / forward / backward / unchanged exclude
        assert info["reward_velocity"] == pytest.approx(
            environment.velocity_bonus_weight * info["x_displacement"] / environment.step_duration_s
        )
        seen.update(categorical)
    assert seen  # some Table 2 case other than "unchanged" occurred


def test_table2_values_for_each_case():
    """Forward +20, backward −5, behind the start −100 (ends the episode), stall −10."""
    environment = HexapodJointEnv()
    environment.reset(seed=0)
    _, _, terminated, _, info = environment.step(0)  # 0 -> 20: tripod A strokes on the floor
    assert info["reward_forward"] == 20.0 and not terminated
    _, _, terminated, _, info = environment.step(1)  # 20 -> 0: A strokes forward on the floor
    assert info["reward_backward"] == -5.0 or info["reward_behind_start"] == -100.0
    walk_to(environment, 120)
    for _ in range(4):  # pressing against the limit: a period-1 cycle that does not advance
        _, _, _, _, info = environment.step(0)
    assert info["reward_stall"] == -10.0
    environment.reset(seed=0)
    walk_to(environment, -60)  # continuing steps: weight shifts only, the torso stays put
    _, reward, terminated, _, info = environment.step(0)  # -60 -> -40: the raised tripod strokes
    assert info["reward_behind_start"] == -100.0 and terminated
    assert reward == pytest.approx(-100.0 + info["reward_velocity"] + info["reward_stall"])


def test_same_seed_same_trajectory():
    """Two runs with the same seed and actions give identical observations, rewards and positions."""

    def run():
        environment = HexapodJointEnv(reset_noise_scale=0.01)
        environment.reset(seed=3)
        out = []
        for action in [0, 1, 1, 0, 1, 0, 1, 0]:
            obs, reward, _, _, info = environment.step(action)
            out.append((obs, reward, info["x_position"]))
        return out

    assert run() == run()


def test_coupling_lifts_the_tripod_that_is_not_carrying():
    """Above θc tripod A's feet are lower than B's, below θc the reverse; d flips the coxa stroke."""

    def foot_z(targets):
        return {
            name: GEOMETRY.foot_position(leg, targets[3 * leg : 3 * leg + 3])[2]
            for leg, name in enumerate(LEG_NAMES)
        }

    high, low = foot_z(coupling_targets(0.0, 1)), foot_z(coupling_targets(-60.0, 1))
    assert max(high[n] for n in TRIPOD_A) < min(high[n] for n in TRIPOD_B) - 0.02
    assert max(low[n] for n in TRIPOD_B) < min(low[n] for n in TRIPOD_A) - 0.02
    up, down = coupling_targets(0.0, 1), coupling_targets(0.0, -1)
    np.testing.assert_allclose(up[0::3], -down[0::3])
    assert up[0] < 0 < up[9]  # L1 (tripod A) back, R1 (tripod B) forward after a rise


def test_only_the_cycle_straddling_the_weight_transfer_walks(env):
    """Physics: −40/−20 (straddling θc = −30) walks forward; 40/60 and −100/−80 do not advance."""
    walking = cycle_speed(env, -40)
    assert walking > 0.1
    for low in (40, -100):
        assert abs(cycle_speed(env, low)) < 0.25 * walking


def test_moving_the_weight_transfer_moves_the_walking_cycle():
    """With θc = +30 the walking cycle is 20/40 and −40/−20 no longer walks."""
    environment = HexapodJointEnv(weight_transfer_deg=30.0, terminate_when_behind_start=False)
    moved = cycle_speed(environment, 20)
    assert moved > 0.1
    assert abs(cycle_speed(environment, -40)) < 0.25 * moved


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"step_duration_s": 0.0}, "step_duration_s"),
        ({"lift_lead_s": 0.5}, "lift_lead_s"),
        ({"stroke_deg": 90.0}, "stroke_deg"),
        ({"initial_direction": 0}, "initial_direction"),
        ({"render_mode": "human"}, "render_mode"),
    ],
)
def test_bad_arguments_are_clear_errors(kwargs, message):
    """Out-of-range keyword arguments fail at construction, naming the argument."""
    with pytest.raises(ValueError, match=message):
        HexapodJointEnv(**kwargs)


def test_rgb_array_render_shows_the_robot():
    """render_mode='rgb_array' returns a non-blank (H, W, 3) uint8 frame from the side camera."""
    environment = HexapodJointEnv(render_mode="rgb_array")
    environment.reset(seed=0)
    frame = environment.render()
    environment.close()
    assert frame.shape == (360, 480, 3) and frame.dtype == np.uint8
    assert frame.std() > 5.0
