"""Produce the ``detection-eval`` tables of benchmarks/RESULTS.md.

Runs ``firebot detector evaluate`` and ``firebot detector noise`` (or reads their folders with
``--reuse``), prints the two tables as Markdown with a verdict per dataset (our CNN's AP@0.5
against the Haar cascade's), copies the two plots to ``docs/images/`` (small PNGs) and the two
CSVs to ``benchmarks/detection_eval.csv`` and ``benchmarks/detection_eval_noise.csv``.

    python benchmarks/bench_detector_eval.py --out runs/detector_eval [--seed 0] [--reuse]

Extra arguments after ``--`` go to ``evaluate`` (e.g. ``-- --thermal-every 2``).
"""

from __future__ import annotations

import argparse
import csv
import platform
import resource
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _read_csv(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


def evaluation_markdown(rows: list[dict]) -> str:
    lines = [
        "| dataset | method | precision | recall | AP@0.5 | AP@0.3 | faces | detections | s / image |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['dataset']} | {r['method']} | {float(r['precision']):.3f} | "
            f"{float(r['recall']):.3f} | **{float(r['ap']):.3f}** | {float(r['ap_iou_0.3']):.3f} | "
            f"{r['n_ground_truth']} | {r['n_detections']} | {float(r['seconds_per_image']):.2f} |"
        )
    lines.append("")
    by = {(r["dataset"], r["method"]): float(r["ap"]) for r in rows}
    for dataset in dict.fromkeys(r["dataset"] for r in rows):
        haar = [by[(dataset, m)] for m in ("haar_cascade", "haar_cascade_n1") if (dataset, m) in by]
        if (dataset, "cnn") in by and haar:
            cnn, best = by[(dataset, "cnn")], max(haar)
            verdict = "higher than" if cnn > best else "NOT higher than"
            lines.append(f"- {dataset}: CNN AP@0.5 {cnn:.3f} is {verdict} Haar's best {best:.3f}")
    return "\n".join(lines)


def noise_markdown(rows: list[dict]) -> str:
    ap_columns = [k for k in rows[0] if k.startswith("ap_")]
    header = ["density", "median 3×3", "window accuracy", *(f"AP@0.5 {c[3:]}" for c in ap_columns)]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cells = [
            f"{100 * float(r['density']):.0f} %",
            "yes" if r["median_filter"] == "True" else "no",
            f"{float(r['window_accuracy']):.4f}",
            *(f"{float(r[c]):.3f}" for c in ap_columns),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/detector_eval")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--reuse", action="store_true", help="only read the existing folders")
    parser.add_argument("--images", default=str(ROOT / "docs" / "images"))
    args, extra = parser.parse_known_args(argv)
    extra = [a for a in extra if a != "--"]
    out = Path(args.out)
    eval_dir, noise_dir = out / "evaluate", out / "noise"
    seconds = {}
    if not args.reuse:
        from firebot.cli import main as firebot

        for name, command in (
            (
                "evaluate",
                ["detector", "evaluate", "--out", str(eval_dir), "--seed", str(args.seed), *extra],
            ),
            ("noise", ["detector", "noise", "--out", str(noise_dir), "--seed", str(args.seed)]),
        ):
            start = time.perf_counter()
            if firebot(command) != 0:
                return 1
            seconds[name] = time.perf_counter() - start
    images = Path(args.images)
    images.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(eval_dir / "pr_curves.png", images / "detection_eval_pr_curves.png")
    shutil.copyfile(noise_dir / "noise.png", images / "detection_eval_noise.png")
    # The two tables as CSV beside RESULTS.md (small; the run folders hold the rest).
    shutil.copyfile(eval_dir / "evaluation.csv", ROOT / "benchmarks" / "detection_eval.csv")
    shutil.copyfile(noise_dir / "noise.csv", ROOT / "benchmarks" / "detection_eval_noise.csv")
    if seconds:
        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        timing = ", ".join(f"{k} {v / 60:.1f} min" for k, v in seconds.items())
        print(
            f"Machine: {platform.machine()}, Python {platform.python_version()}; "
            f"peak RSS {peak_mb:.0f} MB; wall time {timing}"
        )
    print()
    print(evaluation_markdown(_read_csv(eval_dir / "evaluation.csv")))
    print()
    print(noise_markdown(_read_csv(noise_dir / "noise.csv")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
