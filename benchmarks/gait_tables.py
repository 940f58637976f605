"""The gait comparison and recovery tables of benchmarks/RESULTS.md, over seeds 0-4.

Per seed: learn a whole-body gait (``firebot gait learn`` defaults), measure it and the four
presets; then strand a copy of the learned policy with each fault and re-learn online
(``firebot gait recover``). Per-seed results are saved as JSON in ``--out`` (a finished seed is
skipped on a rerun), and the tables are printed as Markdown (mean ± std over seeds).

    python benchmarks/gait_tables.py --out runs/gait_tables [--faults dead-leg:R2 obstacle ...]
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from pathlib import Path

import numpy as np

from firebot._io import prepare_out_dir, save_npz, write_json
from firebot.locomotion.gaits.cli import _summary, learn_gait, recover_run
from firebot.locomotion.gaits.generator import GaitParams, pattern_label
from firebot.locomotion.gaits.metrics import json_safe
from firebot.locomotion.gaits.recovery import RelearnConfig
from firebot.locomotion.gaits.walker import MeasureConfig
from firebot.locomotion.gaits.whole_body import PatternQConfig, PatternQLearner

GAITS = ("learned", "tripod", "bipod", "ripple", "wave")
COLUMNS = (
    ("forward_speed_m_s", "speed m/s", 3),
    ("min_stability_margin_m", "min margin m", 3),
    ("mean_stability_margin_m", "mean margin m", 3),
    ("cost_of_transport", "CoT", 2),
    ("max_tilt_deg", "max tilt °", 1),
    ("mean_foot_slip_m_s", "slip m/s", 3),
)
RECOVERY_COLUMNS = (
    ("detect_time_s", "detect s", 1),
    ("recover_time_s", "recover s", 0),
    ("speed_intact_m_s", "intact m/s", 3),
    ("speed_fault_no_relearn_m_s", "unchanged m/s", 3),
    ("speed_relearned_m_s", "re-learned m/s", 3),
    ("relearned_fraction_of_intact", "re-learned / intact", 2),
    ("relearned_over_no_relearn", "re-learned / unchanged", 2),
)


def _learn(seed: int, out: Path) -> tuple[dict, object, float]:
    params, q_config, measure = GaitParams(), PatternQConfig(), MeasureConfig()
    start = time.perf_counter()
    run = learn_gait(seed, params, q_config, measure, show_progress=False)
    learner = run["learner"]
    save_npz(
        out / f"seed_{seed}_learner.npz",
        q=learner.q,
        visits=learner.visits,
        reward_sum=learner.reward_sum,
        terminal_count=learner.terminal_count,
        weight_sum=learner.weight_sum,
    )
    return run, learner, time.perf_counter() - start


def _load_learner(seed: int, out: Path):
    path = out / f"seed_{seed}_learner.npz"
    if not path.exists():
        return None
    learner = PatternQLearner(PatternQConfig(), np.random.default_rng(seed))
    with np.load(path) as z:
        for key in ("q", "visits", "reward_sum", "terminal_count", "weight_sum"):
            setattr(learner, key, z[key].copy())
    return learner


def run_seed(seed: int, faults: list[str], out: Path) -> dict:
    """One seed's results; a finished seed is read back, missing faults are added to it."""
    path = out / f"seed_{seed}.json"
    params, measure = GaitParams(), MeasureConfig()
    if path.exists():
        result = json.loads(path.read_text())
        learner = _load_learner(seed, out)
        cycle = None
    else:
        run, learner, learn_wall = _learn(seed, out)
        cycle = run["cycle"]
        result = {
            "seed": seed,
            "learn_wall_time_s": learn_wall,
            "learned_cycle": [pattern_label(p) for p in run["cycle"]],
            "gaits": {
                "learned": _summary(run["learned"]),
                **{k: _summary(v) for k, v in run["references"].items()},
            },
            "learned_full": run["learned"],
            "recovery": {},
        }
    missing = [f for f in faults if f not in result["recovery"]]
    if missing and learner is None:  # an older run without the saved learner: learn again
        run, learner, _ = _learn(seed, out)
        cycle = run["cycle"]
        result["learned_full"] = run["learned"]
    if missing and cycle is None:
        cycle = learner.greedy_cycle()
    for fault in missing:
        rng = np.random.default_rng([seed, sum(map(ord, fault))])
        fault_learner = copy.deepcopy(learner)
        fault_learner.rng = rng
        t0 = time.perf_counter()
        res, _, _ = recover_run(
            fault,
            seed,
            params,
            fault_learner,
            result["learned_full"],
            cycle,
            RelearnConfig(),
            measure,
            rng,
        )
        res["wall_time_s"] = time.perf_counter() - t0
        result["recovery"][fault] = json_safe(res)
        write_json(path, json_safe(result))  # checkpoint after every fault
        print(
            f"seed {seed} {fault}: {res['speed_relearned_m_s']:.3f} m/s re-learned, "
            f"{res['speed_fault_no_relearn_m_s']:.3f} unchanged",
            flush=True,
        )
    write_json(path, json_safe(result))
    return json.loads(path.read_text())


def _fmt(values: list, digits: int) -> str:
    vals = [v for v in values if v is not None]
    if not vals:
        return "n/a"
    missing = len(values) - len(vals)
    text = f"{np.mean(vals):.{digits}f} ± {np.std(vals):.{digits}f}"
    return text + (f" ({missing} n/a)" if missing else "")


def tables(results: list[dict], faults: list[str]) -> str:
    lines = [f"Seeds {', '.join(str(r['seed']) for r in results)} (mean ± std).", ""]
    lines.append("| gait | " + " | ".join(c[1] for c in COLUMNS) + " | falls |")
    lines.append("|---" * (len(COLUMNS) + 2) + "|")
    for gait in GAITS:
        cells = [_fmt([r["gaits"][gait][key] for r in results], d) for key, _, d in COLUMNS]
        falls = sum(bool(r["gaits"][gait]["fell"]) for r in results)
        lines.append(f"| {gait} | " + " | ".join(cells) + f" | {falls}/{len(results)} |")
    cycles = sorted({" → ".join(r["learned_cycle"]) for r in results})
    lines += ["", "Learned cycles: " + "; ".join(f"`{c}`" for c in cycles), ""]
    if faults:
        lines.append("| fault | " + " | ".join(c[1] for c in RECOVERY_COLUMNS) + " |")
        lines.append("|---" * (len(RECOVERY_COLUMNS) + 1) + "|")
        for fault in faults:
            cells = [
                _fmt([r["recovery"][fault][key] for r in results if fault in r["recovery"]], d)
                for key, _, d in RECOVERY_COLUMNS
            ]
            lines.append(f"| {fault} | " + " | ".join(cells) + " |")
    walls = [r["learn_wall_time_s"] for r in results]
    lines += ["", f"`gait learn` wall time per seed: {np.mean(walls):.0f} ± {np.std(walls):.0f} s."]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/gait_tables")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--faults", nargs="*", default=["dead-leg:R2"])
    args = parser.parse_args()
    out = prepare_out_dir(args.out)
    results = [run_seed(seed, args.faults, out) for seed in args.seeds]
    text = tables(results, args.faults)
    (out / "tables.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
