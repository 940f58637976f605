"""The paper's gait experiment: learn the joint angle θ by tabular Q-learning, read off the
greedy cycle, and measure how fast it walks in the physics.

Pure core (no file output except the optional checkpoint the learner needs to resume);
``paper/cli.py`` writes the run's files.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from firebot.config import to_dict
from firebot.locomotion.paper.qlearning import (
    EpisodeLog,
    QLearner,
    QLearningConfig,
    greedy_cycle,
    load_checkpoint,
    save_checkpoint,
    train,
)
from firebot.seeding import check_seed
from firebot.sim.envs.hexapod_joint import (
    START_INDEX,
    THETA_DEG,
    THETA_SUCCESSOR,
    HexapodJointEnv,
)
from firebot.sim.model import GEOMETRY

ENV_ID = "firebot/HexapodJoint-v0"
BODY_LENGTH_M = GEOMETRY.torso_size[0]
"""The torso's length (0.30 m), the unit of ``body_lengths_per_s``."""


@dataclass(frozen=True)
class PaperConfig:
    """The experiment around the learner: episode length, evaluation, the env's settings."""

    steps_per_episode: int = 40
    """Actions per exploratory episode (TimeLimit); 40 x 0.2 s = 8 s of simulated walking."""
    eval_steps: int = 50
    """Greedy-policy actions rolled out in the physics to measure ``forward_speed_m_s``."""
    step_duration_s: float = 0.2
    """Simulated time per action, s."""
    weight_transfer_deg: float = -30.0
    """θc of the env's coupling (see ``HexapodJointEnv``): where the tripods swap the load."""

    def __post_init__(self) -> None:
        for name in ("steps_per_episode", "eval_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if not self.step_duration_s > 0:
            raise ValueError(f"step_duration_s must be > 0, got {self.step_duration_s!r}")

    def env_kwargs(self) -> dict[str, Any]:
        return {
            "step_duration_s": self.step_duration_s,
            "weight_transfer_deg": self.weight_transfer_deg,
        }


@dataclass
class PaperResult:
    """What one run of the experiment found."""

    seed: int
    q: np.ndarray
    """Q(s, a), (13, 2): rows θ = −120 … +120°, columns action (+20°, −20°)."""
    policy: np.ndarray
    """Greedy action per state (13,)."""
    learned_cycle_deg: list[int]
    """The angles the greedy policy cycles through from θ = 0, degrees, in visiting order."""
    forward_speed_m_s: float
    """Torso x advance per second over the greedy rollout."""
    rollout_x_m: np.ndarray
    """Torso x after each greedy rollout step (relative to its start), m."""
    rollout_theta_deg: np.ndarray
    history: list[EpisodeLog]
    wall_time_s: float
    sim_time_s: float
    """Simulated seconds over learning and evaluation (for the real-time factor)."""
    physics_wall_time_s: float = 0.0
    """Wall time spent inside env.reset/env.step, s."""

    @property
    def body_lengths_per_s(self) -> float:
        return self.forward_speed_m_s / BODY_LENGTH_M

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall second spent in the physics."""
        return self.sim_time_s / self.physics_wall_time_s if self.physics_wall_time_s else 0.0


class _TimedEnv(gym.Wrapper):
    """Counts the wall and simulated time spent in the simulator (for the real-time factor)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.wall_s = 0.0
        self.sim_s = 0.0

    def reset(self, **kwargs):
        start = time.perf_counter()
        result = self.env.reset(**kwargs)
        self.wall_s += time.perf_counter() - start
        self.sim_s += self.env.unwrapped.physics.sim_time  # the settling after the reset
        return result

    def step(self, action):
        physics = self.env.unwrapped.physics
        start, sim_start = time.perf_counter(), physics.sim_time
        result = self.env.step(action)
        self.wall_s += time.perf_counter() - start
        self.sim_s += physics.sim_time - sim_start
        return result


def make_env(config: PaperConfig) -> gym.Env:
    """The registered joint env with the experiment's settings and episode length."""
    import firebot  # noqa: F401  (registers the envs)

    return gym.make(ENV_ID, max_episode_steps=config.steps_per_episode, **config.env_kwargs())


def q_table_layout(q: np.ndarray) -> np.ndarray:
    """The paper's Table 3 layout (13, 13): column = current θ, row = next θ, the value Q(s, a)
    of the action leading there, 0 where no action leads."""
    q = np.asarray(q, dtype=float)
    if q.shape != THETA_SUCCESSOR.shape:
        raise ValueError(f"Q-table must have shape {THETA_SUCCESSOR.shape}, got {q.shape}")
    table = np.zeros((len(THETA_DEG), len(THETA_DEG)))
    for current in range(len(THETA_DEG)):
        for action in range(q.shape[1]):
            table[THETA_SUCCESSOR[current, action], current] = q[current, action]
    return table


def rollout_greedy(env: HexapodJointEnv, policy: np.ndarray, steps: int, seed: int):
    """Run ``policy`` for ``steps`` actions from the start; torso x (relative) and θ per step."""
    state, info = env.reset(seed=seed)
    x0 = info["x_position"]
    xs, thetas = [], []
    for _ in range(steps):
        state, _, terminated, _, info = env.step(int(policy[state]))
        xs.append(info["x_position"] - x0)
        thetas.append(info["theta_deg"])
        if terminated:
            break
    return np.array(xs), np.array(thetas)


def run_paper_experiment(
    seed: int,
    qlearning: QLearningConfig | None = None,
    config: PaperConfig | None = None,
    checkpoint_path: str | Path | None = None,
    resume: bool = False,
    progress: bool = False,
) -> PaperResult:
    """Learn θ with Q-learning (sweep + epsilon-greedy episodes), then roll the greedy policy out.

    With ``checkpoint_path`` the learner is saved (atomically) after every episode; with
    ``resume`` it continues from that checkpoint (clear errors if it is corrupt or from another
    run's settings).
    """
    seed = check_seed(seed)
    qlearning = qlearning if qlearning is not None else QLearningConfig()
    config = config if config is not None else PaperConfig()
    started = time.perf_counter()
    env = _TimedEnv(make_env(config))
    meta = {"seed": seed, "experiment": to_dict(config)}

    history: list[EpisodeLog] = []
    if resume:
        if checkpoint_path is None:
            raise ValueError("resume needs a checkpoint path")
        checkpoint = load_checkpoint(checkpoint_path, THETA_SUCCESSOR, qlearning, meta)
        learner, history = checkpoint.learner, checkpoint.history
    else:
        learner = QLearner(THETA_SUCCESSOR, qlearning)

    def on_episode_end(agent: QLearner, hist: list[EpisodeLog]) -> None:
        if checkpoint_path is not None:
            save_checkpoint(checkpoint_path, agent, hist, meta)

    history = train(env, learner, seed, START_INDEX, history, on_episode_end, progress)

    policy = learner.greedy_policy()
    cycle = [int(THETA_DEG[s]) for s in greedy_cycle(policy, THETA_SUCCESSOR, START_INDEX)]
    inner: HexapodJointEnv = env.unwrapped  # type: ignore[assignment]
    eval_start = time.perf_counter()
    xs, thetas = rollout_greedy(inner, policy, config.eval_steps, seed)
    env.wall_s += time.perf_counter() - eval_start
    eval_time = len(xs) * inner.step_duration_s
    env.sim_s += inner.physics.sim_time
    speed = float(xs[-1] / eval_time) if len(xs) else 0.0
    env.close()
    return PaperResult(
        seed=seed,
        q=learner.q.copy(),
        policy=policy,
        learned_cycle_deg=cycle,
        forward_speed_m_s=speed,
        rollout_x_m=xs,
        rollout_theta_deg=thetas,
        history=history,
        wall_time_s=time.perf_counter() - started,
        sim_time_s=env.sim_s,
        physics_wall_time_s=env.wall_s,
    )
