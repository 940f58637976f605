"""The Haar cascades' second opinion on a visible image alone (``detection/verify.py``): how
often they agree with the window detector's true and false boxes, on data never used to pick it
against dlib's photos.

Sets:
- ``lfw_val``: validation faces_lfw photos pasted into held-out scenes (200 frames, 500 faces);
  every box the detector reports from score 0.3 (four refiner passes), true at IoU ≥ 0.5;
- ``tufts_pose``: faces_rgbt visible pose set (``*-TD-A-k``, k = 0 … 8 from left to right
  profile), each crop 100 px on a grey 240 px frame; the best box on the face, if any scores
  ≥ 0.5.

    python benchmarks/bench_cascade_check.py --out runs/cascade_check [--data DIR]

Writes ``cascade_check.csv`` (one row per box) and ``summary.json``; prints a Markdown table.
"""

from __future__ import annotations

import argparse
import re
import sys

import numpy as np


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--data", default=None)
    args = parser.parse_args(argv)

    import torch
    from PIL import Image
    from tqdm import tqdm

    from firebot._io import prepare_out_dir, write_csv, write_json
    from firebot.detection.boxes import box_iou
    from firebot.detection.detector import Detector
    from firebot.detection.evaluation.datasets import shared_data_root
    from firebot.detection.evaluation.metrics import match_detections
    from firebot.detection.paired import PairedConfig
    from firebot.detection.training.singleshot import visible_validation_scenes
    from firebot.detection.verify import CascadeCheck

    torch.set_num_threads(1)
    window, check = Detector.load(), CascadeCheck()
    passes = PairedConfig().visible_alone_refine_passes
    rows = []
    for i, scene in enumerate(tqdm(visible_validation_scenes(args.data), desc="lfw_val")):
        found = window.detect(visible=scene.visible, score_threshold=0.3, refine_passes=passes)
        if not found:
            continue
        boxes = np.array([d.box for d in found])
        scores = np.array([d.score for d in found])
        true = match_detections(boxes, scores, scene.boxes, 0.5)
        agree = check.agrees(scene.visible, boxes)
        rows += [["lfw_val", str(i), -1, float(s), bool(t), bool(a)]
                 for s, t, a in zip(scores, true, agree, strict=True)]  # fmt: skip
    folder = shared_data_root(args.data) / "faces_rgbt" / "visible"
    files = sorted(folder.glob("*-TD-A-*.jpg"))
    if not files:
        raise FileNotFoundError(f"no faces_rgbt pose-set crops (*-TD-A-*.jpg) in {folder}")
    face = np.array([[80.0, 78.0, 160.0, 168.0]])  # the face inside the pasted head crop
    for path in tqdm(files, desc="tufts_pose"):
        pose = int(re.search(r"-A-(\d+)", path.name).group(1))
        crop = np.asarray(Image.open(path).convert("L").resize((100, 100)), np.float32) / 255
        frame = np.full((240, 240), 0.45, np.float32)
        frame[70:170, 70:170] = crop
        found = window.detect(visible=frame, score_threshold=0.3, refine_passes=passes)
        on_face = [d for d in found if box_iou(np.array([d.box]), face)[0, 0] >= 0.25]
        best = max(on_face, key=lambda d: d.score, default=None)
        if best is None or best.score < 0.5:
            rows.append(["tufts_pose", path.name, pose, np.nan, False, False])
            continue
        agree = bool(check.agrees(frame, [best.box])[0])
        rows.append(["tufts_pose", path.name, pose, float(best.score), True, agree])
    out = prepare_out_dir(args.out)
    header = ["set", "image", "pose", "score", "true_face", "cascades_agree"]
    write_csv(out / "cascade_check.csv", header, rows)
    summary = {}
    lfw = [r for r in rows if r[0] == "lfw_val"]
    for label, want in (("true", True), ("false", False)):
        kept = [r[5] for r in lfw if r[4] == want]
        summary[f"lfw_val_{label}_boxes"] = len(kept)
        summary[f"lfw_val_{label}_agree"] = int(sum(kept))
    tufts = [r for r in rows if r[0] == "tufts_pose"]
    summary["tufts_by_pose"] = {
        str(k): {"crops": sum(r[2] == k for r in tufts),
                 "found": sum(r[2] == k and r[4] for r in tufts),
                 "agree": sum(r[2] == k and r[5] for r in tufts)}
        for k in sorted({r[2] for r in tufts})
    }  # fmt: skip
    write_json(out / "summary.json", summary)
    print("| set | boxes | the cascades agree |")
    print("|---|---|---|")
    for label in ("true", "false"):
        n, k = summary[f"lfw_val_{label}_boxes"], summary[f"lfw_val_{label}_agree"]
        print(f"| lfw_val, {label} boxes from 0.3 | {n} | {k} ({k / max(n, 1):.1%}) |")
    for pose, c in summary["tufts_by_pose"].items():
        print(f"| Tufts pose {pose}: faces found at ≥ 0.5 of {c['crops']} | {c['found']} | {c['agree']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
