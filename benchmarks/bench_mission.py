"""Why fusion matters: survivor recall and false reports per perception variant and smoke level.

Each (seed, smoke) mission runs once with ``MissionConfig(variants=True)``: at every view the CNN
also reads the visible and the thermal image alone, so the four rows are scored on the same
captured frames:

* visible-only / thermal-only: the CNN on one camera; a survivor is a face seen from 2 directions;
* fused: the CNN on the Kalman-fused frame, a face confirmed by its registered skin temperature;
  scored on the frames the full mission captured, so it also sees from the second looks that the
  thermal cue asked for;
* fused, own mission: a mission of its own with ``MissionConfig(thermal_cue=False)`` (the paper's
  method alone: faces on the fused frame at skin temperature, second looks at faces only): what
  a robot without the cue reports, the fair row against fused + cue;
* fused + cue: the mission's own tracker (faces + the thermal skin-region cue, second looks);
* paired: ``firebot.detection.paired`` (each camera searched, boxes merged) with the same
  skin-temperature check as fused, faces only: to compare with the fused face cue.

Writes ``benchmarks/results/bench_mission.csv`` and ``.md``. Default seeds 0-9; ``--seeds 0-1``
and ``--smoke light`` to reduce. ``--workers 2`` runs two missions at once (spawned processes).
``--from-sweep light=DIR`` scores the ``seed_<S>/results.json`` of a
``firebot mission sweep --variants`` instead of running that smoke level again (the acceptance
sweep is then the table's column); ``--fused-from-sweep light=DIR`` likewise scores a
``firebot mission sweep --no-thermal-cue`` for the own-mission row.

    python benchmarks/bench_mission.py --seeds 0-9 --workers 2
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

VARIANTS = ("visible", "thermal", "fused", "fused_mission", "fused_cue", "paired")
LABELS = {"visible": "visible-only", "thermal": "thermal-only",
          "fused": "fused (on the full mission's frames)",
          "fused_mission": "fused (a mission of its own, no thermal cue)",
          "fused_cue": "fused + thermal cue",
          "paired": "(paired late fusion, faces only)"}  # fmt: skip
RADIUS = 0.6


def _clusters(points: list[tuple[np.ndarray, tuple]]) -> list[tuple[np.ndarray, set]]:
    """Greedy world clustering: (centre, directions seen from)."""
    out: list[list] = []
    for p, direction in points:
        for c in out:
            if np.linalg.norm(c[0][:2] - p[:2]) < RADIUS:
                c[1].add(direction)
                break
        else:
            out.append([p, {direction}])
    return [(c[0], c[1]) for c in out]


def score_variants(results: dict) -> dict:
    from firebot.mission.report import match_survivors

    truth = [{"name": t["name"], "head": t["head"], "torso": t["torso"]}
             for t in results["survivor_positions_true"]]  # fmt: skip
    views = results.get("variant_observations", [])
    found: dict[str, list] = {}
    for name in ("visible", "thermal"):
        pts = [(np.asarray(o[2]), (v["viewpoint"], v["pan"])) for v in views for o in v[name]]
        found[name] = [c for c, seen in _clusters(pts) if len(seen) >= 2]
    pts = [(np.asarray(o[2]), (v["viewpoint"], v["pan"])) for v in views for o in v["fused"]
           if o[1] == "person"]  # fmt: skip
    found["fused"] = [c for c, _ in _clusters(pts)]
    pts = [(np.asarray(o[2]), (v["viewpoint"], v["pan"])) for v in views for o in v.get("paired", [])]
    found["paired"] = [c for c, _ in _clusters(pts)]
    out = {}
    for name, positions in found.items():
        rows = match_survivors(positions, truth)
        hits = sum(r["hit"] for r in rows)
        out[name] = {"true": len(truth), "hits": hits, "false": len(rows) - hits}
    out["fused_cue"] = score_found(results)
    return out


def score_found(results: dict) -> dict:
    """Hits and false reports of a mission's own survivor list, as the mission matched them
    (``results.json`` ``survivor_matches``)."""
    hits = sum(m["hit"] for m in results["survivor_matches"])
    return {"true": results["survivors_true"], "hits": hits,
            "false": len(results["survivor_matches"]) - hits}  # fmt: skip


def _run_one(seed: int, smoke: str, out: str, thermal_cue: bool = True) -> dict:
    """One mission: with variants, or without the thermal cue (module level: spawn pickles it)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from firebot.mission.run import MissionConfig, run_mission

    config = MissionConfig(seed=seed, smoke=smoke, variants=thermal_cue, progress=False,
                           thermal_cue=thermal_cue)  # fmt: skip
    return run_mission(config, out, overwrite=True)


def main(argv=None) -> int:
    import concurrent.futures
    import json
    import multiprocessing

    from firebot._io import atomic_write_text, write_csv
    from firebot.mission.cli import parse_seeds

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0-9")
    parser.add_argument("--smoke", default="none,light,dense")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--from-sweep", action="append", default=[], metavar="SMOKE=DIR",
                        help="score a `firebot mission sweep --variants` folder for SMOKE")
    parser.add_argument("--fused-from-sweep", action="append", default=[], metavar="SMOKE=DIR",
                        help="score a `firebot mission sweep --no-thermal-cue` folder for SMOKE")
    parser.add_argument("--out", default=str(Path(__file__).with_name("results")))
    args = parser.parse_args(argv)
    seeds, smokes = parse_seeds(args.seeds), [s.strip() for s in args.smoke.split(",")]
    swept = dict(item.split("=", 1) for item in args.from_sweep)
    swept_fused = dict(item.split("=", 1) for item in args.fused_from_sweep)
    totals = {(v, s): {"true": 0, "hits": 0, "false": 0} for v in VARIANTS for s in smokes}

    def add(smoke, seed, results):
        if results.get("thermal_cue") is False:
            score = score_found(results)
            for key in score:
                totals[("fused_mission", smoke)][key] += score[key]
            print(f"{smoke} seed {seed}: fused mission {score}", flush=True)
            return
        if "variant_observations" not in results:
            raise ValueError(f"{smoke} seed {seed}: results hold no variant_observations "
                             "(run the sweep with --variants)")  # fmt: skip
        scores = score_variants(results)
        for name, score in scores.items():
            for key in score:
                totals[(name, smoke)][key] += score[key]
        print(f"{smoke} seed {seed}: {scores}", flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        jobs = []
        for smoke in smokes:
            for seed in seeds:
                if smoke in swept:
                    path = Path(swept[smoke]) / f"seed_{seed}" / "results.json"
                    add(smoke, seed, json.loads(path.read_text()))
                else:
                    jobs.append((seed, smoke, str(Path(tmp) / f"{smoke}_{seed}")))
                if smoke in swept_fused:
                    path = Path(swept_fused[smoke]) / f"seed_{seed}" / "results.json"
                    results = json.loads(path.read_text())
                    if results.get("thermal_cue") is not False:
                        raise ValueError(f"{path} is not a --no-thermal-cue mission")
                    add(smoke, seed, results)
                else:
                    jobs.append((seed, smoke, str(Path(tmp) / f"{smoke}_{seed}_nocue"), False))
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(max(1, args.workers), mp_context=context) as pool:
            futures = {pool.submit(_run_one, *job): job for job in jobs}
            for future in concurrent.futures.as_completed(futures):
                seed, smoke, _ = futures[future]
                add(smoke, seed, future.result())
    header = ["variant"] + [f"{s} {m}" for s in smokes for m in ("recall", "false reports")]
    rows = []
    for v in VARIANTS:
        row = [LABELS[v]]
        for s in smokes:
            t = totals[(v, s)]
            row += [round(t["hits"] / max(1, t["true"]), 3), t["false"]]
        rows.append(row)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "bench_mission.csv", header, rows)
    md = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    md += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    text = f"seeds {args.seeds}\n\n" + "\n".join(md) + "\n"
    atomic_write_text(out / "bench_mission.md", text)
    plot_table(totals, smokes, out / "bench_mission.png")
    print(text)
    return 0


def plot_table(totals: dict, smokes: list[str], path: Path) -> None:
    """Hits − false reports per variant (bars) and smoke level (groups): the acceptance's measure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(11, 4))
    width = 0.8 / len(VARIANTS)
    for k, v in enumerate(VARIANTS):
        values = [totals[(v, s)]["hits"] - totals[(v, s)]["false"] for s in smokes]
        ax.bar(np.arange(len(smokes)) + (k - (len(VARIANTS) - 1) / 2) * width, values, width,
               label=LABELS[v])  # fmt: skip
    true = max(totals[(VARIANTS[0], s)]["true"] for s in smokes)
    ax.axhline(true, color="grey", lw=0.8, ls="--")
    ax.set_xticks(np.arange(len(smokes)), [f"{s} smoke" for s in smokes])
    ax.set_ylabel(f"survivors found − false reports (of {true})")
    ax.axhline(0, color="black", lw=0.6)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
