"""Thermal detection on the held-out participants (issue 11, item 5): AP@0.5 per model.

Runs each model on ``thermal_faces_boxes`` participants 5, 6 and the group shots (never trained
on), upscaled ×4 as in ``firebot detector evaluate``, at the default thermal box convention
(the YOLO box): the shared window model (``Detector.detect(thermal=...)``, × 0.8 of its box),
the single-shot thermal model (``weights/thermal_centre.safetensors``, ``firebot detector train
--arch centre``, what ``firebot detect --thermal`` runs) and, with ``--models thermal``, the
thermal window model. Prints AP@0.5, AP@0.3, precision and recall at each model's threshold,
per participant and pooled, plus the recall by face size (what limits it).

    python benchmarks/bench_thermal_heldout.py --out runs/thermal_heldout [--every 1]

Writes ``thermal_heldout.csv`` and ``config.json``.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--every", type=int, default=1, help="every k-th held-out frame")
    parser.add_argument("--data", default=None)
    parser.add_argument(
        "--models",
        default="default,centre",
        help="comma-separated: default (the shared window model), thermal (the thermal window "
        "model), centre (the single-shot thermal model, what detect uses for thermal alone) or "
        "a path",
    )
    parser.add_argument("--min-face", type=float, default=None, help="default: the detector's")
    args = parser.parse_args(argv)

    import json

    import torch

    from firebot._io import prepare_out_dir, write_csv, write_json
    from firebot.detection.boxes import box_iou
    from firebot.detection.cnn import card_path
    from firebot.detection.detector import Detector
    from firebot.detection.evaluation.datasets import load_thermal_scenes
    from firebot.detection.evaluation.metrics import evaluate_detections
    from firebot.detection.paired import THERMAL_WEIGHTS
    from firebot.detection.singleshot import SingleShotDetector

    torch.set_num_threads(1)
    scenes = load_thermal_scenes(args.data, every=args.every)
    out = prepare_out_dir(args.out)
    rows = []
    for name in args.models.split(","):
        if name == "centre":
            detector = SingleShotDetector.load()
        elif (
            name.endswith(".safetensors")
            and json.loads(card_path(name).read_text()).get("arch") == "centre"
        ):
            detector = SingleShotDetector.load(name)  # a single-shot model of one's own
        else:
            detector = Detector.load({"default": None, "thermal": THERMAL_WEIGHTS}.get(name, name))
        overrides = {"score_threshold": 0.05}
        if args.min_face is not None:
            overrides["min_face"] = args.min_face
        start = time.perf_counter()
        predictions = []
        for scene in scenes:
            found = detector.detect(thermal=scene.thermal, **overrides)
            predictions.append(
                (
                    np.array([d.box for d in found]).reshape(-1, 4),
                    np.array([d.score for d in found]),
                )
            )
        seconds = (time.perf_counter() - start) / len(scenes)
        groups = {"all": range(len(scenes))}
        for part in ("5", "6", "group1"):
            groups[part] = [i for i, s in enumerate(scenes) if s.name.rsplit("_", 1)[0] == part]
        groups["5+6"] = groups["5"] + groups["6"]  # the validation participants (issue 11)
        for group, idx in groups.items():
            preds = [predictions[i] for i in idx]
            gts = [scenes[i].boxes for i in idx]
            strict = evaluate_detections(preds, gts, 0.5, detector.threshold)
            loose = evaluate_detections(preds, gts, 0.3, detector.threshold)
            row = {
                "model": name,
                "participants": group,
                "frames": len(idx),
                "faces": strict.n_ground_truth,
                "ap_iou_0.5": round(strict.ap, 4),
                "ap_iou_0.3": round(loose.ap, 4),
                "precision": round(strict.precision, 4),
                "recall": round(strict.recall, 4),
                "s_per_frame": round(seconds, 3),
            }
            if group == "all":
                # Recall at IoU 0.5 at the model's threshold by native face width (px at 160×120).
                hits = []
                for (boxes, scores), scene in zip(predictions, scenes, strict=True):
                    kept = boxes[scores >= detector.threshold]
                    for gt in scene.boxes:
                        iou = box_iou(gt[None], kept).max() if len(kept) else 0.0
                        hits.append(((gt[2] - gt[0]) / 4, iou))
                hits = np.array(hits)
                for lo, hi in ((0, 10), (10, 20), (20, 40), (40, 200)):
                    sel = (hits[:, 0] >= lo) & (hits[:, 0] < hi)
                    row[f"recall_{lo}_{hi}px"] = round(float(np.mean(hits[sel, 1] >= 0.5)), 3)
            rows.append(row)
            print(row, flush=True)
    header = list(dict.fromkeys(k for r in rows for k in r))
    write_csv(out / "thermal_heldout.csv", header, [[r.get(k, "") for k in header] for r in rows])
    write_json(out / "config.json", {"every": args.every, "models": args.models})
    return 0


if __name__ == "__main__":
    sys.exit(main())
