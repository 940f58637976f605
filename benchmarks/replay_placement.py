"""Replay where survivors are placed, offline, on a sweep's ``tracks.json`` files.

``Track.position`` (``firebot.mission.perception``) turns a track's sightings into the reported
position. Every mission writes its tracks with each observation's cue, kind, position, extent,
head-blob size, whether the view's edge cut it and where the camera stood: everything the
placement reads. This script rebuilds the reported tracks under the code on the path and
measures each against the truth in ``results.json``, so a placement rule can be judged on
a whole sweep in seconds instead of re-running it (a changed position can still change a later
path, so a rule that wins here must still be swept).

    python benchmarks/replay_placement.py runs/sweep [runs/other ...] [--csv out.csv]

Prints one line per reported survivor whose position moved or lies over 0.5 m off, then the
totals; ``--csv`` writes every reported track.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from firebot.mission.perception import Track
from firebot.mission.report import HIT_RADIUS_M, match_survivors


def replay_mission(folder: Path) -> list[dict]:
    """One row per reported survivor track of a mission folder: recorded and replayed position,
    each one's error to the nearest true survivor (head or torso), m."""
    results = json.loads((folder / "results.json").read_text())
    records = [t for t in json.loads((folder / "tracks.json").read_text()) if t.get("survivor")]
    truth = results["survivor_positions_true"]
    recorded = [np.asarray(t["position"], float) for t in records]
    replayed = [Track.from_record(t).position for t in records]
    rows = []
    for t, old, new, m_old, m_new in zip(records, recorded, replayed, match_survivors(recorded, truth),
                                         match_survivors(replayed, truth), strict=True):  # fmt: skip
        rows.append({"mission": str(folder), "seed": results["seed"], "track": t["id"],
                     "true": m_new["true"], "recorded": np.round(old, 3).tolist(),
                     "replayed": np.round(new, 3).tolist(), "recorded_error_m": m_old["error_m"],
                     "replayed_error_m": m_new["error_m"], "replayed_hit": m_new["hit"],
                     "moved_m": round(float(np.linalg.norm(new - old)), 3)})  # fmt: skip
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sweeps", nargs="+", type=Path, help="sweep folders (seed_*/tracks.json)")
    parser.add_argument("--csv", type=Path, help="write every reported track here")
    args = parser.parse_args(argv)
    folders = []
    for sweep in args.sweeps:
        if not sweep.is_dir():
            parser.error(f"{sweep}: not a folder")
        found = sorted(p.parent for p in sweep.glob("seed_*/tracks.json") if (p.parent / "results.json").exists())
        if not found:
            parser.error(f"{sweep}: no seed_*/tracks.json with results.json beside it (a sweep's output?)")
        folders += found
    rows = [row for folder in folders for row in replay_mission(folder)]
    for r in rows:
        if r["moved_m"] > 0.001 or not r["replayed_hit"]:
            print(f"seed {r['seed']:>3} track {r['track']:>3} ({r['true']}): recorded "
                  f"{r['recorded_error_m']} m, replayed {r['replayed_error_m']} m (moved {r['moved_m']} m)")
    errors = np.array([r["replayed_error_m"] for r in rows if r["replayed_error_m"] is not None])
    off = sum(1 for r in rows if not r["replayed_hit"])
    print(f"{len(rows)} reported survivors in {len(folders)} missions: {off} over {HIT_RADIUS_M} m "
          f"(recorded: {sum(1 for r in rows if r['recorded_error_m'] is None or r['recorded_error_m'] > HIT_RADIUS_M)}); "
          f"error mean {errors.mean():.3f} / max {errors.max():.3f} m" if len(errors) else "no reported survivors")
    if args.csv:
        with args.csv.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["mission"])
            writer.writeheader()
            writer.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
