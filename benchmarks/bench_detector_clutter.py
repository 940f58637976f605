"""Cluttered-frame benchmark (issue 11): AP, precision/recall and ms per frame per pipeline.

Builds the cluttered set (``firebot.detection.evaluation.clutter``: validation-subject
faces_rgbt pairs pasted at 24–120 px into held-out VIFB / TNO backgrounds, 640×480, visible and
thermal registered), clean and at 10/20/30/40 % salt-and-pepper, and runs on every frame:

- ``visible``: ``Detector.detect(visible=...)``;
- ``thermal``: ``Detector.detect(thermal=...)`` (what ``firebot detect --thermal`` does: boxes
  × 0.8, the thermal training convention) and ``thermal_box1``, the same detections at the
  visible convention (× 1), so that the better single camera is not undersold;
- ``paper``: the paper's order, ``Detector.detect(visible, thermal)`` (Kalman-fuse, then detect);
- ``paired``: ``PairedDetector.detect(visible, thermal)`` (both cameras' raw windows in one
  ``camera_boxes`` pass, each mapped onto the face box, then weighted box fusion);
- ``visible_mapped`` / ``thermal_mapped``: each camera's windows of that pass alone, mapped
  as the paired pipeline maps them (its box calibration without the fusion);
- ``thermal_centre``: the single-shot thermal model (``singleshot.THERMAL_CENTRE_WEIGHTS``) on
  the thermal image, when it ships;
- ``visible_centre``: the single-shot visible model (``singleshot.VISIBLE_CENTRE_WEIGHTS``) on
  the visible image, when it ships;
- ``centre_pair``: the single-shot pair model (``singleshot.PAIR_CENTRE_WEIGHTS``: one pass
  over the stacked visible and thermal images per octave), when it ships;
- ``haar``: OpenCV's Haar cascade on the visible image (24 px minimum, OpenCV's defaults).

Every CNN pipeline searches faces from 24 px (the set's smallest). AP ranks every box down to
the sweep threshold (0.05); precision and recall are counted at each pipeline's own default
threshold (the model's 0.5; the paired pipeline's ``PairedConfig.score_threshold``). Times are
medians over frames, one thread for torch and OpenCV, all methods in the same run.

    python benchmarks/bench_detector_clutter.py --out runs/clutter [--seed 0] [--n-scenes 80]

Writes ``clutter.csv``, ``clutter_ap.png``, ``config.json`` and ``predictions.json`` (every
frame's boxes, scores and seconds per pipeline) in ``--out`` and prints the table.
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import sys
import time

import numpy as np

PIPELINES = (
    "visible",
    "thermal",
    "thermal_box1",
    "visible_mapped",
    "thermal_mapped",
    "paper",
    "paired",
    "haar",
)
SINGLE_CAMERA = (
    "visible",
    "thermal",
    "thermal_box1",
    "visible_mapped",
    "thermal_mapped",
    "thermal_centre",
    "visible_centre",
)


def single_shot_models() -> dict:
    """The single-shot pipelines whose weights ship: name → weights path."""
    from firebot.detection.singleshot import (
        PAIR_CENTRE_WEIGHTS,
        THERMAL_CENTRE_WEIGHTS,
        VISIBLE_CENTRE_WEIGHTS,
    )

    found = {
        "thermal_centre": THERMAL_CENTRE_WEIGHTS,
        "visible_centre": VISIBLE_CENTRE_WEIGHTS,
        "centre_pair": PAIR_CENTRE_WEIGHTS,
    }
    return {name: path for name, path in found.items() if path.exists()}


def _arrays(detections) -> tuple[np.ndarray, np.ndarray]:
    boxes = np.array([d.box for d in detections], np.float64).reshape(-1, 4)
    return boxes, np.array([d.score for d in detections], np.float64)


def _scale(boxes: np.ndarray, factor: float) -> np.ndarray:
    centre = (boxes[:, :2] + boxes[:, 2:]) / 2
    half = (boxes[:, 2:] - boxes[:, :2]) / 2 * factor
    return np.concatenate([centre - half, centre + half], axis=1)


def run_frame(paired, haar, scene, min_face: float, sweep: float, single_shot=None) -> dict:
    """Each pipeline's (boxes, scores) and seconds on one scene."""
    from firebot.detection.boxes import THERMAL_BOX_CONTEXT
    from firebot.detection.paired import map_boxes

    detector = paired.detector
    cfg = dataclasses.replace(paired.config, min_face=min_face)
    common = {"score_threshold": sweep, "min_face": min_face}
    out, seconds = {}, {}
    start = time.perf_counter()
    out["visible"] = _arrays(detector.detect_frame(scene.visible, box_scale=1.0, **common))
    seconds["visible"] = time.perf_counter() - start
    start = time.perf_counter()
    thermal = _arrays(detector.detect_frame(scene.thermal, box_scale=1.0, **common))
    seconds["thermal"] = seconds["thermal_box1"] = time.perf_counter() - start
    out["thermal_box1"] = thermal
    out["thermal"] = (_scale(thermal[0], 1.0 / THERMAL_BOX_CONTEXT), thermal[1])
    start = time.perf_counter()
    out["paper"] = _arrays(detector.detect(scene.visible, scene.thermal, **common))
    seconds["paper"] = time.perf_counter() - start
    start = time.perf_counter()
    cameras = paired.camera_boxes(scene.visible, scene.thermal, cfg)
    out["paired"] = paired.fuse(*cameras, cfg)
    seconds["paired"] = time.perf_counter() - start
    # Each camera's windows alone, mapped onto the face box as the paired pipeline maps them:
    # the single-camera rows the paired one must beat, box calibration included.
    for name, (boxes, scores), box_map in zip(
        ("visible_mapped", "thermal_mapped"),
        cameras,
        (cfg.visible_box_map, cfg.thermal_box_map),
        strict=True,
    ):
        out[name] = (map_boxes(boxes, box_map), scores)
        seconds[name] = seconds["paired"]
    for name, model in (single_shot or {}).items():
        start = time.perf_counter()
        camera = model.camera  # thermal, visible or pair
        found = model.detect(
            visible=scene.visible if camera != "thermal" else None,
            thermal=scene.thermal if camera != "visible" else None,
            score_threshold=sweep,
            min_face=min_face,
        )
        out[name] = _arrays(found)
        seconds[name] = time.perf_counter() - start
    start = time.perf_counter()
    out["haar"] = haar(scene.visible)
    seconds["haar"] = time.perf_counter() - start
    return {"predictions": out, "seconds": seconds}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--seed", type=int, default=0, help="draw of the set (0: the benchmark)")
    parser.add_argument("--n-scenes", type=int, default=80, help="frames per noise level")
    parser.add_argument(
        "--levels", default="0,0.1,0.2,0.3,0.4", help="salt-and-pepper densities, comma-separated"
    )
    parser.add_argument("--data", default=None, help="shared data folder (default ../shared/data)")
    parser.add_argument("--weights", default=None, help="detector weights (default: shipped)")
    args = parser.parse_args(argv)

    import cv2
    import torch

    from firebot._io import prepare_out_dir, save_figure, write_csv, write_json
    from firebot.detection.evaluation.cascades import HaarCascadeDetector
    from firebot.detection.evaluation.clutter import (
        CLUTTER_MIN_FACE,
        ClutterConfig,
        load_clutter_sets,
    )
    from firebot.detection.evaluation.metrics import evaluate_detections
    from firebot.detection.paired import PairedDetector
    from firebot.detection.singleshot import SingleShotDetector

    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    # Denormal weights slow every multiply on some CPUs 14-30x (issue 11, item 2). Flushing is
    # set here so this benchmark's accuracy figures do not wait for it; it changes no score
    # beyond float rounding of subnormal values.
    torch.set_flush_denormal(True)
    levels = tuple(float(v) for v in args.levels.split(","))
    config = ClutterConfig(n_scenes=args.n_scenes, noise_levels=levels)
    sets = load_clutter_sets(args.data, config, seed=args.seed)
    paired = PairedDetector.load(args.weights)
    haar = HaarCascadeDetector()
    sweep = paired.config.sweep_threshold
    thresholds = {name: paired.detector.threshold for name in PIPELINES}
    thresholds["paired"] = paired.config.score_threshold
    thresholds["haar"] = -np.inf
    single_shot = {}
    for name, path in single_shot_models().items():
        single_shot[name] = SingleShotDetector.load(path)
        thresholds[name] = single_shot[name].threshold
    pipelines = (*PIPELINES[:-1], *single_shot, PIPELINES[-1])
    out = prepare_out_dir(args.out)

    rows, saved = [], {}
    for level in levels:
        scenes = sets[level]
        frames = [
            run_frame(paired, haar, s, CLUTTER_MIN_FACE, sweep, single_shot) for s in scenes
        ]
        saved[f"{level:g}"] = [
            {
                "scene": scene.name,
                "seconds": f["seconds"],
                "predictions": {
                    k: {"boxes": np.round(b, 2).tolist(), "scores": np.round(sc, 6).tolist()}
                    for k, (b, sc) in f["predictions"].items()
                },
            }
            for scene, f in zip(scenes, frames, strict=True)
        ]
        write_json(out / "predictions.json", saved)  # after every level: a crash keeps them
        gts = [s.boxes for s in scenes]
        for name in pipelines:
            predictions = [f["predictions"][name] for f in frames]
            strict = evaluate_detections(predictions, gts, 0.5, thresholds[name])
            loose = evaluate_detections(predictions, gts, 0.3, thresholds[name])
            rows.append(
                {
                    "noise": level,
                    "pipeline": name,
                    "ap_iou_0.5": round(strict.ap, 4),
                    "ap_iou_0.3": round(loose.ap, 4),
                    "precision": round(strict.precision, 4),
                    "recall": round(strict.recall, 4),
                    "threshold": thresholds[name],
                    "detections": strict.n_detections,
                    "faces": strict.n_ground_truth,
                    "ms_per_frame": round(
                        1000 * float(np.median([f["seconds"][name] for f in frames])), 1
                    ),
                }
            )
        print(f"noise {level:.0%}: {len(scenes)} frames done", file=sys.stderr, flush=True)

    write_csv(out / "clutter.csv", list(rows[0]), [list(r.values()) for r in rows])
    write_json(
        out / "config.json",
        {
            "seed": args.seed,
            "clutter": dataclasses.asdict(config),
            "paired": dataclasses.asdict(paired.config),
            "min_face": CLUTTER_MIN_FACE,
            "sweep_threshold": sweep,
            "weights": args.weights or "shipped",
            "machine": f"{platform.machine()}, {platform.processor() or '?'}, 1 thread",
            "measured_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
        },
    )
    save_figure(plot_ap(rows, levels), out / "clutter_ap.png")
    print(markdown(rows, levels))
    return 0


def plot_ap(rows: list[dict], levels) -> object:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, key in zip(axes, ("ap_iou_0.5", "ap_iou_0.3"), strict=True):
        for name in dict.fromkeys(r["pipeline"] for r in rows):
            ys = [
                r[key]
                for level in levels
                for r in rows
                if r["pipeline"] == name and r["noise"] == level
            ]
            ax.plot([100 * v for v in levels], ys, marker="o", label=name)
        ax.set_xlabel("salt-and-pepper density (%)")
        ax.set_title(f"AP@{key[-3:]}, cluttered 640×480 frames")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("average precision")
    axes[0].set_ylim(0, 1.02)
    axes[1].legend(loc="lower left")
    fig.tight_layout()
    return fig


def markdown(rows: list[dict], levels) -> str:
    lines = [
        "| noise | pipeline | AP@0.5 | AP@0.3 | precision | recall | threshold | ms / frame |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for level in levels:
        for r in (r for r in rows if r["noise"] == level):
            thr = "—" if r["threshold"] == -np.inf else f"{r['threshold']:.2f}"
            lines.append(
                f"| {level:.0%} | {r['pipeline']} | **{r['ap_iou_0.5']:.3f}** | "
                f"{r['ap_iou_0.3']:.3f} | {r['precision']:.3f} | {r['recall']:.3f} | {thr} | "
                f"{r['ms_per_frame']:.0f} |"
            )
    for level in levels:
        at = {r["pipeline"]: r for r in rows if r["noise"] == level}
        best = max((n for n in SINGLE_CAMERA if n in at), key=lambda n: at[n]["ap_iou_0.5"])
        for pair in (p for p in ("paired", "centre_pair") if p in at):
            margin = at[pair]["ap_iou_0.5"] - at[best]["ap_iou_0.5"]
            lines.append(
                f"\nnoise {level:.0%}: {pair} AP@0.5 {at[pair]['ap_iou_0.5']:.3f}, best single "
                f"camera {best} {at[best]['ap_iou_0.5']:.3f} (margin {margin:+.3f}: "
                f"{'met' if margin >= 0.01 else 'NOT met'} at +0.01)"
            )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
