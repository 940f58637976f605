"""A visible image alone (issue 11, item 6): precision and recall at each detector's shipped
default threshold, on real photographs of people.

Sets:
- ``dlib``: ``faces_boxes_dlib``, 4 real photos, 18 faces (37–90 px), boxed by dlib's authors.
  No model was trained, tuned or thresholded on them.
- ``lfw_val``: the visible single-shot model's validation scenes (validation faces_lfw photos
  pasted into the held-out VIFB / TNO scenes, ``visible_training_frames(split="val")``), where
  its threshold was chosen: read as the in-distribution reference.

Methods: the window detector as ``firebot detect --visible`` used it before (``cnn``, threshold
0.5, box refiner), the shipped visible single-shot model (``visible_centre``, its card's
threshold), OpenCV's Haar cascade (default and ``minNeighbors=1``). The shipped visible-alone
pipeline is run with and without its Haar second opinion (``detection/verify.py``). One thread each.

    python benchmarks/bench_visible_photos.py --out runs/visible_photos [--weights PATH]

Writes ``visible_photos.csv`` and ``config.json``; prints a Markdown table.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace

import numpy as np


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--data", default=None)
    parser.add_argument(
        "--weights", default=None, help="a visible single-shot model (default: the shipped one)"
    )
    parser.add_argument("--no-lfw-val", action="store_true", help="dlib's photos only")
    args = parser.parse_args(argv)

    import torch

    from firebot._io import prepare_out_dir, write_csv, write_json
    from firebot.detection.detector import Detector
    from firebot.detection.evaluation.datasets import load_dlib_scenes
    from firebot.detection.evaluation.methods import HaarCascadeConfig, haar_method
    from firebot.detection.evaluation.metrics import evaluate_detections, operating_points
    from firebot.detection.singleshot import VISIBLE_CENTRE_WEIGHTS, SingleShotDetector

    torch.set_num_threads(1)
    sets = {"dlib": load_dlib_scenes(args.data)}
    if not args.no_lfw_val:
        from firebot.detection.training.singleshot import visible_validation_scenes

        sets["lfw_val"] = visible_validation_scenes(args.data)
    weights = args.weights or VISIBLE_CENTRE_WEIGHTS
    methods = {}
    window = Detector.load()
    methods["cnn (window detector)"] = (
        lambda s: window.detect(visible=s.visible, score_threshold=0.05),
        window.threshold,
    )
    from firebot.detection.paired import PairedConfig, PairedDetector

    alone = PairedConfig()
    passes = alone.visible_alone_refine_passes
    methods[f"cnn, {passes} refiner passes"] = (
        lambda s: window.detect(visible=s.visible, score_threshold=0.05, refine_passes=passes),
        alone.visible_alone_threshold,
    )
    seconding = PairedDetector(window, alone, thermal_detector=None, single_shot=None)
    methods[f"cnn, {passes} refiner passes, Haar second opinion"] = (  # the same sweep, seconded
        lambda s: seconding.seconded(
            s.visible, window.detect(visible=s.visible, score_threshold=0.05, refine_passes=passes)
        ),
        alone.visible_alone_threshold,
    )
    shipped = PairedDetector(window, alone, thermal_detector=None, single_shot=None)
    # What `firebot detect --visible` reports (spanning boxes dropped): precision and recall
    # at the operating point only, from a run at it (its AP would rank a truncated list).
    unchecked = PairedDetector(
        window, replace(alone, visible_alone_cascade_check=False), thermal_detector=None,
        single_shot=None,
    )  # fmt: skip
    operating = {
        "visible alone, as shipped": lambda s: shipped.detect(visible=s.visible),
        "visible alone, no Haar second opinion": lambda s: unchecked.detect(visible=s.visible),
    }
    try:
        centre = SingleShotDetector.load(weights)
    except FileNotFoundError:
        print(f"no visible single-shot model at {weights}: its row is left out", file=sys.stderr)
    else:
        methods["visible_centre (single-shot)"] = (
            lambda s: centre.detect(visible=s.visible, score_threshold=0.05),
            centre.threshold,
        )
    haar = {"haar_cascade": haar_method(), "haar_cascade_n1": haar_method(
        HaarCascadeConfig(min_neighbors=1), "haar_cascade_n1")}  # fmt: skip
    rows = []
    for set_name, scenes in sets.items():
        truth = [s.boxes for s in scenes]
        for name, (run, threshold) in methods.items():
            start = time.perf_counter()
            preds = [_as_arrays(run(scene)) for scene in scenes]
            ms = 1000 * (time.perf_counter() - start) / len(scenes)
            rows.append(_row(set_name, name, preds, truth, threshold, ms, evaluate_detections))
            if set_name == "lfw_val" and name.endswith(("refiner passes", "second opinion")):
                # The visible-alone threshold is chosen here, on validation scenes.
                chosen = operating_points(preds, truth)["best_f1"]
                print(f"visible alone, {name}: best-F1 threshold on lfw_val "
                      f"{chosen['threshold']:.3f} (P {chosen['precision']:.3f}, "
                      f"R {chosen['recall']:.3f}); shipped {threshold}")  # fmt: skip
        for name, run in operating.items():
            start = time.perf_counter()
            preds = [_as_arrays(run(scene)) for scene in scenes]
            ms = 1000 * (time.perf_counter() - start) / len(scenes)
            row = _row(set_name, name, preds, truth, -np.inf, ms, evaluate_detections)
            row.update({"threshold": alone.visible_alone_threshold, "ap_iou_0.5": float("nan"),
                        "ap_iou_0.3": float("nan")})  # fmt: skip
            rows.append(row)
        for name, method in haar.items():
            start = time.perf_counter()
            preds = [method(s) for s in scenes]
            ms = 1000 * (time.perf_counter() - start) / len(scenes)
            rows.append(_row(set_name, name, preds, truth, -np.inf, ms, evaluate_detections))
    out = prepare_out_dir(args.out)
    write_csv(out / "visible_photos.csv", list(rows[0]), [list(r.values()) for r in rows])
    write_json(out / "config.json", {"weights": str(weights), "sets": {k: len(v) for k, v in
                                                                      sets.items()}})  # fmt: skip
    print("| set | method | threshold | precision | recall | AP@0.5 | AP@0.3 | faces | reported | ms / image |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['set']} | {r['method']} | {r['threshold']} | {r['precision']:.3f} | "
            f"{r['recall']:.3f} | {r['ap_iou_0.5']:.3f} | {r['ap_iou_0.3']:.3f} | {r['faces']} | "
            f"{r['reported']} | {r['ms_per_image']:.0f} |"
        )
    return 0


def _as_arrays(found) -> tuple[np.ndarray, np.ndarray]:
    boxes = np.array([d.box for d in found], dtype=np.float64).reshape(-1, 4)
    return boxes, np.array([d.score for d in found], dtype=np.float64)


def _row(set_name, name, preds, truth, threshold, ms, evaluate_detections) -> dict:
    strict = evaluate_detections(preds, truth, 0.5, threshold)
    loose = evaluate_detections(preds, truth, 0.3, threshold)
    return {
        "set": set_name,
        "method": name,
        "threshold": "-" if not np.isfinite(threshold) else round(float(threshold), 3),
        "precision": round(strict.precision, 4),
        "recall": round(strict.recall, 4),
        "ap_iou_0.5": round(strict.ap, 4),
        "ap_iou_0.3": round(loose.ap, 4),
        "faces": strict.n_ground_truth,
        "reported": int(sum(int((s >= threshold).sum()) for _b, s in preds)),
        "ms_per_image": round(ms, 1),
    }


if __name__ == "__main__":
    sys.exit(main())
