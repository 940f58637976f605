"""Benchmark of the paper's gait experiment (`firebot gait paper`).

Prints:
* the baseline: the bare simulator's real-time factor (standing robot, ``mj_step`` only),
* the whole command ``firebot gait paper --seed 0`` run as a subprocess (imports, learning,
  evaluation, files): wall time and peak RSS (``resource.getrusage(RUSAGE_CHILDREN)``), against
  the issue's budget of 60 s and 1 GB,
* the real-time factor of the simulator inside the experiment and its ratio to the baseline,
* with ``--seeds``: seeds 0-4 at the default gamma and at gamma 0.1, as a Markdown table.

Usage: ``python benchmarks/bench_gait_paper.py [--seeds] [--episodes N]``
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BUDGET_S = 60.0
BUDGET_BYTES = 1 << 30


def bare_simulator_rtf(seconds: float = 10.0) -> float:
    """Simulated seconds per wall second of the standing hexapod, physics only."""
    from firebot.sim.physics import HexapodPhysics

    physics = HexapodPhysics()
    n = round(seconds / physics.timestep)
    start = time.perf_counter()
    physics.step(physics.standing, n)
    return seconds / (time.perf_counter() - start)


def run_command(out: Path, seed: int, gamma: float | None, episodes: int | None) -> dict:
    command = [
        sys.executable,
        "-m",
        "firebot.cli",
        "gait",
        "paper",
        "--seed",
        str(seed),
        "--out",
        str(out),
    ]
    if gamma is not None:
        command += ["--gamma", str(gamma)]
    if episodes is not None:
        command += ["--episodes", str(episodes)]
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    results = json.loads((out / "results.json").read_text())
    results["command_wall_s"] = wall
    return results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", action="store_true", help="also run seeds 0-4 at two gammas")
    parser.add_argument("--episodes", type=int, default=None, help="override --episodes")
    args = parser.parse_args()

    baseline = bare_simulator_rtf()
    print(f"baseline: bare simulator real-time factor {baseline:.1f}x (standing, mj_step only)")

    with tempfile.TemporaryDirectory() as tmp:
        results = run_command(Path(tmp) / "seed0", 0, None, args.episodes)
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024  # KiB on Linux
    rtf = results["realtime_factor"]
    print(
        f"firebot gait paper --seed 0: {results['command_wall_s']:.1f} s wall "
        f"(budget {BUDGET_S:.0f} s: {'OK' if results['command_wall_s'] < BUDGET_S else 'OVER'}), "
        f"experiment core {results['wall_time_s']:.1f} s, peak RSS {peak / 2**20:.0f} MiB "
        f"(budget 1024 MiB: {'OK' if peak < BUDGET_BYTES else 'OVER'})"
    )
    print(
        f"simulator inside the experiment: {results['sim_time_s']:.0f} s simulated, real-time "
        f"factor {rtf:.1f}x = {rtf / baseline:.2f} x the bare simulator"
    )
    print(
        f"learned cycle {results['learned_cycle']} deg, {results['forward_speed_m_s']:.3f} m/s "
        f"({results['body_lengths_per_s']:.2f} body lengths/s)"
    )

    if args.seeds:
        print(
            "\n| seed | gamma | learned cycle (deg) | forward speed (m/s) | body lengths/s | wall (s) |"
        )
        print("|---|---|---|---|---|---|")
        with tempfile.TemporaryDirectory() as tmp:
            for gamma in (0.9, 0.1):
                for seed in range(5):
                    r = run_command(Path(tmp) / f"s{seed}g{gamma}", seed, gamma, args.episodes)
                    cycle = " / ".join(str(t) for t in r["learned_cycle"])
                    print(
                        f"| {seed} | {gamma} | {cycle} | {r['forward_speed_m_s']:.3f} | "
                        f"{r['body_lengths_per_s']:.2f} | {r['wall_time_s']:.1f} |",
                        flush=True,
                    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
