"""firebot/Hexapod-v0: Gymnasium conformance, determinism, reward terms, termination, registration."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import firebot  # noqa: F401  (registers the environments)
from firebot.sim.envs.hexapod import OBSERVATION_LAYOUT, OBSERVATION_SIZE, HexapodEnv
from firebot.sim.registration import HEXAPOD_ID, HEXAPOD_JOINT_ID


def _rollout(env: gym.Env, seed: int, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    observations, rewards = [obs], []
    for _ in range(n_steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards)


def test_check_env_without_warnings():
    """Gymnasium's env checker passes, with every warning treated as an error (render included)."""
    env = gym.make(HEXAPOD_ID)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


def test_registration():
    """Both environment ids are registered on import, Hexapod-v0 with a 1000-step limit."""
    assert gym.spec(HEXAPOD_ID).max_episode_steps == 1000
    assert (
        gym.spec(HEXAPOD_JOINT_ID).entry_point == "firebot.sim.envs.hexapod_joint:HexapodJointEnv"
    )
    env = gym.make(HEXAPOD_ID)
    assert env.observation_space.shape == (OBSERVATION_SIZE,)
    assert env.action_space.shape == (18,)
    env.close()


def test_same_seed_same_trajectory():
    """Two environments with the same seed produce identical trajectories; another seed differs."""
    first = _rollout(gym.make(HEXAPOD_ID), seed=7, n_steps=60)
    second = _rollout(gym.make(HEXAPOD_ID), seed=7, n_steps=60)
    other = _rollout(gym.make(HEXAPOD_ID), seed=8, n_steps=60)
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    assert not np.array_equal(first[0][0], other[0][0])


def test_reward_terms_sum_to_reward():
    """reward_forward + reward_healthy + reward_ctrl equals the reward at every step."""
    env = HexapodEnv()
    env.reset(seed=0)
    env.action_space.seed(0)
    for step in range(40):
        action = env.action_space.sample() if step % 2 else env.standing_action
        _, reward, terminated, _, info = env.step(action)
        assert reward == pytest.approx(
            info["reward_forward"] + info["reward_healthy"] + info["reward_ctrl"], abs=1e-12
        )
        assert info["reward_forward"] == pytest.approx(10.0 * info["x_velocity"])
        if terminated:
            env.reset(seed=step)


def test_reward_terms_have_the_right_signs():
    """Standing costs nothing, a deviating action costs ctrl_cost_weight·‖Δa‖², pushing forward earns reward."""
    env = HexapodEnv(reset_noise_scale=0.0)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(env.standing_action)
    assert info["reward_ctrl"] == 0.0
    assert info["reward_healthy"] == 0.5
    deviation = np.zeros(18, dtype=np.float32)
    deviation[1] = 0.2
    _, _, _, _, info = env.step(env.standing_action + deviation)
    assert info["reward_ctrl"] == pytest.approx(-0.5 * 0.2**2, rel=1e-5)
    env.reset(seed=0)
    env.physics.data.qvel[0] = 0.3  # shove the torso forward
    _, _, _, _, info = env.step(env.standing_action)
    assert info["x_velocity"] > 0.05 and info["reward_forward"] > 0.5


def test_terminates_when_flipped():
    """An upside-down torso ends the episode and earns no healthy reward."""
    env = HexapodEnv()
    env.reset(seed=0)
    env.physics.set_torso_pose(position=[0, 0, 0.15], quat=[0, 1, 0, 0])
    _, _, terminated, _, info = env.step(env.standing_action)
    assert terminated
    assert info["reward_healthy"] == 0.0
    tolerant = HexapodEnv(terminate_when_unhealthy=False)
    tolerant.reset(seed=0)
    tolerant.physics.set_torso_pose(position=[0, 0, 0.15], quat=[0, 1, 0, 0])
    _, _, terminated, _, _ = tolerant.step(tolerant.standing_action)
    assert not terminated


def test_terminates_when_fallen():
    """A torso below healthy_z_range ends the episode; the standing robot at 0.1 m does not."""
    env = HexapodEnv()
    env.reset(seed=0)
    _, _, terminated, _, _ = env.step(env.standing_action)
    assert not terminated
    folded = env.targets_to_action(np.tile([0.0, 1.8, 2.5], 6))  # knees up, feet tucked under
    for _ in range(100):
        _, _, terminated, _, info = env.step(folded)
        if terminated:
            break
    assert terminated and info["torso_height"] < 0.04  # dropped onto its belly


def test_observation_layout_matches_physics():
    """Each observation block holds the physics reading it is documented to hold."""
    env = HexapodEnv()
    obs, _ = env.reset(seed=1)
    obs, *_ = env.step(env.standing_action)
    physics = env.physics
    np.testing.assert_allclose(obs[OBSERVATION_LAYOUT["torso_height"]], [physics.torso_height()])
    np.testing.assert_allclose(obs[OBSERVATION_LAYOUT["torso_quat"]], physics.torso_quat())
    np.testing.assert_allclose(obs[OBSERVATION_LAYOUT["joint_angles"]], physics.joint_angles())
    np.testing.assert_allclose(
        obs[OBSERVATION_LAYOUT["joint_velocities"]], physics.joint_velocities()
    )
    np.testing.assert_allclose(obs[OBSERVATION_LAYOUT["torso_velocity"]], physics.torso_velocity())
    np.testing.assert_allclose(
        obs[OBSERVATION_LAYOUT["torso_angular_velocity"]], physics.torso_angular_velocity()
    )
    np.testing.assert_array_equal(obs[OBSERVATION_LAYOUT["foot_contacts"]], physics.foot_contacts())
    np.testing.assert_allclose(
        env.action_to_targets(env.standing_action), physics.standing, atol=1e-6
    )


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"frame_skip": 0}, "frame_skip must be >= 1"),
        ({"render_mode": "human"}, "render_mode must be one of"),
        ({"healthy_z_range": (0.3, 0.1)}, "low < high"),
        ({"reset_noise_scale": -0.1}, "reset_noise_scale must be >= 0"),
    ],
)
def test_bad_arguments_raise(kwargs, message):
    """Invalid constructor arguments raise a ValueError naming the argument."""
    with pytest.raises(ValueError, match=message):
        HexapodEnv(**kwargs)


def test_bad_action_shape_raises():
    """An action of the wrong shape is refused with the expected shape in the message."""
    env = HexapodEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(18,\)"):
        env.step(np.zeros(6, dtype=np.float32))


def test_rgb_array_render():
    """render_mode='rgb_array' returns a height × width × 3 uint8 frame."""
    env = HexapodEnv(render_mode="rgb_array", width=160, height=100)
    env.reset(seed=0)
    try:
        frame = env.render()
    except RuntimeError as error:
        pytest.skip(f"offscreen rendering (MUJOCO_GL=egl) unavailable here: {error}")
    assert frame.shape == (100, 160, 3) and frame.dtype == np.uint8
    env.close()
