"""``firebot gait paper``: the paper's one-joint Q-learning experiment, and the files it writes.

Writes into ``--out``: ``results.json`` (learned cycle, speed, settings, timing),
``q_table.csv`` (the paper's Table 3 layout), ``q_table.png`` (heat map), ``learning_curve.png``,
``config.json`` (resolved settings), ``report.html``, and the checkpoint ``q_table.npz`` +
``q_table.json`` (saved after every episode; ``--resume`` continues from it).
"""

from __future__ import annotations

import argparse
import html
import json
from pathlib import Path

import numpy as np

from firebot._io import prepare_out_dir, save_figure, write_csv, write_json
from firebot.cli_options import (
    add_episodes,
    add_gamma,
    add_out,
    add_resume,
    add_seed,
    add_value,
)
from firebot.config import to_dict
from firebot.locomotion.paper.experiment import (
    BODY_LENGTH_M,
    ENV_ID,
    PaperConfig,
    PaperResult,
    q_table_layout,
    run_paper_experiment,
)
from firebot.locomotion.paper.qlearning import QLearningConfig
from firebot.sim.envs.hexapod_joint import ACTION_DELTA_DEG, THETA_DEG

CHECKPOINT_NAME = "q_table.npz"


def register(gait_subparsers: argparse._SubParsersAction) -> None:
    """Add ``paper`` to ``firebot gait``'s sub-commands."""
    defaults, paper_defaults = QLearningConfig(), PaperConfig()
    parser = gait_subparsers.add_parser(
        "paper",
        help="the paper's experiment: Q-learn one joint angle, measure the learned gait",
        description="Learn the joint angle theta (13 states, -120..+120 deg) of the hexapod by "
        "tabular Q-learning (the paper's Table 2 rewards), then roll the greedy policy out in "
        "MuJoCo and measure its forward speed.",
    )
    add_seed(parser)
    add_out(parser)
    add_gamma(parser, defaults.gamma)
    add_episodes(parser, defaults.episodes, "exploratory episodes after the sweep")
    add_resume(parser, f"OUT/{CHECKPOINT_NAME} (same seed and settings)")
    add_value(
        parser, "--steps-per-episode", paper_defaults.steps_per_episode, "actions per episode"
    )
    add_value(
        parser,
        "--eval-steps",
        paper_defaults.eval_steps,
        "greedy actions rolled out to measure speed",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    qlearning = QLearningConfig(gamma=args.gamma, episodes=args.episodes)
    config = PaperConfig(steps_per_episode=args.steps_per_episode, eval_steps=args.eval_steps)
    out = prepare_out_dir(args.out)
    checkpoint = out / CHECKPOINT_NAME
    if args.resume and not checkpoint.is_file():
        raise FileNotFoundError(f"--resume: no checkpoint {checkpoint} to resume from")
    write_json(out / "config.json", resolved_config(args.seed, qlearning, config))

    result = run_paper_experiment(
        args.seed, qlearning, config, checkpoint_path=checkpoint, resume=args.resume, progress=True
    )
    write_outputs(out, result, qlearning, config)
    print(
        f"learned cycle {result.learned_cycle_deg} deg, forward speed "
        f"{result.forward_speed_m_s:.3f} m/s ({result.body_lengths_per_s:.2f} body lengths/s), "
        f"{result.wall_time_s:.1f} s"
    )
    print(f"wrote {out}/results.json, q_table.csv, q_table.png, learning_curve.png, report.html")
    return 0


def resolved_config(seed: int, qlearning: QLearningConfig, config: PaperConfig) -> dict:
    return {
        "seed": seed,
        "env_id": ENV_ID,
        "qlearning": to_dict(qlearning),
        "experiment": to_dict(config),
        "env": config.env_kwargs(),
    }


def results_dict(result: PaperResult, qlearning: QLearningConfig) -> dict:
    policy_deg = {
        int(t): ACTION_DELTA_DEG[int(a)] for t, a in zip(THETA_DEG, result.policy, strict=True)
    }
    return {
        "learned_cycle": result.learned_cycle_deg,
        "forward_speed_m_s": result.forward_speed_m_s,
        "body_lengths_per_s": result.body_lengths_per_s,
        "body_length_m": BODY_LENGTH_M,
        "walks_forward": result.forward_speed_m_s > 0,
        "gamma": qlearning.gamma,
        "seed": result.seed,
        "episodes": qlearning.episodes,
        "episodes_run": len(result.history),
        "greedy_step_deg_by_theta": policy_deg,
        "rollout_distance_m": float(result.rollout_x_m[-1]) if len(result.rollout_x_m) else 0.0,
        "wall_time_s": result.wall_time_s,
        "sim_time_s": result.sim_time_s,
        "realtime_factor": result.realtime_factor,
    }


def write_q_table_csv(path: Path, q: np.ndarray) -> Path:
    """Table 3 layout: columns = current θ, rows = next θ; fixed precision (and no "-0.0000")
    so the same Q-table always gives the same bytes."""
    table = q_table_layout(q)
    header = ["next_theta_deg \\ current_theta_deg", *[str(int(t)) for t in THETA_DEG]]
    rows = [
        [str(int(t)), *[f"{round(float(v), 4) + 0.0:.4f}" for v in row]]
        for t, row in zip(THETA_DEG, table, strict=True)
    ]
    return write_csv(path, header, rows)


def plot_q_table(path: Path, q: np.ndarray, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = q_table_layout(q)
    fig, ax = plt.subplots(figsize=(7.5, 6.2))
    limit = float(np.abs(table).max()) or 1.0
    image = ax.imshow(table, cmap="RdBu", vmin=-limit, vmax=limit, origin="upper")
    ticks = np.arange(len(THETA_DEG))
    ax.set_xticks(ticks, [str(int(t)) for t in THETA_DEG], rotation=90)
    ax.set_yticks(ticks, [str(int(t)) for t in THETA_DEG])
    ax.set_xlabel("current θ (deg)")
    ax.set_ylabel("next θ (deg)")
    for row, col in zip(*np.nonzero(table), strict=True):
        ax.text(col, row, f"{table[row, col]:.0f}", ha="center", va="center", fontsize=6)
    fig.colorbar(image, ax=ax, label="Q(s, a)")
    ax.set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_learning_curve(path: Path, result: PaperResult) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    episodes = [h.episode for h in result.history]
    fig, (ax_reward, ax_distance) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    ax_reward.plot(episodes, [h.total_reward for h in result.history], marker=".", lw=1)
    ax_reward.set_ylabel("episode return")
    epsilon_axis = ax_reward.twinx()
    epsilon_axis.plot(episodes, [h.epsilon for h in result.history], color="0.6", lw=1, ls="--")
    epsilon_axis.set_ylabel("epsilon (dashed)")
    ax_distance.plot(episodes, [h.distance_m for h in result.history], marker=".", lw=1, color="C2")
    ax_distance.axhline(0.0, color="0.5", lw=0.8)
    ax_distance.set_ylabel("torso x advance (m)")
    ax_distance.set_xlabel("episode (0 = the scheduled sweep)")
    ax_reward.set_title(f"Q-learning of θ, seed {result.seed}")
    fig.tight_layout()
    return save_figure(fig, path)


def write_outputs(out: Path, result: PaperResult, qlearning: QLearningConfig, config: PaperConfig):
    from firebot.report import html_table, image, write_report

    results = results_dict(result, qlearning)
    write_json(out / "results.json", results)
    write_q_table_csv(out / "q_table.csv", result.q)
    plot_q_table(
        out / "q_table.png",
        result.q,
        f"Q-table (Table 3 layout), gamma={qlearning.gamma}, seed {result.seed}",
    )
    plot_learning_curve(out / "learning_curve.png", result)
    table = q_table_layout(result.q)
    settings = resolved_config(result.seed, qlearning, config)
    summary = html_table(
        ["quantity", "value"],
        [
            ["learned cycle (deg)", " / ".join(str(t) for t in result.learned_cycle_deg)],
            ["forward speed (m/s)", result.forward_speed_m_s],
            ["body lengths per s", result.body_lengths_per_s],
            ["gamma", qlearning.gamma],
            ["seed", result.seed],
            ["episodes (+ sweep)", qlearning.episodes],
            ["wall time (s)", result.wall_time_s],
            ["real-time factor", result.realtime_factor],
        ],
    )
    q_html = html_table(
        ["next \\ current", *[str(int(t)) for t in THETA_DEG]],
        [[str(int(t)), *[float(v) for v in row]] for t, row in zip(THETA_DEG, table, strict=True)],
    )
    write_report(
        out / "report.html",
        f"firebot gait paper (seed {result.seed}, gamma {qlearning.gamma})",
        [
            ("Result", summary),
            ("Q-table in the paper's Table 3 layout", image("q_table.png", "Q-table") + q_html),
            ("Learning curve", image("learning_curve.png", "learning curve")),
            ("Settings", "<pre>" + html.escape(json.dumps(settings, indent=2)) + "</pre>"),
        ],
    )
    return results
