"""The tabular Q-learning core on small pure-Python chain MDPs (known answers, no physics)."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

from firebot.locomotion.paper.qlearning import (
    QLearner,
    QLearningConfig,
    argmax_random,
    epsilon_at,
    greedy_cycle,
    load_checkpoint,
    q_update,
    rising_alpha,
    save_checkpoint,
    sweep_actions,
    td_error,
    train,
)

N_STATES = 13
START = 6  # the joint's 0 deg


def chain_successor(n: int = N_STATES) -> np.ndarray:
    """Action 0 moves up one state, action 1 down one; a limit maps to itself."""
    states = np.arange(n)
    return np.stack([np.minimum(states + 1, n - 1), np.maximum(states - 1, 0)], axis=1)


class ChainEnv(gym.Env):
    """A deterministic chain MDP with a reward table ``rewards[s, a]`` and a fixed horizon."""

    def __init__(self, rewards: np.ndarray, horizon: int = 30, start: int = START) -> None:
        self.rewards = np.asarray(rewards, dtype=float)
        self.successor = chain_successor(self.rewards.shape[0])
        self.observation_space = gym.spaces.Discrete(self.rewards.shape[0])
        self.action_space = gym.spaces.Discrete(2)
        self.horizon, self.start = horizon, start

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state, self.t = self.start, 0
        return self.state, {}

    def step(self, action):
        reward = self.rewards[self.state, action]
        self.state = int(self.successor[self.state, action])
        self.t += 1
        return self.state, reward, False, self.t >= self.horizon, {"x_displacement": reward}


def trap_rewards() -> np.ndarray:
    """+1 for each step up from the start (a myopic lure towards the top limit, where every
    action costs -1) and +3 for every step inside the pair {4, 5}, reached from the start by a
    step worth 0: only a far-sighted agent gives up the lure for the cycle (cf. the joint env)."""
    rewards = np.zeros((N_STATES, 2))
    rewards[START : N_STATES - 1, 0] = 1.0
    rewards[N_STATES - 1, :] = -1.0
    rewards[4, 0] = 3.0  # 4 -> 5
    rewards[5, 1] = 3.0  # 5 -> 4
    return rewards


def value_iteration(rewards: np.ndarray, gamma: float, iters: int = 2000) -> np.ndarray:
    successor = chain_successor(rewards.shape[0])
    q = np.zeros_like(rewards)
    for _ in range(iters):
        q = rewards + gamma * q[successor].max(axis=2)
    return q


def test_q_update_is_the_standard_form():
    """Eq. 1 in its standard form: (1 - a) Q + a (r + g max Q'), and the TD error r + g max Q' - Q."""
    assert q_update(2.0, 20.0, 10.0, alpha=0.5, gamma=0.9) == pytest.approx(0.5 * 2 + 0.5 * 29)
    assert td_error(2.0, 20.0, 10.0, gamma=0.9) == pytest.approx(27.0)
    # the same update written as Q + a * delta
    assert q_update(2.0, 20.0, 10.0, 0.3, 0.9) == pytest.approx(
        2.0 + 0.3 * td_error(2.0, 20.0, 10.0, 0.9)
    )


def test_learner_update_agrees_with_pure_function():
    """QLearner.update applies exactly q_update to the visited entry and nothing else."""
    learner = QLearner(chain_successor(), QLearningConfig(alpha_schedule="constant", alpha=0.4))
    learner.q[:] = np.arange(26).reshape(13, 2)
    before = learner.q.copy()
    delta = learner.update(3, 1, 20.0, 2)
    expected = q_update(before[3, 1], 20.0, before[2].max(), 0.4, 0.9)
    assert learner.q[3, 1] == pytest.approx(expected)
    assert delta == pytest.approx(td_error(before[3, 1], 20.0, before[2].max(), 0.9))
    mask = np.ones_like(before, dtype=bool)
    mask[3, 1] = False
    np.testing.assert_array_equal(learner.q[mask], before[mask])


def test_terminal_transition_does_not_bootstrap():
    """A terminated transition's target is the reward alone."""
    learner = QLearner(chain_successor(), QLearningConfig(alpha_schedule="constant", alpha=1.0))
    learner.q[4] = 100.0
    learner.update(3, 0, -5.0, 4, terminated=True)
    assert learner.q[3, 0] == pytest.approx(-5.0)


def test_argmax_random_breaks_ties_uniformly_and_reproducibly():
    """Ties go to each maximal index about equally often; the same seed gives the same picks."""
    values = np.array([1.0, 3.0, 3.0, 0.0, 3.0])
    picks = [argmax_random(values, np.random.default_rng(7)) for _ in range(1)]
    rng = np.random.default_rng(0)
    counts = np.bincount([argmax_random(values, rng) for _ in range(3000)], minlength=5)
    assert counts[0] == counts[3] == 0
    assert np.all(np.abs(counts[[1, 2, 4]] / 3000 - 1 / 3) < 0.04)
    assert picks == [argmax_random(values, np.random.default_rng(7))]
    assert argmax_random(values, None) == 1


def test_sweep_visits_0_to_plus120_to_minus120_to_0():
    """The scheduled sweep from 0 deg climbs to +120, descends to -120 and returns: 24 steps."""
    successor = chain_successor()
    actions = sweep_actions(successor, START)
    states = [START]
    for a in actions:
        states.append(int(successor[states[-1], a]))
    assert len(actions) == 24
    assert states[:7] == list(range(6, 13))
    assert states[6:19] == list(range(12, -1, -1))
    assert states[18:] == list(range(0, 7))


class TerminatingChainEnv(ChainEnv):
    """A chain whose top state is terminal (reward −1 to enter it)."""

    def step(self, action):
        obs, reward, _, truncated, info = super().step(action)
        return obs, reward, obs == N_STATES - 1, truncated, info


def test_sweep_runs_to_its_end_through_a_termination():
    """The sweep episode covers all 24 scheduled steps even when the env terminates on the way,
    and the terminal transition is learned without bootstrapping."""
    learner = QLearner(chain_successor(), QLearningConfig(episodes=0, alpha_schedule="constant"))
    history = train(TerminatingChainEnv(trap_rewards()), learner, seed=0, start_state=START)
    assert [h.steps for h in history] == [24]
    assert np.all(learner.visits[:12, 0] == 1) and np.all(learner.visits[1:, 1] == 1)
    # entering the terminal state: target = reward only (= +1), not +1 + gamma * max Q(12, .)
    assert learner.q[11, 0] == pytest.approx(0.8 * 1.0)


def test_greedy_cycle_finds_the_repeating_part():
    """From 6, a policy going down until 2 then bouncing 2<->1 cycles through [2, 1]."""
    successor = chain_successor()
    policy = np.ones(13, dtype=int)
    policy[1] = 0
    assert greedy_cycle(policy, successor, START) == [2, 1]
    assert greedy_cycle(np.zeros(13, dtype=int), successor, START) == [12]


def test_epsilon_anneals_from_random_to_greedy():
    """Epsilon starts at epsilon_start, falls linearly and stays at epsilon_end after the decay."""
    config = QLearningConfig(episodes=10, epsilon_start=1.0, epsilon_end=0.1, epsilon_decay=0.5)
    values = [epsilon_at(k, config) for k in range(10)]
    assert values[0] == 1.0 and values[5:] == [0.1] * 5
    assert all(a > b for a, b in zip(values[:5], values[1:6], strict=True))


def test_rising_alpha_grows_as_td_errors_shrink():
    """The rising schedule is near alpha_min for large TD errors and reaches alpha at zero; constant stays."""
    config = QLearningConfig(alpha=0.6, alpha_min=0.1, td_scale=20.0)
    alphas = [rising_alpha(td, config) for td in (200.0, 40.0, 10.0, 0.0)]
    assert alphas == sorted(alphas)
    assert alphas[0] == pytest.approx(0.1, abs=1e-3) and alphas[-1] == pytest.approx(0.6)
    constant = dataclasses.replace(config, alpha_schedule="constant")
    assert rising_alpha(200.0, constant) == rising_alpha(0.0, constant) == 0.6


def test_lookahead_scores_the_successor_value():
    """With look-ahead, an action's score is its reward model + gamma * max Q of where it leads."""
    learner = QLearner(chain_successor(), QLearningConfig(gamma=0.5))
    learner.q[7] = [4.0, 10.0]
    learner.q[5] = [2.0, 1.0]
    learner.update(6, 0, 3.0, 7)
    learner.q[6] = 0.0  # the look-ahead does not read Q(6, .)
    np.testing.assert_allclose(learner.action_scores(6), [3.0 + 0.5 * 10.0, 0.0 + 0.5 * 2.0])
    plain = QLearner(chain_successor(), QLearningConfig(lookahead=False))
    plain.q[6] = [1.0, 2.0]
    np.testing.assert_array_equal(plain.action_scores(6), [1.0, 2.0])


@pytest.mark.parametrize("lookahead", [False, True])
def test_converges_to_value_iteration(lookahead):
    """On a chain MDP with a constant alpha, the learned Q matches value iteration's Q*."""
    rewards = np.random.default_rng(3).uniform(-1, 1, size=(N_STATES, 2))
    config = QLearningConfig(
        gamma=0.8,
        alpha=0.5,
        alpha_schedule="constant",
        epsilon_start=0.5,
        epsilon_end=0.5,
        episodes=400,
        lookahead=lookahead,
    )
    learner = QLearner(chain_successor(), config)
    train(ChainEnv(rewards), learner, seed=0, start_state=START)
    np.testing.assert_allclose(learner.q, value_iteration(rewards, 0.8), atol=1e-3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_high_gamma_finds_the_far_cycle_low_gamma_takes_the_lure(seed):
    """The paper's two findings in miniature: gamma 0.9 settles into the +3 cycle {4, 5};
    gamma 0.1 climbs for the immediate +1 and ends stuck at the top limit."""
    results = {}
    for gamma in (0.9, 0.1):
        learner = QLearner(chain_successor(), QLearningConfig(gamma=gamma, episodes=40))
        train(ChainEnv(trap_rewards(), horizon=40), learner, seed=seed, start_state=START)
        results[gamma] = sorted(greedy_cycle(learner.greedy_policy(), learner.successor, START))
    assert results[0.9] == [4, 5]
    assert max(results[0.1]) >= 11


def test_same_seed_same_q_table():
    """Two runs with the same seed give identical Q-tables; another seed differs."""

    def run(seed):
        learner = QLearner(chain_successor(), QLearningConfig(episodes=20, epsilon_end=0.3))
        train(ChainEnv(trap_rewards()), learner, seed=seed, start_state=START)
        return learner.q

    np.testing.assert_array_equal(run(4), run(4))
    assert not np.array_equal(run(4), run(5))


def test_resume_equals_uninterrupted_run(tmp_path):
    """Checkpoint after every episode, stop half way, resume: the same Q-table and history."""
    config = QLearningConfig(episodes=12, epsilon_end=0.3)
    env = ChainEnv(trap_rewards())
    full = QLearner(chain_successor(), config)
    full_history = train(env, full, seed=9, start_state=START)

    path = tmp_path / "q_table.npz"

    def checkpoint_then_crash(learner, hist):
        save_checkpoint(path, learner, hist, {"seed": 9})
        if learner.episodes_done == 6:
            raise KeyboardInterrupt  # the run is interrupted after the sweep + 5 episodes

    with pytest.raises(KeyboardInterrupt):
        train(
            env,
            QLearner(chain_successor(), config),
            seed=9,
            start_state=START,
            on_episode_end=checkpoint_then_crash,
        )
    assert path.is_file() and path.with_suffix(".json").is_file()
    checkpoint = load_checkpoint(path, chain_successor(), config, expected_meta={"seed": 9})
    assert checkpoint.learner.episodes_done == 6  # the sweep + 5
    resumed_history = train(
        env, checkpoint.learner, seed=9, start_state=START, history=checkpoint.history
    )
    np.testing.assert_array_equal(checkpoint.learner.q, full.q)
    assert [h.total_reward for h in resumed_history] == [h.total_reward for h in full_history]


def test_corrupt_or_mismatched_checkpoint_is_a_clear_error(tmp_path):
    """Garbage bytes, a missing sidecar, a wrong shape, another config or seed: each named."""
    config = QLearningConfig(episodes=1)
    learner = QLearner(chain_successor(), config)
    path = tmp_path / "q.npz"
    save_checkpoint(path, learner, [], {"seed": 1})

    with pytest.raises(ValueError, match="different config.*gamma"):
        load_checkpoint(path, chain_successor(), dataclasses.replace(config, gamma=0.5))
    with pytest.raises(ValueError, match="seed=1"):
        load_checkpoint(path, chain_successor(), config, expected_meta={"seed": 2})
    with pytest.raises(ValueError, match=r"shape \(13, 2\).*\(7, 2\)"):
        load_checkpoint(path, chain_successor(7), config)

    path.write_bytes(b"this is not a zip file")
    with pytest.raises(ValueError, match="corrupt"):
        load_checkpoint(path, chain_successor(), config)
    path.with_suffix(".json").write_text("{not json")
    with pytest.raises(ValueError, match="sidecar .* corrupt"):
        load_checkpoint(path, chain_successor(), config)
    path.with_suffix(".json").unlink()
    with pytest.raises(ValueError, match="no sidecar"):
        load_checkpoint(path, chain_successor(), config)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_checkpoint(tmp_path / "missing.npz", chain_successor(), config)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("gamma", 1.5, r"gamma must be in \[0, 1\]"),
        ("gamma", -0.1, r"gamma must be in \[0, 1\]"),
        ("episodes", -1, "episodes must be a non-negative"),
        ("epsilon_end", 2.0, "epsilon_end"),
        ("alpha_schedule", "falling", "alpha_schedule"),
        ("alpha_min", 0.9, "alpha_min"),
    ],
)
def test_bad_config_is_a_clear_error(field, value, message):
    """Out-of-range settings fail when the config is built, naming the field."""
    with pytest.raises(ValueError, match=message):
        QLearningConfig(**{field: value})
