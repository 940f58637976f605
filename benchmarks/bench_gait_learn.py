"""Benchmark: one seed of ``firebot gait learn`` (default budget) must take < 10 min here.

Prints the wall time, the peak memory, the simulator's real-time factor, and the ratio of the
wall time to a baseline measured in the same run: bare ``mj_step`` over the same simulated time
(so the ratio is the cost of the controller, IK, metrics and learning on top of the physics).
"""

from __future__ import annotations

import resource
import time

import mujoco

from firebot.locomotion.gaits.cli import learn_gait
from firebot.locomotion.gaits.generator import GaitParams, pattern_label
from firebot.locomotion.gaits.walker import MeasureConfig, Walker
from firebot.locomotion.gaits.whole_body import PatternQConfig
from firebot.sim.model import load_model, standing_targets

BUDGET_S = 600.0


def main() -> None:
    walker = Walker(params=GaitParams())
    start = time.perf_counter()
    run = learn_gait(
        0, GaitParams(), PatternQConfig(), MeasureConfig(), walker=walker, show_progress=False
    )
    wall = time.perf_counter() - start
    sim_time = sum(run["log"].episode_sim_time_s)
    total_sim = sim_time + 5 * (MeasureConfig().duration_s + 2.0)  # + the five measurements
    # Baseline: bare physics for the same simulated time, standing targets.
    model = load_model()
    data = mujoco.MjData(model)
    data.ctrl[:] = standing_targets()
    n_steps = int(total_sim / model.opt.timestep)
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, nstep=n_steps)
    baseline = time.perf_counter() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"gait learn, seed 0, {PatternQConfig().episodes} episodes: wall {wall:.1f} s "
        f"(budget {BUDGET_S:.0f} s) -> {'PASS' if wall < BUDGET_S else 'FAIL'}"
    )
    print(f"  simulated {total_sim:.0f} s, real-time factor {total_sim / wall:.1f}x")
    print(
        f"  baseline bare mj_step for the same simulated time: {baseline:.1f} s; "
        f"ratio learn / baseline = {wall / baseline:.1f}x"
    )
    print(
        f"  peak memory {peak_mb:.0f} MB; learned cycle "
        f"{' -> '.join(pattern_label(p) for p in run['cycle'])}, "
        f"{run['learned']['forward_speed_m_s']:.3f} m/s vs tripod "
        f"{run['references']['tripod']['forward_speed_m_s']:.3f} m/s"
    )


if __name__ == "__main__":
    main()
