"""Detection metrics: precision, recall and average precision (AP) at an IoU threshold.

The protocol is PASCAL VOC's (Everingham et al., IJCV 2010, sec. 4.2), all-points
interpolation as in VOC 2010 onwards:

1. Detections of all images are pooled and ranked by score, highest first.
2. Greedy matching, image by image, in that order: a detection is a true positive when its
   IoU with the best still-unmatched ground-truth box of its image is at least the threshold
   (0.5); that box is then used up, so a second detection of the same face is a false positive.
3. Precision and recall are computed at every distinct score (tied scores form one threshold,
   as in scikit-learn's ``precision_recall_curve``, so the order among ties cannot change the
   result and a detector with a constant score gets AP = precision × recall).
4. AP is the area under the precision envelope (precision made monotone from the right) over
   recall, summed over the recall steps.

``precision`` and ``recall`` reported next to AP are those of the detections at the method's
own operating threshold (AP may rank more, produced with a lower threshold). Boxes are (x0, y0, x1, y1), x = column, in
continuous pixel coordinates (area = (x1 - x0) · (y1 - y0)).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from firebot.detection.boxes import as_boxes, box_iou

IOU_THRESHOLD = 0.5
"""VOC's overlap criterion for a correct detection (Everingham et al. 2010, eq. 1)."""


def match_detections(boxes, scores, gt_boxes, iou_threshold: float = IOU_THRESHOLD) -> np.ndarray:
    """True-positive flags (N,) for one image's detections, matched greedily by score."""
    boxes = as_boxes(boxes)
    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    if len(scores) != len(boxes):
        raise ValueError(f"{len(boxes)} boxes but {len(scores)} scores")
    gt = as_boxes(gt_boxes, "gt_boxes")
    is_tp = np.zeros(len(boxes), dtype=bool)
    if len(boxes) == 0 or len(gt) == 0:
        return is_tp
    iou = box_iou(boxes, gt)
    unmatched = np.ones(len(gt), dtype=bool)
    for index in np.argsort(-scores, kind="stable"):
        candidates = np.where(unmatched, iou[index], -1.0)
        best = int(np.argmax(candidates))
        if candidates[best] >= iou_threshold:
            is_tp[index] = True
            unmatched[best] = False
    return is_tp


def precision_recall_curve(
    scores: np.ndarray, is_tp: np.ndarray, n_ground_truth: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(precision, recall, thresholds) at each distinct score, highest score first."""
    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    is_tp = np.asarray(is_tp, dtype=bool).reshape(-1)
    if n_ground_truth <= 0:
        raise ValueError("precision-recall needs at least one ground-truth box")
    if len(scores) == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    order = np.argsort(-scores, kind="stable")
    scores, is_tp = scores[order], is_tp[order]
    tp = np.cumsum(is_tp)
    fp = np.cumsum(~is_tp)
    # The last index of each run of equal scores: a threshold keeps all ties or none.
    last_of_tie = np.r_[np.diff(scores) != 0, True]
    tp, fp = tp[last_of_tie], fp[last_of_tie]
    return tp / (tp + fp), tp / n_ground_truth, scores[last_of_tie]


def average_precision(precision: np.ndarray, recall: np.ndarray) -> float:
    """VOC all-points AP: area under the precision envelope over recall."""
    precision = np.asarray(precision, dtype=np.float64)
    recall = np.asarray(recall, dtype=np.float64)
    if precision.shape != recall.shape:
        raise ValueError(f"precision {precision.shape} and recall {recall.shape} differ")
    if len(recall) == 0:
        return 0.0
    if np.any(np.diff(recall) < 0):
        raise ValueError("recall must be non-decreasing (points ordered by falling score)")
    mrec = np.r_[0.0, recall, 1.0]
    mpre = np.r_[0.0, precision, 0.0]
    # Envelope: the best precision at this recall or any higher one (VOC devkit).
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    steps = np.nonzero(mrec[1:] != mrec[:-1])[0]
    return float(np.sum((mrec[steps + 1] - mrec[steps]) * mpre[steps + 1]))


@dataclass
class DetectionMetrics:
    """A method's result on one dataset."""

    ap: float
    """Average precision at the IoU threshold (VOC all-points)."""
    precision: float
    """True positives / detections at the operating threshold (0 when there are none)."""
    recall: float
    """True positives / ground-truth boxes."""
    n_images: int
    n_ground_truth: int
    n_detections: int
    """Detections at the operating threshold."""
    n_true_positives: int
    """True positives at the operating threshold."""
    iou_threshold: float = IOU_THRESHOLD
    precision_curve: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    recall_curve: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    def row(self) -> dict[str, float | int]:
        """The scalar fields, for a CSV / JSON row."""
        return {
            "precision": round(self.precision, 6),
            "recall": round(self.recall, 6),
            "ap": round(self.ap, 6),
            "n_images": self.n_images,
            "n_ground_truth": self.n_ground_truth,
            "n_detections": self.n_detections,
            "n_true_positives": self.n_true_positives,
        }


def evaluate_detections(
    predictions: Sequence[tuple[np.ndarray, np.ndarray]],
    ground_truths: Sequence[np.ndarray],
    iou_threshold: float = IOU_THRESHOLD,
    operating_threshold: float = -np.inf,
) -> DetectionMetrics:
    """Pool per-image (boxes, scores) against per-image ground-truth boxes.

    AP ranks every detection given; ``precision`` and ``recall`` count only those scoring at
    least ``operating_threshold`` (the method's own decision threshold, when the detections
    were produced with a lower one to trace the whole precision-recall curve).
    """
    if len(predictions) != len(ground_truths):
        raise ValueError(
            f"{len(predictions)} images of predictions but {len(ground_truths)} of ground truth"
        )
    if not 0.0 < iou_threshold <= 1.0:
        raise ValueError(f"iou_threshold must be in (0, 1], got {iou_threshold}")
    all_scores, all_tp = [], []
    n_gt = 0
    for (boxes, scores), gt in zip(predictions, ground_truths, strict=True):
        gt = as_boxes(gt, "gt_boxes")
        n_gt += len(gt)
        all_tp.append(match_detections(boxes, scores, gt, iou_threshold))
        all_scores.append(np.asarray(scores, dtype=np.float64).reshape(-1))
    if n_gt == 0:
        raise ValueError("the dataset has no ground-truth boxes; AP is undefined")
    scores = np.concatenate(all_scores) if all_scores else np.zeros(0)
    is_tp = np.concatenate(all_tp) if all_tp else np.zeros(0, dtype=bool)
    precision, recall, _ = precision_recall_curve(scores, is_tp, n_gt)
    operating = scores >= operating_threshold
    n_det = int(operating.sum())
    n_tp = int(is_tp[operating].sum())
    return DetectionMetrics(
        ap=average_precision(precision, recall),
        precision=n_tp / n_det if n_det else 0.0,
        recall=n_tp / n_gt,
        n_images=len(ground_truths),
        n_ground_truth=n_gt,
        n_detections=n_det,
        n_true_positives=n_tp,
        iou_threshold=iou_threshold,
        precision_curve=precision,
        recall_curve=recall,
    )


def operating_points(
    predictions: Sequence[tuple[np.ndarray, np.ndarray]],
    ground_truths: Sequence[np.ndarray],
    iou_threshold: float = IOU_THRESHOLD,
    min_precision: float = 0.9,
) -> dict[str, dict[str, float]]:
    """Two candidate default thresholds from the pooled precision-recall curve:

    - ``best_f1``: the score threshold with the highest F1 = 2PR / (P + R);
    - ``precision_floor``: the lowest threshold whose precision is at least ``min_precision``
      (the most recall at that precision), or the best-precision threshold when none is.

    Each is ``{"threshold", "precision", "recall", "f1"}``.
    """
    all_scores, all_tp, n_gt = [], [], 0
    for (boxes, scores), gt in zip(predictions, ground_truths, strict=True):
        gt = as_boxes(gt, "gt_boxes")
        n_gt += len(gt)
        all_tp.append(match_detections(boxes, scores, gt, iou_threshold))
        all_scores.append(np.asarray(scores, dtype=np.float64).reshape(-1))
    precision, recall, thresholds = precision_recall_curve(
        np.concatenate(all_scores), np.concatenate(all_tp), n_gt
    )
    if len(thresholds) == 0:
        raise ValueError("no detections: no operating point to choose")
    f1 = np.divide(
        2 * precision * recall,
        precision + recall,
        out=np.zeros_like(precision),
        where=precision + recall > 0,
    )

    def point(i: int) -> dict[str, float]:
        return {
            "threshold": float(thresholds[i]),
            "precision": float(precision[i]),
            "recall": float(recall[i]),
            "f1": float(f1[i]),
        }

    good = np.flatnonzero(precision >= min_precision)
    floor = int(good[-1]) if len(good) else int(np.argmax(precision))
    return {"best_f1": point(int(np.argmax(f1))), "precision_floor": point(floor)}
