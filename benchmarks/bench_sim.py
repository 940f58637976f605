"""Physics speed of the standing hexapod: steps/s and real-time factor, against raw ``mj_step``.

Baselines measured in the same run:
- ``mj_step loop``: plain ``mujoco.mj_step`` one step per Python call on the same model;
- ``no noslip``: the same model with ``noslip_iterations=0`` (what the no-creep solver costs).
Prints a table; ``--seconds`` sets the simulated time per case (default 10 s).
"""

from __future__ import annotations

import argparse
import resource
import time

import mujoco

from firebot.sim.model import load_model, load_model_from_string, model_xml
from firebot.sim.physics import HexapodPhysics


def _time_physics(physics: HexapodPhysics, sim_seconds: float, substeps: int) -> float:
    physics.reset()
    n_calls = round(sim_seconds / physics.timestep / substeps)
    start = time.perf_counter()
    for _ in range(n_calls):
        physics.step(physics.standing, substeps)
    return time.perf_counter() - start


def _time_raw(model: mujoco.MjModel, sim_seconds: float) -> float:
    physics = HexapodPhysics(model)  # only for the initial standing state
    data = physics.data
    n_steps = round(sim_seconds / model.opt.timestep)
    start = time.perf_counter()
    for _ in range(n_steps):
        mujoco.mj_step(model, data)
    return time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per case")
    args = parser.parse_args()
    if not args.seconds > 0:
        parser.error("--seconds must be > 0")

    model = load_model()
    no_noslip = load_model_from_string(
        model_xml().replace(' noslip_iterations="3"', ' noslip_iterations="0"')
    )
    n_steps = round(args.seconds / model.opt.timestep)
    cases = [
        ("mj_step loop (baseline)", _time_raw(model, args.seconds)),
        (
            "HexapodPhysics.step, 1 substep/call",
            _time_physics(HexapodPhysics(model), args.seconds, 1),
        ),
        (
            "HexapodPhysics.step, 10 substeps/call",
            _time_physics(HexapodPhysics(model), args.seconds, 10),
        ),
        ("no noslip, 10 substeps/call", _time_physics(HexapodPhysics(no_noslip), args.seconds, 10)),
    ]
    baseline = cases[0][1]
    print(
        f"standing hexapod, {args.seconds:g} s simulated = {n_steps} steps of {model.opt.timestep} s"
    )
    print(f"{'case':40s} {'steps/s':>10s} {'real-time x':>12s} {'time vs baseline':>17s}")
    for name, wall in cases:
        print(
            f"{name:40s} {n_steps / wall:10.0f} {args.seconds / wall:12.1f} {wall / baseline:17.2f}"
        )
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory (max RSS): {peak_mb:.0f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
