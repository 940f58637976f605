"""Learned whole-body gaits: tabular Q-learning over the hexapod's 64 support patterns.

The paper learns one joint's angle with tabular Q-learning and promises the whole body; this is
that method scaled up to the six legs:

* **state** ``s``: the support pattern of the pattern step just executed (bit i set = leg i of
  ``LEG_NAMES`` in stance), 2**6 = 64 states;
* **action** ``a``: the next support pattern (64 actions), executed for one swing time by the
  :class:`~firebot.locomotion.gaits.generator.PatternStepController` (stance feet push back, swing feet
  return to the front), so any sequence is executable and the learner is never handed a preset;
* **reward** (in the spirit of the paper's Table 2: forward is good, backward is bad, a fall is
  very bad) ``r = w_p * progress / stride + w_m * clip(min(0, margin - m_safe) / m_safe, -1, 0)
  - w_t * max(0, tilt - tilt_limit) / tilt_limit - fall_penalty * fell``;
* **update** (standard form of the paper's Eq. 1, which is printed garbled):
  ``Q(s,a) <- (1 - alpha) Q(s,a) + alpha (r + gamma max_a' Q(s',a'))`` with the sample-average
  rate ``alpha = max(alpha_min, 1/n(s,a))`` and optimistic initial values, so every pattern pair
  is tried and the first real sample replaces the optimism; epsilon-greedy with random
  tie-breaking on top.

After learning, the greedy policy is rolled out from the standing pattern until it repeats:
that cycle is the learned gait.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from firebot.locomotion.gaits.generator import N_LEGS, pattern_label, pattern_to_mask
from firebot.locomotion.gaits.walker import StepOutcome, Walker

N_PATTERNS = 2**N_LEGS
STANDING_PATTERN = N_PATTERNS - 1
"""All six legs in stance: the state every episode starts from."""


@dataclass(frozen=True)
class RewardConfig:
    """Reward weights per pattern step (Table 2 of the paper, scaled up: forward +, fall −−)."""

    progress_weight: float = 1.0
    """Reward per stride of forward torso progress (the paper's +20 forward / −5 backward)."""
    margin_weight: float = 0.3
    """Weight of the stability term (static margin below ``margin_safe_m``, clipped at −1)."""
    margin_safe_m: float = 0.02
    """Static margin above which stability is not penalised, m."""
    tilt_weight: float = 0.5
    """Weight of the tilt penalty per ``tilt_limit_deg`` of excess tilt."""
    tilt_limit_deg: float = 15.0
    """Body tilt tolerated without penalty, deg."""
    fall_penalty: float = 10.0
    """Penalty for a fall (the paper's −100 for ending behind the start, scaled); ends the episode."""


def step_reward(outcome: StepOutcome, stride_m: float, cfg: RewardConfig) -> tuple[float, dict]:
    """Reward of one pattern step and its terms (the terms sum to the reward)."""
    progress = cfg.progress_weight * outcome.progress_m / abs(stride_m)
    margin_deficit = min(0.0, outcome.min_margin_m - cfg.margin_safe_m) / cfg.margin_safe_m
    stability = cfg.margin_weight * max(-1.0, margin_deficit)
    tilt = (
        -cfg.tilt_weight * max(0.0, outcome.max_tilt_deg - cfg.tilt_limit_deg) / cfg.tilt_limit_deg
    )
    fall = -cfg.fall_penalty if outcome.fell else 0.0
    terms = {"progress": progress, "stability": stability, "tilt": tilt, "fall": fall}
    return float(sum(terms.values())), terms


@dataclass(frozen=True)
class PatternQConfig:
    """Tabular Q-learning of support-pattern sequences."""

    episodes: int = 80
    """Learning episodes, each from the standing pose."""
    steps_per_episode: int = 40
    """Pattern steps per episode (one swing time each)."""
    gamma: float = 0.8
    """Discount factor (the paper's high-gamma setting walks; low gamma gets stuck)."""
    alpha_min: float = 0.2
    """Floor of the sample-average learning rate 1/n(s, a)."""
    epsilon_start: float = 0.2
    """Exploration rate of the first episode (on top of optimistic initial values)."""
    epsilon_end: float = 0.0
    """Exploration rate of the last episode (linear decay)."""
    optimistic_q: float = 6.0
    """Initial Q(s, a): above any achievable return (~ 1 / (1 - gamma)) so untried pairs get tried."""
    min_stance_legs: int = 3
    """Actions are the support patterns with at least this many legs down (3: a polygon exists)."""
    planning_sweeps: int = 30
    """Value-iteration sweeps over the tried pairs after each episode (0 = pure online Q-learning)."""
    reward: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self) -> None:
        if self.episodes < 0:
            raise ValueError(f"episodes must be >= 0, got {self.episodes}")
        if self.steps_per_episode < 1:
            raise ValueError(f"steps_per_episode must be >= 1, got {self.steps_per_episode}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if not 0 <= self.min_stance_legs <= N_LEGS:
            raise ValueError(
                f"min_stance_legs must be in [0, {N_LEGS}], got {self.min_stance_legs}"
            )
        if self.planning_sweeps < 0:
            raise ValueError(f"planning_sweeps must be >= 0, got {self.planning_sweeps}")
        if not 0.0 < self.alpha_min <= 1.0:
            raise ValueError(f"alpha_min must be in (0, 1], got {self.alpha_min}")
        for name in ("epsilon_start", "epsilon_end"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")


def allowed_patterns(min_stance_legs: int) -> np.ndarray:
    """Support patterns with at least ``min_stance_legs`` legs in stance (the action set)."""
    counts = np.array([pattern_to_mask(p).sum() for p in range(N_PATTERNS)])
    return np.flatnonzero(counts >= min_stance_legs)


class PatternQLearner:
    """The Q-table over (support pattern, next support pattern) and its update rules.

    Besides the online update, it keeps the sample-mean reward of every tried pair; since the
    next state is the action itself, :meth:`plan` can replay all of them (Dyna-Q style sweeps,
    Sutton 1990) so that one real sample per pair suffices to propagate values.
    """

    def __init__(self, config: PatternQConfig, rng: np.random.Generator):
        self.config = config
        self.rng = rng
        self.allowed = np.zeros(N_PATTERNS, dtype=bool)
        self.allowed[allowed_patterns(config.min_stance_legs)] = True
        q = np.full((N_PATTERNS, N_PATTERNS), config.optimistic_q)  # (state, action)
        q[:, ~self.allowed] = -np.inf
        self.q = q
        self.visits = np.zeros((N_PATTERNS, N_PATTERNS), dtype=np.int64)
        self.reward_sum = np.zeros((N_PATTERNS, N_PATTERNS))
        self.terminal_count = np.zeros((N_PATTERNS, N_PATTERNS))
        self.weight_sum = np.zeros((N_PATTERNS, N_PATTERNS))
        self.known_only = False

    def greedy(self, state: int, known_only: bool = False) -> int:
        """Best action, ties broken at random (the paper's random tie-breaking). With
        ``known_only``, only actions tried from ``state`` count (when there are any)."""
        row = self.q[state]
        if known_only and (self.weight_sum[state] > 0).any():
            row = np.where(self.weight_sum[state] > 0, row, -np.inf)
        best = np.flatnonzero(row >= row.max() - 1e-12)
        return int(best[0]) if len(best) == 1 else int(self.rng.choice(best))

    def act(self, state: int, epsilon: float) -> int:
        if self.rng.random() < epsilon:
            return int(self.rng.choice(np.flatnonzero(self.allowed)))
        return self.greedy(state)

    def update(
        self,
        state: int,
        action: int,
        reward: float,
        next_state: int,
        terminal: bool,
        weight: float = 1.0,
    ) -> float:
        """One Q-learning update; ``weight`` > 1 weighs this experience in more strongly (used
        for a fault's experience). Returns the TD error."""
        if not self.allowed[action]:
            raise ValueError(f"action {action} ({pattern_label(action)}) is not in the action set")
        self.visits[state, action] += 1
        self.weight_sum[state, action] += weight
        self.reward_sum[state, action] += weight * reward
        self.terminal_count[state, action] += weight * float(terminal)
        alpha = min(1.0, weight * max(self.config.alpha_min, 1.0 / self.visits[state, action]))
        target = reward if terminal else reward + self.config.gamma * self.value(next_state)
        td_error = target - self.q[state, action]
        # Q(s,a) <- (1 - alpha) Q(s,a) + alpha (r + gamma max_a' Q(s',a'))
        self.q[state, action] += alpha * td_error
        return float(td_error)

    def forget(self, decay: float) -> None:
        """Shrink the stored experience by ``decay`` (0 = forget all), so new experience
        outweighs old; used when the robot changes (a fault)."""
        self.weight_sum *= decay
        self.reward_sum *= decay
        self.terminal_count *= decay
        self.visits = np.minimum(self.visits, 1)
        self.known_only = decay == 0.0

    def mean_reward(self) -> np.ndarray:
        """(64, 64) experience-weighted mean reward per pair, NaN where never tried."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.weight_sum > 0, self.reward_sum / self.weight_sum, np.nan)

    def value(self, state: int) -> float:
        """V(s) = max_a Q(s, a); after :meth:`forget`, over the pairs tried since (if any)."""
        if self.known_only:
            tried = self.weight_sum[state] > 0
            return float(self.q[state, tried].max()) if tried.any() else 0.0
        return float(self.q[state].max())

    def plan(self, sweeps: int) -> None:
        """Value-iteration sweeps on the empirical model: Q(s,a) = R(s,a) + gamma P(live) V(a).

        After :meth:`forget`, V(s') maximises over pairs tried since (untried ones hold stale
        values); before, over all (untried ones are optimistic, which drives exploration)."""
        tried = self.weight_sum > 0
        if not tried.any():
            return
        mean_reward = np.where(tried, self.reward_sum / np.maximum(self.weight_sum, 1e-12), 0.0)
        alive = 1.0 - np.where(tried, self.terminal_count / np.maximum(self.weight_sum, 1e-12), 0.0)
        has_known = tried.any(axis=1)
        for _ in range(sweeps):
            value = self.q.max(axis=1)  # (64,) V(s') with s' = the action taken
            if self.known_only:
                known = np.where(tried, self.q, -np.inf).max(axis=1)
                value = np.where(has_known, known, 0.0)
            target = mean_reward + self.config.gamma * alive * value[None, :]
            self.q = np.where(tried, target, self.q)

    def greedy_cycle(self, start: int = STANDING_PATTERN, max_len: int = N_PATTERNS) -> list[int]:
        """The cycle the deterministic greedy policy settles into from ``start``, using tried
        pairs only (where a state has none, all its actions)."""
        known = np.where(self.weight_sum > 0, self.q, -np.inf)
        seen: dict[int, int] = {}
        sequence: list[int] = []
        state = start
        while state not in seen and len(sequence) <= max_len:
            seen[state] = len(sequence)
            sequence.append(state)
            row = known[state] if np.isfinite(known[state]).any() else self.q[state]
            state = int(np.argmax(row))
        return sequence[seen.get(state, 0) :]


@dataclass
class LearningLog:
    """Per-episode learning curve."""

    episode_return: list[float] = field(default_factory=list)
    episode_progress_m: list[float] = field(default_factory=list)
    episode_fell: list[bool] = field(default_factory=list)
    episode_sim_time_s: list[float] = field(default_factory=list)


def learn_patterns(
    walker: Walker,
    config: PatternQConfig,
    rng: np.random.Generator,
    learner: PatternQLearner | None = None,
    progress: Callable[[int], None] | None = None,
    log: LearningLog | None = None,
    checkpoint: Callable[[int, PatternQLearner, LearningLog], None] | None = None,
) -> tuple[PatternQLearner, LearningLog]:
    """Learn a support-pattern policy on ``walker``'s robot by episodes from the standing pose.

    To resume, pass the saved ``learner`` and ``log`` (and the generator restored to its saved
    state): learning continues at episode ``len(log.episode_return)``. ``checkpoint(episode,
    learner, log)`` is called after every episode.
    """
    learner = learner if learner is not None else PatternQLearner(config, rng)
    log = log if log is not None else LearningLog()
    stride = walker.params.stride_m
    for episode in range(len(log.episode_return), config.episodes):
        frac = episode / max(1, config.episodes - 1)
        epsilon = config.epsilon_start + (config.epsilon_end - config.epsilon_start) * frac
        walker.reset()
        t0 = walker.physics.sim_time
        x0 = float(walker.physics.torso_position()[0])
        state, total, fell = STANDING_PATTERN, 0.0, False
        for _ in range(config.steps_per_episode):
            action = learner.act(state, epsilon)
            outcome = walker.pattern_step(pattern_to_mask(action))
            reward, _ = step_reward(outcome, stride, config.reward)
            learner.update(state, action, reward, action, terminal=outcome.fell)
            total += reward
            state = action
            if outcome.fell:
                fell = True
                break
        log.episode_return.append(total)
        log.episode_progress_m.append(float(walker.physics.torso_position()[0]) - x0)
        log.episode_fell.append(fell)
        log.episode_sim_time_s.append(walker.physics.sim_time - t0)
        learner.plan(config.planning_sweeps)
        if checkpoint is not None:
            checkpoint(episode, learner, log)
        if progress is not None:
            progress(episode)
    return learner, log


_LEARNER_ARRAYS = ("q", "visits", "reward_sum", "terminal_count", "weight_sum")


def save_checkpoint(path, learner: PatternQLearner, log: LearningLog) -> None:
    """Atomically save the learner's tables, its learning curve and its generator state (.npz
    plus the generator state as JSON text inside it; no pickles)."""
    import json

    from firebot._io import save_npz

    save_npz(
        path,
        **{k: getattr(learner, k) for k in _LEARNER_ARRAYS},
        episode_return=np.asarray(log.episode_return, float),
        episode_progress_m=np.asarray(log.episode_progress_m, float),
        episode_fell=np.asarray(log.episode_fell, bool),
        episode_sim_time_s=np.asarray(log.episode_sim_time_s, float),
        rng_state=np.array(json.dumps(learner.rng.bit_generator.state)),
    )


def load_checkpoint(path, config: PatternQConfig) -> tuple[PatternQLearner, LearningLog]:
    """Restore what :func:`save_checkpoint` wrote; a clear error for a missing or corrupt file."""
    import json
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {path} not found")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        rng = np.random.default_rng()
        rng.bit_generator.state = json.loads(str(data["rng_state"]))
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ValueError(f"corrupt gait-learning checkpoint {path}: {error}") from error
    learner = PatternQLearner(config, rng)
    for key in _LEARNER_ARRAYS:
        if data[key].shape != (N_PATTERNS, N_PATTERNS):
            raise ValueError(
                f"corrupt gait-learning checkpoint {path}: {key} has shape "
                f"{data[key].shape}, expected ({N_PATTERNS}, {N_PATTERNS})"
            )
        setattr(learner, key, data[key].astype(getattr(learner, key).dtype))
    log = LearningLog(
        episode_return=data["episode_return"].tolist(),
        episode_progress_m=data["episode_progress_m"].tolist(),
        episode_fell=[bool(v) for v in data["episode_fell"]],
        episode_sim_time_s=data["episode_sim_time_s"].tolist(),
    )
    return learner, log


def cycle_labels(cycle: list[int]) -> list[str]:
    return [pattern_label(p) for p in cycle]
