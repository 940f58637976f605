"""The paper's tabular Q-learning, readable top to bottom.

The update (the paper's Eq. 1, which is printed garbled; this is the standard form it denotes)::

    Q(s, a) <- (1 - alpha) Q(s, a) + alpha (r + gamma max_a' Q(s', a'))

and, around it, the paper's four ingredients:

* **epsilon-greedy** action choice with *random* tie-breaking (through the caller's ``rng``);
  epsilon starts at 1 (the paper's random actions after the sweep) and anneals linearly,
* the **scheduled sweep** 0 -> +120 -> -120 -> 0 that visits every state in both directions
  and so seeds the whole Q-table before any random action is taken (:func:`sweep_actions`),
* a **learning rate that rises as learning settles**: after each episode
  ``alpha = alpha_min + (alpha - alpha_min) * exp(-mean|delta| / td_scale)``, where
  ``mean|delta|`` is that episode's mean absolute TD error. Early on, TD errors are large and
  the agent learns cautiously; as the Q-table stops changing, alpha climbs towards its ceiling
  (``alpha_schedule="constant"`` keeps alpha fixed instead),
* the **one-step look-ahead**: the joint's next angle is known before acting (theta +- 20 deg,
  clipped at the limits), so the agent scores each action by what it leads to,
  ``R(s, a) + gamma max_a' Q(s'(s, a), a')``, with ``R`` an exponential moving average (at the
  current alpha) of the rewards seen for (s, a), instead of by ``Q(s, a)`` alone. This is our reading of the paper's "look ahead
  one step before moving"; at convergence both scores agree, during learning the look-ahead
  uses the successor's freshest values.

Pure functions (:func:`q_update`, :func:`td_error`) form the core; :class:`QLearner` is the thin
stateful agent built on them; :func:`train` runs episodes in any Gymnasium environment with a
``Discrete`` observation and action space. :func:`save_checkpoint` / :func:`load_checkpoint`
store the learner atomically as ``.npz`` plus a JSON sidecar, so a run can resume.
"""

from __future__ import annotations

import json
import math
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from firebot._io import save_npz, write_json
from firebot.config import to_dict

CHECKPOINT_FORMAT = "firebot.qlearning/1"
ALPHA_SCHEDULES = ("rising", "constant")


@dataclass(frozen=True)
class QLearningConfig:
    """Tabular Q-learning settings. Defaults follow the paper where the issue gives its values;
    where it does not (alpha, epsilon, episode count), they are ours and say so."""

    gamma: float = 0.9
    """Discount factor gamma of Eq. 1. The paper contrasts a high gamma (the policy settles into
    a forward-walking two-state cycle, Table 3) with a low one (stuck at the joint's extremes,
    Table 4); 0.9 is our "high"."""
    alpha: float = 0.8
    """Learning rate alpha of Eq. 1: the constant value, or the ceiling the rising schedule
    approaches (ours; the issue gives no number)."""
    alpha_min: float = 0.3
    """Rising schedule only: alpha while TD errors are large (ours)."""
    alpha_schedule: str = "rising"
    """"rising" (the paper: alpha grows as learning settles, see the module docstring) or
    "constant"."""
    td_scale: float = 20.0
    """Rising schedule only: the TD-error scale in ``exp(-mean|delta| / td_scale)``. 20 = the
    paper's forward reward (Table 2): an episode whose TD errors average one forward reward
    leaves alpha 37% of the way from alpha_min to alpha."""
    epsilon_start: float = 1.0
    """Epsilon-greedy's random-action probability in the first exploratory episode. The paper
    takes random actions after the sweep; we start fully random and anneal (the value is ours)."""
    epsilon_end: float = 0.05
    """Random-action probability once annealed (ours)."""
    epsilon_decay: float = 0.5
    """Fraction of the exploratory episodes over which epsilon falls linearly from
    ``epsilon_start`` to ``epsilon_end`` (ours)."""
    episodes: int = 40
    """Exploratory episodes after the sweep (ours, sized so the whole experiment runs in < 60 s)."""
    sweep: bool = True
    """Run the paper's scheduled sweep 0 -> +120 -> -120 -> 0 as episode 0 to seed the Q-table."""
    lookahead: bool = True
    """Score actions by the paper's one-step look-ahead (see the module docstring) instead of
    by Q(s, a)."""

    def __post_init__(self) -> None:
        if not (isinstance(self.gamma, (int, float)) and 0.0 <= self.gamma <= 1.0):
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma!r}")
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha!r}")
        if not 0.0 < self.alpha_min <= self.alpha:
            raise ValueError(
                f"alpha_min must be in (0, alpha={self.alpha}], got {self.alpha_min!r}"
            )
        if self.alpha_schedule not in ALPHA_SCHEDULES:
            raise ValueError(
                f"alpha_schedule must be one of {ALPHA_SCHEDULES}, got {self.alpha_schedule!r}"
            )
        if not self.td_scale > 0:
            raise ValueError(f"td_scale must be > 0, got {self.td_scale!r}")
        for name in ("epsilon_start", "epsilon_end", "epsilon_decay"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)!r}")
        if (
            isinstance(self.episodes, bool)
            or not isinstance(self.episodes, int)
            or self.episodes < 0
        ):
            raise ValueError(f"episodes must be a non-negative integer, got {self.episodes!r}")


# ----------------------------------------------------------------------------- pure core
def q_update(q_sa: float, reward: float, max_next_q: float, alpha: float, gamma: float) -> float:
    """Eq. 1 (standard form): the new Q(s, a) after one transition."""
    # Q(s,a) <- (1 - alpha) Q(s,a) + alpha (r + gamma max_a' Q(s',a'))
    return (1.0 - alpha) * q_sa + alpha * (reward + gamma * max_next_q)


def td_error(q_sa: float, reward: float, max_next_q: float, gamma: float) -> float:
    """The temporal-difference error delta = r + gamma max_a' Q(s', a') - Q(s, a)."""
    return reward + gamma * max_next_q - q_sa


def rising_alpha(mean_abs_td: float, config: QLearningConfig) -> float:
    """The paper's rising learning rate: near ``alpha_min`` while TD errors are large, climbing
    to ``alpha`` as they shrink (``constant`` schedule: always ``alpha``)."""
    if config.alpha_schedule == "constant":
        return config.alpha
    settled = math.exp(-abs(mean_abs_td) / config.td_scale)  # 1 when nothing changes any more
    return config.alpha_min + (config.alpha - config.alpha_min) * settled


def epsilon_at(explore_episode: int, config: QLearningConfig) -> float:
    """Epsilon of the ``explore_episode``-th exploratory episode (0-based): linear annealing
    from ``epsilon_start`` to ``epsilon_end`` over ``epsilon_decay * episodes`` episodes."""
    decay_episodes = config.epsilon_decay * config.episodes
    if decay_episodes <= 0 or explore_episode >= decay_episodes:
        return config.epsilon_end
    fraction = explore_episode / decay_episodes
    return config.epsilon_start + fraction * (config.epsilon_end - config.epsilon_start)


def argmax_random(values: np.ndarray, rng: np.random.Generator | None) -> int:
    """Index of the maximum; ties broken uniformly at random by ``rng`` (lowest index if None)."""
    values = np.asarray(values, dtype=float)
    best = np.flatnonzero(values == values.max())
    if rng is None or best.size == 1:
        return int(best[0])
    return int(best[rng.integers(best.size)])


def sweep_actions(successor: np.ndarray, start: int, up: int = 0, down: int = 1) -> list[int]:
    """The paper's scheduled sweep from ``start``: action ``up`` until the top limit, ``down``
    until the bottom limit, ``up`` back to ``start`` (for the joint: 0 -> +120 -> -120 -> 0).

    ``successor[s, a]`` is the state action ``a`` leads to from ``s`` (a limit maps to itself).
    """
    actions: list[int] = []
    state = start
    for action, stop in ((up, None), (down, None), (up, start)):
        for _ in range(successor.shape[0] + 1):
            if stop is not None and state == stop:
                break
            nxt = int(successor[state, action])
            if nxt == state:  # at the limit
                break
            actions.append(action)
            state = nxt
    return actions


def greedy_cycle(
    policy: Sequence[int] | np.ndarray, successor: np.ndarray, start: int
) -> list[int]:
    """The states a deterministic ``policy`` cycles through from ``start`` (period >= 1).

    Follows s -> successor[s, policy[s]] until a state repeats and returns the repeating part,
    in visiting order.
    """
    order: dict[int, int] = {}
    state = int(start)
    while state not in order:
        order[state] = len(order)
        state = int(successor[state, int(policy[state])])
    visited = list(order)
    return visited[order[state] :]


# ----------------------------------------------------------------------------- the agent
class QLearner:
    """A tabular Q-learning agent over ``n_states`` x ``n_actions`` (the thin stateful layer).

    ``successor`` (n_states, n_actions) int gives the known next state of each action; it is
    what the one-step look-ahead and the sweep use. All randomness comes from the ``rng``
    passed to :meth:`select_action`.
    """

    def __init__(self, successor: np.ndarray, config: QLearningConfig | None = None) -> None:
        successor = np.asarray(successor)
        if successor.ndim != 2 or not np.issubdtype(successor.dtype, np.integer):
            raise ValueError(
                f"successor must be an integer array (n_states, n_actions), got "
                f"{successor.dtype} {successor.shape}"
            )
        n_states, n_actions = successor.shape
        if successor.min() < 0 or successor.max() >= n_states:
            raise ValueError(
                f"successor entries must be states in [0, {n_states}), got "
                f"[{successor.min()}, {successor.max()}]"
            )
        self.config = config if config is not None else QLearningConfig()
        self.successor = successor.astype(np.int64)
        self.q = np.zeros((n_states, n_actions))  # Q(s, a)
        self.reward_model = np.zeros((n_states, n_actions))  # the look-ahead's R(s, a)
        self.visits = np.zeros((n_states, n_actions), dtype=np.int64)
        self.alpha = (
            self.config.alpha_min if self.config.alpha_schedule == "rising" else self.config.alpha
        )
        self.episodes_done = 0

    @property
    def shape(self) -> tuple[int, int]:
        return self.q.shape  # type: ignore[return-value]

    def action_scores(self, state: int) -> np.ndarray:
        """What the agent maximises in ``state``: the look-ahead score or Q(s, .), (A,)."""
        if not self.config.lookahead:
            return self.q[state].copy()
        next_values = self.q[self.successor[state]].max(axis=1)  # max_a' Q(s'(s,a), a'), (A,)
        return self.reward_model[state] + self.config.gamma * next_values

    def greedy_action(self, state: int, rng: np.random.Generator | None = None) -> int:
        """The best action (ties: random with ``rng``, else the lowest index)."""
        return argmax_random(self.action_scores(state), rng)

    def select_action(self, state: int, rng: np.random.Generator, epsilon: float) -> int:
        """Epsilon-greedy: a uniformly random action with probability epsilon, else greedy."""
        if rng.random() < epsilon:
            return int(rng.integers(self.q.shape[1]))
        return self.greedy_action(state, rng)

    def greedy_policy(self) -> np.ndarray:
        """The deterministic greedy action of every state (ties -> lowest index), (S,)."""
        return np.array([self.greedy_action(s) for s in range(self.q.shape[0])])

    def update(
        self, state: int, action: int, reward: float, next_state: int, terminated: bool = False
    ) -> float:
        """Apply Eq. 1 to one transition; returns the TD error. A terminal next state has value 0
        (a time-limit truncation is not terminal: it still bootstraps)."""
        max_next = 0.0 if terminated else float(self.q[next_state].max())
        delta = td_error(self.q[state, action], reward, max_next, self.config.gamma)
        self.q[state, action] = q_update(
            self.q[state, action], reward, max_next, self.alpha, self.config.gamma
        )
        # R(s,a) tracks recent rewards: the reward of (s,a) depends on how the joint got to s
        # (the direction of its last change is not in the state), and recent visits tell more
        # about the current policy's context than the whole history does
        first_visit = self.visits[state, action] == 0
        rate = 1.0 if first_visit else self.alpha
        self.reward_model[state, action] += rate * (reward - self.reward_model[state, action])
        self.visits[state, action] += 1
        return delta

    def end_episode(self, mean_abs_td: float) -> None:
        """Advance the learning-rate schedule after an episode."""
        self.alpha = rising_alpha(mean_abs_td, self.config)
        self.episodes_done += 1


# ----------------------------------------------------------------------------- training loop
@dataclass
class EpisodeLog:
    """One episode of learning (one point of the learning curve)."""

    episode: int
    kind: str  # "sweep" or "explore"
    steps: int
    total_reward: float
    mean_abs_td: float
    alpha: float
    """The learning rate used during this episode."""
    epsilon: float
    """The random-action probability used (0 for the sweep)."""
    distance_m: float
    """Sum of ``info["x_displacement"]`` over the episode (0 if the env does not report it)."""


def episode_rng(seed: int, episode: int) -> np.random.Generator:
    """The generator of one episode: a pure function of (seed, episode), so resuming at episode
    k draws exactly what an uninterrupted run would have drawn."""
    return np.random.default_rng([int(seed), int(episode)])


def run_episode(
    env: Any,
    learner: QLearner,
    seed: int,
    episode: int,
    forced_actions: Sequence[int] | None = None,
    epsilon: float = 0.0,
) -> EpisodeLog:
    """One episode: reset (seeded by (seed, episode)), act, learn after every step.

    ``forced_actions`` (the sweep) replaces the epsilon-greedy choice and ends the episode when
    exhausted, running through terminations and truncations (a terminated step is learned as
    terminal; the env must allow stepping on, as ``HexapodJointEnv`` does); otherwise the
    episode runs until the env terminates or truncates.
    """
    rng = episode_rng(seed, episode)
    state, _ = env.reset(seed=int(rng.integers(2**31 - 1)))
    alpha_used = learner.alpha
    total_reward, distance, abs_td, steps = 0.0, 0.0, 0.0, 0
    while True:
        if forced_actions is not None:
            if steps >= len(forced_actions):
                break
            action = int(forced_actions[steps])
        else:
            action = learner.select_action(int(state), rng, epsilon)
        next_state, reward, terminated, truncated, info = env.step(action)
        abs_td += abs(
            learner.update(int(state), action, float(reward), int(next_state), bool(terminated))
        )
        total_reward += float(reward)
        distance += float(info.get("x_displacement", 0.0))
        steps += 1
        state = next_state
        # the sweep is a schedule: it runs to its end (a terminal step is still learned as
        # terminal), so every (state, action) on it gets seeded
        if forced_actions is None and (terminated or truncated):
            break
    mean_abs_td = abs_td / max(steps, 1)
    learner.end_episode(mean_abs_td)
    return EpisodeLog(
        episode,
        "sweep" if forced_actions is not None else "explore",
        steps,
        total_reward,
        mean_abs_td,
        alpha_used,
        0.0 if forced_actions is not None else epsilon,
        distance,
    )


def train(
    env: Any,
    learner: QLearner,
    seed: int,
    start_state: int,
    history: list[EpisodeLog] | None = None,
    on_episode_end: Callable[[QLearner, list[EpisodeLog]], None] | None = None,
    progress: bool = False,
) -> list[EpisodeLog]:
    """Run the sweep (episode 0, if configured) and ``config.episodes`` exploratory episodes.

    Starts from ``learner.episodes_done`` (so a resumed learner continues where it stopped) and
    calls ``on_episode_end(learner, history)`` after each episode (e.g. to checkpoint).
    Returns the full history (``history`` from a checkpoint, extended).
    """
    config = learner.config
    history = list(history or [])
    total = int(config.sweep) + config.episodes
    sweep = sweep_actions(learner.successor, start_state) if config.sweep else None
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=total,
            initial=learner.episodes_done,
            desc="q-learning",
            unit="episode",
            disable=None,
        )
    try:
        while learner.episodes_done < total:
            episode = learner.episodes_done
            forced = sweep if (config.sweep and episode == 0) else None
            epsilon = epsilon_at(episode - int(config.sweep), config)
            log = run_episode(env, learner, seed, episode, forced, epsilon)
            history.append(log)
            if on_episode_end is not None:
                on_episode_end(learner, history)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(reward=f"{log.total_reward:.0f}", alpha=f"{log.alpha:.2f}")
    finally:
        if bar is not None:
            bar.close()
    return history


# ----------------------------------------------------------------------------- checkpoints
def _sidecar(path: Path) -> Path:
    return path.with_suffix(".json")


def save_checkpoint(
    path: str | Path,
    learner: QLearner,
    history: Sequence[EpisodeLog],
    meta: dict[str, Any] | None = None,
) -> Path:
    """Write the learner to ``path`` (.npz: Q, reward model, visits) and ``path.json`` (config,
    episode count, learning rate, history, ``meta``), both atomically. The npz carries the
    episode count too, so a crash between the two writes is detected on load."""
    path = Path(path)
    save_npz(
        path,
        q=learner.q,
        reward_model=learner.reward_model,
        visits=learner.visits,
        episodes_done=np.array(learner.episodes_done),
    )
    write_json(
        _sidecar(path),
        {
            "format": CHECKPOINT_FORMAT,
            "shape": list(learner.shape),
            "episodes_done": learner.episodes_done,
            "alpha": learner.alpha,
            "config": to_dict(learner.config),
            "history": [vars(h) for h in history],
            "meta": meta or {},
        },
    )
    return path


@dataclass
class Checkpoint:
    """A loaded checkpoint: the learner ready to continue, its history and its metadata."""

    learner: QLearner
    history: list[EpisodeLog]
    meta: dict[str, Any] = field(default_factory=dict)


def load_checkpoint(
    path: str | Path,
    successor: np.ndarray,
    config: QLearningConfig,
    expected_meta: dict[str, Any] | None = None,
) -> Checkpoint:
    """Load a checkpoint written by :func:`save_checkpoint` to continue a run.

    Clear ``ValueError`` when the file is missing its sidecar, is not a readable npz, lacks an
    array, has the wrong table shape or non-finite values, disagrees with its sidecar, was
    written with a different learning config, or its ``meta`` differs from ``expected_meta``
    (e.g. another seed).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"Q-table checkpoint {path} does not exist (run without --resume first)"
        )
    sidecar = _sidecar(path)
    try:
        side = json.loads(sidecar.read_text())
    except FileNotFoundError:
        raise ValueError(f"Q-table checkpoint {path} has no sidecar {sidecar.name}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"Q-table sidecar {sidecar} is corrupt (not JSON: {error})") from None
    if not isinstance(side, dict) or side.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"Q-table sidecar {sidecar} is not a {CHECKPOINT_FORMAT} file")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in ("q", "reward_model", "visits", "episodes_done")}
    except KeyError as error:
        raise ValueError(f"Q-table file {path} is missing the array {error}") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError):
        # numpy's own message here talks of pickles, which would mislead: we never load them
        raise ValueError(
            f"Q-table file {path} is corrupt (not a readable .npz archive); "
            "delete it or start without --resume"
        ) from None

    expected_shape = tuple(np.asarray(successor).shape)
    for name in ("q", "reward_model", "visits"):
        if arrays[name].shape != expected_shape:
            raise ValueError(
                f"Q-table file {path}: {name} has shape {arrays[name].shape}, this run needs "
                f"{expected_shape} (states x actions)"
            )
    if not (np.all(np.isfinite(arrays["q"])) and np.all(np.isfinite(arrays["reward_model"]))):
        raise ValueError(f"Q-table file {path} holds non-finite values (NaN or inf)")
    if int(arrays["episodes_done"]) != side.get("episodes_done"):
        raise ValueError(
            f"Q-table file {path} ({int(arrays['episodes_done'])} episodes) does not match its "
            f"sidecar ({side.get('episodes_done')} episodes): the checkpoint is inconsistent"
        )
    saved_config = side.get("config", {})
    wanted = to_dict(config)
    differing = sorted(
        k
        for k in set(saved_config) | set(wanted)
        if k != "episodes" and saved_config.get(k) != wanted.get(k)
    )
    if differing:
        raise ValueError(
            f"Q-table file {path} was learned with a different config ({', '.join(differing)} "
            f"differ: saved {[saved_config.get(k) for k in differing]}, now "
            f"{[wanted.get(k) for k in differing]}); resume with the same settings or start afresh"
        )
    meta = side.get("meta", {})
    for key, value in (expected_meta or {}).items():
        if meta.get(key) != value:
            raise ValueError(
                f"Q-table file {path} belongs to a run with {key}={meta.get(key)!r}, not "
                f"{value!r}; resume with the same settings or start afresh"
            )
    learner = QLearner(successor, config)
    learner.q = arrays["q"].astype(float)
    learner.reward_model = arrays["reward_model"].astype(float)
    learner.visits = arrays["visits"].astype(np.int64)
    learner.episodes_done = int(arrays["episodes_done"])
    learner.alpha = float(side["alpha"])
    history = [EpisodeLog(**h) for h in side.get("history", [])]
    return Checkpoint(learner, history, meta)
