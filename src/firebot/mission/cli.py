"""``firebot mission`` (one rescue mission) and ``firebot mission sweep`` (many seeds in parallel).

``firebot mission --seed S --out DIR [--smoke none|light|dense] [--faces DIR] [--oracle-pose]
[--overwrite]`` writes DIR/results.json, events.jsonl, report.html (+ PNGs) and view.gif.
``firebot mission sweep --seeds 0-9 [--smoke ...] [--workers N] --out DIR`` writes one
``seed_<S>/`` folder per seed plus summary.csv and summary.html.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from firebot.cli_options import add_out, add_seed
from firebot.sim.smoke import check_smoke_level

SUMMARY_COLUMNS = ("seed", "smoke", "complete", "survivors_true", "survivors_found", "hits",
                   "false_reports", "max_position_error_m", "fires_found", "pose_error_mean_m",
                   "pose_error_max_m", "stranded_events", "sim_time_s", "wall_time_s",
                   "survivors_within_reach")  # fmt: skip


def parse_seeds(text: str) -> list[int]:
    """``0-9`` → 0..9, ``0,3,5`` → [0, 3, 5], ``0-2,7`` → [0, 1, 2, 7]; a clear error otherwise."""
    seeds: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        match = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not match:
            raise ValueError(
                f"cannot parse seeds {text!r}: give a range like 0-9, a list like 0,3,5, or both "
                "(0-2,7); seeds are non-negative integers"
            )
        lo = int(match.group(1))
        hi = int(match.group(2)) if match.group(2) is not None else lo
        if hi < lo:
            raise ValueError(f"cannot parse seeds {text!r}: range {part!r} runs backwards")
        seeds.extend(range(lo, hi + 1))
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds {text!r} repeat a seed")
    return seeds


def _faces(path: str | None):
    if path is None:
        return None
    from firebot.sim.faces import scan_face_folder

    return scan_face_folder(path)  # ValueError naming the folder when it holds no pairs


def _mission(seed: int, smoke: str, out, faces_dir, oracle_pose: bool, overwrite: bool,
             max_viewpoints: int | None = None, progress: bool = True,
             variants: bool = False, thermal_cue: bool = True) -> dict:  # fmt: skip
    from firebot.mission.run import MissionConfig, run_mission

    config = MissionConfig(seed=seed, smoke=smoke, oracle_pose=oracle_pose,
                           max_viewpoints=max_viewpoints, progress=progress,
                           variants=variants, thermal_cue=thermal_cue)  # fmt: skip
    return run_mission(config, out, faces=_faces(faces_dir), overwrite=overwrite)


def _say(results: dict, out: Path) -> None:
    state = "" if results["complete"] else " (INCOMPLETE)"
    print(f"survivors found: {results['survivors_found']} (true {results['survivors_true']}), "
          f"false reports {len(results['false_reports'])}{state}")  # fmt: skip
    print(f"report: {out / 'report.html'}")


def _cmd_mission(args: argparse.Namespace) -> int:
    if getattr(args, "mission_command", None) == "sweep":
        return _cmd_sweep(args)
    if args.out is None:
        raise ValueError("firebot mission needs --out DIR")
    check_smoke_level(args.smoke)
    _faces(args.faces)  # bad faces folder: fail before building anything
    out = Path(args.out)
    from firebot.mission.run import check_out_dir

    check_out_dir(out, args.overwrite)  # refuse an earlier run before any work
    try:
        results = _mission(args.seed, args.smoke, out, args.faces, args.oracle_pose, True,
                           args.max_viewpoints, thermal_cue=not args.no_thermal_cue)  # fmt: skip
    except KeyboardInterrupt:
        print(f"interrupted: partial report in {out / 'report.html'}", file=sys.stderr)
        return 130
    except RuntimeError as error:
        print(f"firebot: error: {error} (partial report in {out / 'report.html'})", file=sys.stderr)
        return 2
    _say(results, out)
    return 0


def _sweep_one(seed: int, smoke: str, out: str, faces_dir, overwrite: bool,
               oracle_pose: bool = False, variants: bool = False,
               thermal_cue: bool = True) -> dict:  # fmt: skip
    """One seed of a sweep, in a worker process (module level so spawn can pickle it)."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        return _mission(seed, smoke, Path(out) / f"seed_{seed}", faces_dir, oracle_pose, overwrite,
                        progress=False, variants=variants, thermal_cue=thermal_cue)  # fmt: skip
    except Exception as error:  # noqa: BLE001 -- one bad seed must not lose the others
        return {"seed": seed, "smoke": smoke, "complete": False, "error": f"{type(error).__name__}: {error}"}


MISS_COLUMNS = ("seed", "survivor", "pose", "room", "room_status", "room_reason", "nearest_fire_m",
                "nearest_track_verdict", "nearest_track_kind", "nearest_track_distance_m",
                "nearest_track_reason", "within_reach")  # fmt: skip
"""``misses.csv``: one row per true survivor a sweep's missions did not find (``missed_survivors``)."""


def miss_rows(results: dict) -> list[list]:
    """``MISS_COLUMNS`` rows of one mission's ``missed_survivors`` (none for a failed mission)."""
    out = []
    for m in results.get("missed_survivors", []):
        track = m.get("nearest_track") or {}
        out.append([results.get("seed"), m["name"], m["pose"], m["room"], m["room_status"],
                    m["room_reason"] or "", m["nearest_fire_m"], track.get("verdict", ""),
                    track.get("kind", ""), track.get("distance_m"), track.get("reason", ""),
                    m.get("within_reach")])  # fmt: skip
    return out


def summary_row(results: dict) -> list:
    matches = results.get("survivor_matches", [])
    errors = [m["error_m"] for m in matches if m.get("hit")]
    pose = results.get("pose_error_m") or {}
    return [results.get("seed"), results.get("smoke"), results.get("complete"),
            results.get("survivors_true"), results.get("survivors_found"),
            sum(1 for m in matches if m.get("hit")), len(results.get("false_reports", [])),
            max(errors) if errors else None, len(results.get("fires_found", [])),
            pose.get("mean"), pose.get("max"), results.get("stranded_events"),
            results.get("sim_time_s"), results.get("wall_time_s"),
            results.get("survivors_within_reach")]  # fmt: skip


def exact_counts(rows: list[list]) -> tuple[int, tuple[int, int]]:
    """From ``summary_row`` rows: missions whose count was exact (every survivor found, no false
    report), and (exact, buildings) among the buildings where every survivor was within reach
    of the heat keep-out (``survivors_within_reach``: what any robot keeping the rule could do)."""
    column = SUMMARY_COLUMNS.index
    ran = [r for r in rows if r[column("survivors_true")] is not None]
    exact = [r[column("survivors_true")] == r[column("survivors_found")] == r[column("hits")]
             for r in ran]  # fmt: skip
    possible = [r[column("survivors_within_reach")] == r[column("survivors_true")] for r in ran]
    return sum(exact), (sum(e and p for e, p in zip(exact, possible, strict=True)), sum(possible))


def write_summary(out: Path, rows: list[list], misses: list[list], smoke: str,
                  no_thermal_cue: bool = False) -> str:  # fmt: skip
    """A sweep's ``summary.csv``, ``misses.csv`` and ``summary.html`` (``summary_row`` and
    ``miss_rows`` rows, sorted here); returns the count line it shows (``exact_counts``)."""
    from firebot._io import write_csv
    from firebot.report import html_table, write_report

    rows, misses = sorted(rows, key=lambda r: r[0]), sorted(misses, key=lambda r: (r[0], r[1]))
    write_csv(out / "summary.csv", SUMMARY_COLUMNS, rows)
    write_csv(out / "misses.csv", MISS_COLUMNS, misses)
    exact, possible = exact_counts(rows)
    counts = (f"exact count in {exact} of {len(rows)}; in {possible[0]} of the {possible[1]} "
              "where every survivor is within reach of the heat keep-out")  # fmt: skip
    links = "".join(f"<li><a href='seed_{r[0]}/report.html'>seed {r[0]}</a></li>" for r in rows)
    cue = ", thermal cue off" if no_thermal_cue else ""
    write_report(out / "summary.html", f"firebot mission sweep ({smoke} smoke{cue})",
                 [("count", f"<p id='exact'>{counts}</p>"),
                  ("missions", html_table(SUMMARY_COLUMNS, rows)), ("reports", f"<ul>{links}</ul>"),
                  ("missed survivors (misses.csv)", html_table(MISS_COLUMNS, misses))])  # fmt: skip
    return counts


def _cmd_sweep(args: argparse.Namespace) -> int:
    import concurrent.futures
    import multiprocessing

    from firebot._io import prepare_out_dir

    seeds = parse_seeds(args.seeds)
    check_smoke_level(args.sweep_smoke)
    _faces(args.sweep_faces)
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    out = prepare_out_dir(args.out)
    from firebot.mission.run import check_out_dir

    for seed in seeds:  # refuse before any worker starts
        if (out / f"seed_{seed}").exists():
            check_out_dir(out / f"seed_{seed}", args.sweep_overwrite)
    context = multiprocessing.get_context("spawn")
    rows, misses = [], []
    with concurrent.futures.ProcessPoolExecutor(max_workers=args.workers, mp_context=context) as pool:
        futures = {pool.submit(_sweep_one, s, args.sweep_smoke, str(out), args.sweep_faces,
                               args.sweep_overwrite, args.sweep_oracle_pose,
                               args.sweep_variants,
                               not args.sweep_no_thermal_cue): s for s in seeds}  # fmt: skip
        for future in concurrent.futures.as_completed(futures):
            results = future.result()
            rows.append(summary_row(results))
            misses += miss_rows(results)
            if results.get("error") and results.get("survivors_true") is None:
                print(f"seed {futures[future]}: failed: {results['error']}", file=sys.stderr)
            else:
                print(f"seed {futures[future]}: {results.get('survivors_found')} / "
                      f"{results.get('survivors_true')} survivors", file=sys.stderr)  # fmt: skip
    failed = sum(1 for r in rows if r[3] is None)
    counts = write_summary(out, rows, misses, args.sweep_smoke, args.sweep_no_thermal_cue)
    print(counts + (f" ({failed} failed: see above)" if failed else "")
          + f"; summary: {out / 'summary.html'}")
    return 0


def run_demo(out) -> int:
    """``firebot demo``: one mission with the defaults (seed 0, light smoke) into ``out``."""
    out = Path(out)
    try:
        results = _mission(0, "light", out, None, False, True)
    except KeyboardInterrupt:
        print(f"interrupted: partial report in {out / 'report.html'}", file=sys.stderr)
        return 130
    _say(results, out)
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("mission", help="search the burning building and report survivors")
    add_seed(p, "building and sensor-noise seed")
    p.add_argument("--out", default=None, help="output folder (required)")
    p.add_argument("--smoke", default="light", help="none | light | dense (default light)")
    p.add_argument("--faces", default=None,
                   help="face folder of visible/NAME + thermal/NAME pairs (default: the held-out "
                        "faces_rgbt subjects)")  # fmt: skip
    p.add_argument("--oracle-pose", action="store_true", help="use the true pose (comparison)")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier run in --out")
    p.add_argument("--no-thermal-cue", action="store_true",
                   help="seek people as CNN faces on the fused frames only (the paper's method "
                        "alone; the benchmark's fused mission)")  # fmt: skip
    p.add_argument("--max-viewpoints", type=int, default=None, help=argparse.SUPPRESS)
    p.set_defaults(func=_cmd_mission)
    sub = p.add_subparsers(dest="mission_command", metavar="COMMAND")
    s = sub.add_parser("sweep", help="missions over many seeds in parallel processes")
    s.add_argument("--seeds", default="0-9", help="0-9, 0,3,5 or 0-2,7 (default 0-9)")
    s.add_argument("--smoke", dest="sweep_smoke", default="light", help="none | light | dense")
    s.add_argument("--faces", dest="sweep_faces", default=None, help="face folder (see mission)")
    s.add_argument("--workers", type=int, default=2, help="parallel processes (default 2)")
    s.add_argument("--overwrite", dest="sweep_overwrite", action="store_true",
                   help="replace earlier runs")  # fmt: skip
    s.add_argument("--oracle-pose", dest="sweep_oracle_pose", action="store_true",
                   help="use the true pose (comparison)")  # fmt: skip
    s.add_argument("--variants", dest="sweep_variants", action="store_true",
                   help="also run the CNN on each camera alone (scored by benchmarks/bench_mission.py "
                        "--from-sweep)")  # fmt: skip
    s.add_argument("--no-thermal-cue", dest="sweep_no_thermal_cue", action="store_true",
                   help="faces on the fused frames only (see mission)")  # fmt: skip
    add_out(s, "output folder: one seed_<S>/ per seed, summary.csv, summary.html")
    s.set_defaults(func=_cmd_mission)

