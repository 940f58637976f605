"""``firebot gait learn | reference | recover``: learned whole-body gaits, presets, re-learning.

Thin CLI over :mod:`firebot.locomotion.gaits.whole_body`, :mod:`~firebot.locomotion.gaits.walker` and
:mod:`~firebot.locomotion.gaits.recovery`: parse arguments, call the core, write files.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from firebot._io import prepare_out_dir, save_figure, save_npz, write_csv, write_json
from firebot.cli_options import (
    add_episodes,
    add_gamma,
    add_out,
    add_resume,
    add_seed,
    add_value,
)
from firebot.config import to_dict
from firebot.locomotion.gaits.generator import PRESETS, GaitParams, pattern_label, preset
from firebot.locomotion.gaits.metrics import json_safe
from firebot.locomotion.gaits.recovery import (
    RecoveryLog,
    RelearnConfig,
    StuckMonitor,
    StuckMonitorConfig,
    walk_and_recover,
)
from firebot.locomotion.gaits.terrain import (
    build_physics,
    kill_leg,
    parse_fault,
    restore_leg,
    start_height,
)
from firebot.locomotion.gaits.walker import (
    MeasureConfig,
    Walker,
    WalkerConfig,
    measure_pattern_cycle,
    measure_preset,
)
from firebot.locomotion.gaits.whole_body import (
    STANDING_PATTERN,
    PatternQConfig,
    learn_patterns,
    load_checkpoint,
    save_checkpoint,
)
from firebot.report import html_table, image, write_report
from firebot.seeding import set_seed
from firebot.sim.model import LEG_NAMES

SUMMARY_KEYS = (
    "forward_speed_m_s",
    "body_lengths_per_s",
    "min_stability_margin_m",
    "mean_stability_margin_m",
    "cost_of_transport",
    "max_tilt_deg",
    "height_std_m",
    "mean_foot_slip_m_s",
    "fell",
)


# ---------------------------------------------------------------------- figures
def plot_gait_diagram(
    contacts: np.ndarray,
    time_s: np.ndarray,
    title: str,
    path: Path,
    commanded: np.ndarray | None = None,
    step_s: float | None = None,
) -> None:
    """Legs × time: black = foot in contact (simulation), optional commanded stance overlay."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 2.8))
    t0 = float(time_s[0])
    extent = (0.0, float(time_s[-1] - t0), len(LEG_NAMES) - 0.5, -0.5)
    ax.imshow(
        np.asarray(contacts, float).T,
        aspect="auto",
        cmap="Greys",
        vmin=0,
        vmax=1,
        extent=extent,
        interpolation="nearest",
    )
    if commanded is not None and step_s is not None:
        for k, mask in enumerate(np.asarray(commanded, bool)):
            for leg in np.flatnonzero(mask):
                ax.plot(
                    [k * step_s, (k + 1) * step_s],
                    [leg + 0.38, leg + 0.38],
                    color="tab:orange",
                    lw=2,
                )
    ax.set_yticks(range(len(LEG_NAMES)), LEG_NAMES)
    ax.set_xlabel(
        "time, s (black: foot in contact in the simulation"
        + ("; orange: commanded stance)" if commanded is not None else ")")
    )
    ax.set_title(title)
    fig.tight_layout()
    save_figure(fig, path)


def plot_learning_curve(returns: list[float], progress: list[float], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(returns, label="episode return")
    ax.set_xlabel("episode")
    ax.set_ylabel("return")
    ax2 = ax.twinx()
    ax2.plot(progress, color="tab:green", alpha=0.6, label="forward progress, m")
    ax2.set_ylabel("progress per episode, m")
    ax.set_title("whole-body Q-learning over support patterns")
    fig.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def plot_speed_margin(rows: dict[str, dict], path: Path) -> None:
    """Speed vs minimum static margin of every measured gait (the speed-stability plane)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4))
    for name, m in rows.items():
        marker = "*" if name == "learned" else "o"
        ax.scatter(
            m["min_stability_margin_m"],
            m["forward_speed_m_s"],
            marker=marker,
            s=140 if name == "learned" else 50,
        )
        ax.annotate(
            name,
            (m["min_stability_margin_m"], m["forward_speed_m_s"]),
            textcoords="offset points",
            xytext=(5, 4),
        )
    ax.axvline(0.0, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("minimum static stability margin, m")
    ax.set_ylabel("forward speed, m/s")
    ax.set_title("speed vs stability (simulation)")
    fig.tight_layout()
    save_figure(fig, path)


# ---------------------------------------------------------------------- shared pieces
def _params(args: argparse.Namespace) -> GaitParams:
    return GaitParams(
        stride_m=args.stride, step_height_m=args.step_height, swing_time_s=args.swing_time
    )


def _summary(metrics: dict) -> dict:
    return {k: metrics[k] for k in SUMMARY_KEYS}


def _progress_bar(total: int, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, disable=not sys.stderr.isatty())


def _add_seed_out_episodes(p: argparse.ArgumentParser, episodes_help: str) -> None:
    episodes = PatternQConfig().episodes
    add_seed(p)
    add_out(p)
    add_episodes(p, episodes, episodes_help)


def _add_gait_limits(p: argparse.ArgumentParser) -> None:
    defaults = GaitParams()
    add_value(p, "--stride", defaults.stride_m, "foot stroke per stance, m")
    add_value(p, "--step-height", defaults.step_height_m, "swing clearance, m")
    add_value(p, "--swing-time", defaults.swing_time_s, "swing duration, s")
    add_value(p, "--measure-s", MeasureConfig().duration_s, "measurement window per gait, s")


def learn_gait(
    seed: int,
    params: GaitParams,
    q_config: PatternQConfig,
    measure: MeasureConfig,
    walker: Walker | None = None,
    show_progress: bool = True,
    checkpoint_path: Path | None = None,
    resume: bool = False,
):
    """Learn a pattern policy, measure it and every preset; returns a dict of everything.

    With ``checkpoint_path`` the learner is saved atomically after every episode; ``resume``
    continues from that file."""
    rng = set_seed(seed)
    walker = walker if walker is not None else Walker(params=params)
    learner = log = None
    if resume:
        if checkpoint_path is None or not Path(checkpoint_path).exists():
            raise FileNotFoundError(f"--resume: no checkpoint at {checkpoint_path}")
        learner, log = load_checkpoint(checkpoint_path, q_config)
        rng = learner.rng
    done = len(log.episode_return) if log is not None else 0
    bar = _progress_bar(q_config.episodes, f"gait learn seed {seed}") if show_progress else None
    if bar is not None:
        bar.update(done)
    save = None
    if checkpoint_path is not None:

        def save(_episode, lrn, lg):
            save_checkpoint(checkpoint_path, lrn, lg)

    learner, log = learn_patterns(
        walker,
        q_config,
        rng,
        learner=learner,
        log=log,
        progress=(lambda _e: bar.update(1)) if bar else None,
        checkpoint=save,
    )
    if bar is not None:
        bar.close()
    cycle = learner.greedy_cycle(STANDING_PATTERN)
    learned, trace, commanded = measure_pattern_cycle(walker, cycle, measure)
    references = {}
    for name in ("tripod", "bipod", "ripple", "wave"):
        references[name], _ = measure_preset(walker, preset(name), measure)
    return {
        "learner": learner,
        "log": log,
        "cycle": cycle,
        "learned": learned,
        "learned_trace": trace,
        "commanded": commanded,
        "references": references,
        "walker": walker,
    }


# ---------------------------------------------------------------------- commands
def _cmd_learn(args: argparse.Namespace) -> int:
    out = prepare_out_dir(args.out)
    params = _params(args)
    q_config = PatternQConfig(
        episodes=args.episodes, steps_per_episode=args.steps_per_episode, gamma=args.gamma
    )
    measure = MeasureConfig(duration_s=args.measure_s)
    start = time.perf_counter()
    run = learn_gait(
        args.seed,
        params,
        q_config,
        measure,
        checkpoint_path=out / "checkpoint.npz",
        resume=args.resume,
    )
    wall = time.perf_counter() - start
    learner, log, cycle = run["learner"], run["log"], run["cycle"]
    learned = {**_summary(run["learned"]), "cycle": [pattern_label(p) for p in cycle]}
    references = {k: _summary(v) for k, v in run["references"].items()}
    results = {
        "learned": learned,
        "references": references,
        "seed": args.seed,
        "wall_time_s": wall,
        "learning_sim_time_s": float(sum(log.episode_sim_time_s)),
    }
    write_json(out / "results.json", json_safe(results))
    write_json(
        out / "config.json",
        {
            "seed": args.seed,
            "gait": to_dict(params),
            "q_learning": to_dict(q_config),
            "measure": to_dict(measure),
        },
    )
    write_json(
        out / "learned_gait.json",
        {
            "cycle_patterns": cycle,
            "cycle_stance_legs": [pattern_label(p) for p in cycle],
            "start_pattern": STANDING_PATTERN,
            "pattern_bits": "bit i = LEG_NAMES[i] in stance",
            "leg_names": list(LEG_NAMES),
            "step_time_s": params.swing_time_s,
        },
    )
    save_npz(out / "q_table.npz", q=learner.q, visits=learner.visits)
    write_json(
        out / "q_table.json",
        {
            "seed": args.seed,
            "shape": [64, 64],
            "rows": "current support pattern",
            "cols": "next pattern",
            "config": to_dict(q_config),
        },
    )
    write_csv(
        out / "learning_curve.csv",
        ["episode", "return", "progress_m", "fell"],
        [
            [i, r, p, int(f)]
            for i, (r, p, f) in enumerate(
                zip(log.episode_return, log.episode_progress_m, log.episode_fell, strict=True)
            )
        ],
    )
    table = [["learned", *[learned[k] for k in SUMMARY_KEYS]]] + [
        [name, *[m[k] for k in SUMMARY_KEYS]] for name, m in references.items()
    ]
    write_csv(out / "comparison.csv", ["gait", *SUMMARY_KEYS], table)
    plot_learning_curve(log.episode_return, log.episode_progress_m, out / "learning_curve.png")
    trace = run["learned_trace"]
    plot_gait_diagram(
        trace.foot_contacts,
        trace.time,
        "learned gait: " + " → ".join(learned["cycle"]),
        out / "gait_diagram.png",
    )
    plot_speed_margin({"learned": learned, **references}, out / "speed_margin.png")
    write_report(
        out / "report.html",
        f"firebot gait learn (seed {args.seed})",
        [
            (
                "Comparison (same stride, swing time, robot)",
                html_table(["gait", *SUMMARY_KEYS], table),
            ),
            ("Learned gait diagram", image("gait_diagram.png")),
            ("Learning curve", image("learning_curve.png")),
            ("Speed vs stability", image("speed_margin.png")),
        ],
    )
    print(
        f"learned cycle {' → '.join(learned['cycle'])}: "
        f"{learned['forward_speed_m_s']:.3f} m/s, min margin "
        f"{learned['min_stability_margin_m']:.3f} m (tripod "
        f"{references['tripod']['forward_speed_m_s']:.3f} m/s); wrote {out} in {wall:.0f} s"
    )
    return 0


def _cmd_reference(args: argparse.Namespace) -> int:
    pattern = preset(args.gait)
    out = prepare_out_dir(args.out)
    params = GaitParams(
        stride_m=-args.stride if args.backwards else args.stride,
        step_height_m=args.step_height,
        swing_time_s=args.swing_time,
        yaw_rate_rad_s=args.yaw_rate,
    )
    measure = MeasureConfig(duration_s=args.measure_s)
    walker = Walker(params=params)
    metrics, trace = measure_preset(walker, pattern, measure)
    results = {
        **metrics,
        "gait": args.gait,
        "ideal_speed_m_s": pattern.ideal_speed(params) * (-1 if args.backwards else 1),
        "duty_factor": pattern.duty_factor,
        "cycle_time_s": pattern.cycle_time(params),
    }
    write_json(out / "results.json", json_safe(results))
    write_json(
        out / "config.json",
        {"gait": args.gait, "params": to_dict(params), "measure": to_dict(measure)},
    )
    plot_gait_diagram(
        trace.foot_contacts,
        trace.time,
        f"{args.gait} (duty {pattern.duty_factor:.2f})",
        out / "gait_diagram.png",
    )
    print(
        f"{args.gait}: {metrics['forward_speed_m_s']:.3f} m/s, min margin "
        f"{metrics['min_stability_margin_m']:.3f} m, CoT {metrics['cost_of_transport']:.2f}; "
        f"wrote {out}"
    )
    return 0


def plot_recovery(log: RecoveryLog, path: Path, fault: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3.5))
    t, x = np.asarray(log.time_s), np.asarray(log.x_m)
    colors = {
        "intact": "tab:blue",
        "fault": "tab:red",
        "explore": "tab:orange",
        "probe": "tab:green",
    }
    phases = np.asarray(log.phase)
    for phase, color in colors.items():
        sel = phases == phase
        if sel.any():
            ax.scatter(t[sel], x[sel], s=4, color=color, label=phase)
    for value, label in (
        (log.fault_time_s, "fault"),
        (log.detect_time_s, "detected"),
        (log.resume_time_s, "resumed"),
    ):
        if value is not None:
            ax.axvline(value, color="grey", ls="--", lw=0.8)
            ax.annotate(
                label, (value, float(x.max()) if len(x) else 0.0), rotation=90, fontsize=8, va="top"
            )
    ax.set_xlabel("simulated time, s")
    ax.set_ylabel("forward progress (odometer), m")
    ax.set_title(f"stranded ({fault}) → detected → re-learned online")
    ax.legend(fontsize=8, markerscale=3)
    fig.tight_layout()
    save_figure(fig, path)


def recover_run(
    fault_text: str,
    seed: int,
    params: GaitParams,
    learner,
    intact: dict,
    cycle: list[int],
    relearn: RelearnConfig,
    measure: MeasureConfig,
    rng: np.random.Generator,
) -> tuple[dict, RecoveryLog, object]:
    """Strand an intact-trained ``learner`` with a fault, detect, re-learn; measure all three
    speeds. ``learner`` is updated in place. Returns (results, log, re-learned gait trace)."""
    fault = parse_fault(fault_text)
    # The faulted robot, the unchanged gait.
    physics = build_physics(fault)
    walker = Walker(
        physics, params=params, config=WalkerConfig(start_z_offset_m=start_height(fault))
    )
    saved = kill_leg(physics.model, fault.leg) if fault.kind == "dead-leg" else None
    no_relearn, _, _ = measure_pattern_cycle(walker, cycle, measure)
    if saved is not None:
        restore_leg(physics.model, fault.leg, saved)
    # Walk online: fault, detection, re-learning.
    monitor = StuckMonitor(intact["forward_speed_m_s"])
    inject = (lambda: kill_leg(physics.model, fault.leg)) if fault.kind == "dead-leg" else None
    log = walk_and_recover(
        walker,
        learner,
        monitor,
        STANDING_PATTERN,
        inject,
        fault_after_s=6.0 if fault.kind == "dead-leg" else 0.0,
        config=relearn,
        rng=rng,
        terrain_fault=fault.is_terrain,
    )
    if fault.is_terrain:
        # The terrain fault starts when the front feet (~0.26 m ahead of the torso) reach it.
        reached = [
            t for t, x in zip(log.time_s, log.x_m, strict=True) if x + 0.26 >= fault.start_x_m
        ]
        log.fault_time_s = reached[0] if reached else None
    # The re-learned gait on the faulted robot.
    new_cycle = learner.greedy_cycle(log.final_state)
    relearned, trace, _ = measure_pattern_cycle(
        walker, new_cycle, measure, step_height_m=log.final_step_height_m
    )

    def since(a, b):
        return None if a is None or b is None else float(a - b)

    speed_intact = intact["forward_speed_m_s"]
    speed_fault = no_relearn["forward_speed_m_s"]
    results = {
        "fault": fault_text,
        "seed": seed,
        "detect_time_s": since(log.detect_time_s, log.fault_time_s),
        "recover_time_s": since(log.resume_time_s, log.detect_time_s),
        "speed_intact_m_s": speed_intact,
        "speed_fault_no_relearn_m_s": speed_fault,
        "speed_relearned_m_s": relearned["forward_speed_m_s"],
        "relearned_fraction_of_intact": relearned["forward_speed_m_s"] / speed_intact,
        "relearned_over_no_relearn": relearned["forward_speed_m_s"] / speed_fault
        if speed_fault > 0
        else None,
        "intact_cycle": [pattern_label(p) for p in cycle],
        "relearned_cycle": [pattern_label(p) for p in new_cycle],
        "relearned_step_height_m": log.final_step_height_m,
        "relearned": _summary(relearned),
        "no_relearn": _summary(no_relearn),
        "intact": _summary(intact),
        "falls_while_relearning": log.falls,
        "false_alarms_before_fault": log.false_alarms,
        "relearn_budget_s": relearn.budget_s,
    }
    return results, log, trace


def _cmd_recover(args: argparse.Namespace) -> int:
    parse_fault(args.fault)  # fail on a bad fault before any work
    out = prepare_out_dir(args.out)
    params = _params(args)
    q_config = PatternQConfig(episodes=args.episodes)
    relearn = RelearnConfig(budget_s=args.budget_s)
    measure = MeasureConfig(duration_s=args.measure_s)
    start = time.perf_counter()
    rng = set_seed(args.seed)
    # Learn on the intact robot on flat ground and measure the intact speed.
    flat = Walker(params=params)
    bar = _progress_bar(q_config.episodes, f"intact learning seed {args.seed}")
    learner, _ = learn_patterns(flat, q_config, rng, progress=lambda _e: bar.update(1))
    bar.close()
    cycle = learner.greedy_cycle(STANDING_PATTERN)
    intact, _, _ = measure_pattern_cycle(flat, cycle, measure)
    results, log, trace = recover_run(
        args.fault, args.seed, params, learner, intact, cycle, relearn, measure, rng
    )
    results["wall_time_s"] = time.perf_counter() - start
    monitor_config = StuckMonitorConfig()
    write_json(out / "results.json", json_safe(results))
    write_json(
        out / "config.json",
        {
            "seed": args.seed,
            "fault": args.fault,
            "gait": to_dict(params),
            "q_learning": to_dict(q_config),
            "relearn": to_dict(relearn),
            "monitor": to_dict(monitor_config),
            "measure": to_dict(measure),
        },
    )
    write_csv(
        out / "recovery_log.csv",
        ["time_s", "x_m", "phase"],
        zip(log.time_s, log.x_m, log.phase, strict=True),
    )
    save_npz(out / "q_table.npz", q=learner.q, visits=learner.visits)
    plot_gait_diagram(
        trace.foot_contacts,
        trace.time,
        "re-learned gait: " + " → ".join(results["relearned_cycle"]),
        out / "gait_diagram.png",
    )
    plot_recovery(log, out / "recovery.png", args.fault)
    rows = [
        [k, results[k]]
        for k in (
            "detect_time_s",
            "recover_time_s",
            "speed_intact_m_s",
            "speed_fault_no_relearn_m_s",
            "speed_relearned_m_s",
        )
    ]
    write_report(
        out / "report.html",
        f"firebot gait recover ({args.fault}, seed {args.seed})",
        [
            ("Recovery", html_table(["quantity", "value"], rows)),
            ("Progress over time", image("recovery.png")),
            ("Re-learned gait", image("gait_diagram.png")),
        ],
    )
    print(
        f"{args.fault}: intact {results['speed_intact_m_s']:.3f} m/s, unchanged gait "
        f"{results['speed_fault_no_relearn_m_s']:.3f} m/s, re-learned "
        f"{results['speed_relearned_m_s']:.3f} m/s; detected after "
        f"{results['detect_time_s']} s, recovered after {results['recover_time_s']} s; wrote {out}"
    )
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``learn``, ``reference`` and ``recover`` to the ``firebot gait`` group."""
    defaults = PatternQConfig()
    p = subparsers.add_parser("learn", help="learn a whole-body gait over the 64 support patterns")
    _add_seed_out_episodes(p, "learning episodes")
    add_value(p, "--steps-per-episode", defaults.steps_per_episode, "pattern steps per episode")
    add_gamma(p, defaults.gamma)
    add_resume(p, "OUT/checkpoint.npz (saved after every episode)")
    _add_gait_limits(p)
    p.set_defaults(func=_cmd_learn)

    p = subparsers.add_parser("reference", help="measure a preset gait in the simulation")
    p.add_argument("--gait", required=True, help=f"one of {', '.join(PRESETS)}")
    add_out(p)
    p.add_argument("--yaw-rate", type=float, default=0.0, help="turning rate, rad/s (default 0)")
    p.add_argument("--backwards", action="store_true", help="walk backwards")
    _add_gait_limits(p)
    p.set_defaults(func=_cmd_reference)

    p = subparsers.add_parser("recover", help="strand the robot, detect it, re-learn online")
    p.add_argument(
        "--fault", required=True, help="dead-leg:LEG (e.g. dead-leg:R2), obstacle, slippery or pit"
    )
    _add_seed_out_episodes(p, "intact learning episodes before the fault")
    add_value(
        p, "--budget-s", RelearnConfig().budget_s, "simulated time allowed for re-learning, s"
    )
    _add_gait_limits(p)
    p.set_defaults(func=_cmd_recover)
