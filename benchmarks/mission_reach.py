"""What the heat keep-out allows (issue 13): for each building of a seed range, which survivors
any robot keeping 1 m from heat above 100 °C could see (``firebot.mission.reach``, from the
ground truth; no mission is run).

A building holding a survivor out of reach cannot be counted exactly by any robot that keeps the
rule, so a sweep's "exact in N of M" is read against this ceiling. The test is generous (walls
only block the view, 5 m sight; furniture and smoke are ignored), so "out of reach" is safe and
"within reach" may still be out of a real camera's view.

    python benchmarks/mission_reach.py --seeds 0-259 --out runs/reach [--sight 3.0]

Writes ``reach.csv`` (one row per survivor) and ``buildings.csv`` (one per seed); prints, per
block of ten seeds, the buildings with a survivor out of reach.
"""

from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", default="0-9", help="0-9, 0,3,5 or 0-2,7 (default 0-9)")
    parser.add_argument("--out", required=True)
    parser.add_argument("--sight", type=float, default=None,
                        help="sight range, m (default ReachConfig's 5 m)")  # fmt: skip
    args = parser.parse_args(argv)

    from tqdm import tqdm

    from firebot._io import prepare_out_dir, write_csv, write_json
    from firebot.mission.cli import parse_seeds
    from firebot.mission.reach import ReachConfig, survivors_within_reach
    from firebot.sim.building import BuildingConfig
    from firebot.sim.building.layout import generate_layout

    seeds = parse_seeds(args.seeds)
    config = ReachConfig() if args.sight is None else ReachConfig(sight_range_m=args.sight)
    survivors, buildings = [], []
    for seed in tqdm(seeds, desc="buildings", unit="seed"):
        reach = survivors_within_reach(generate_layout(BuildingConfig(seed=seed)), config)
        survivors += [
            [seed, r["name"], r["room"], r["within_reach"], r["seen_from_m"]] for r in reach
        ]
        out_of_reach = [r["name"] for r in reach if not r["within_reach"]]
        buildings.append([seed, len(reach), len(reach) - len(out_of_reach), " ".join(out_of_reach)])
    out = prepare_out_dir(args.out)
    write_csv(
        out / "reach.csv", ["seed", "survivor", "room", "within_reach", "seen_from_m"], survivors
    )
    write_csv(
        out / "buildings.csv", ["seed", "survivors", "within_reach", "out_of_reach"], buildings
    )
    write_json(out / "config.json", {"seeds": args.seeds, **config.__dict__})
    closed = [b for b in buildings if b[2] < b[1]]
    print(f"{len(closed)} of {len(buildings)} buildings hold a survivor out of reach of the keep-out "
          f"({sum(b[1] - b[2] for b in buildings)} of {sum(b[1] for b in buildings)} survivors; "
          f"sight {config.sight_range_m:g} m):")  # fmt: skip
    for block in sorted({b[0] // 10 for b in buildings}):
        rows = [b for b in buildings if b[0] // 10 == block]
        shut = [f"{b[0]} ({b[3]})" for b in rows if b[2] < b[1]]
        print(f"  seeds {rows[0][0]}-{rows[-1][0]}: best possible exact {len(rows) - len(shut)} of "
              f"{len(rows)}" + (f"; out of reach: {', '.join(shut)}" if shut else ""))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
