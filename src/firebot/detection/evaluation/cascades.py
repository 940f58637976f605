"""Classical cascade face detectors, the baselines our CNN is measured against.

Two real detectors, run on the same images as the CNN:

- OpenCV's Haar cascade (Viola & Jones 2001, ``haarcascade_frontalface_default.xml``) through
  ``detectMultiScale3(..., outputRejectLevels=True)``. Its score is the ``levelWeights`` value,
  the boosted sum of the last stage a grouped detection reached: the confidence OpenCV itself
  exposes, so it ranks detections for a precision-recall curve.
- scikit-image's multi-block LBP cascade (``lbp_frontal_face_cascade_filename()``,
  ``skimage.feature.Cascade``). scikit-image returns no score, so we ask it for the raw windows
  (an intersection threshold above 1 turns its grouping off), group them with the same rule it
  uses, and score each group by its neighbour count (how many raw windows it merged), the
  quantity its ``min_neighbor_number`` thresholds. Raw windows are sorted first: scikit-image's
  own order depends on OpenMP thread scheduling and would make the grouping non-deterministic.

Both take a grey image (H, W) float in [0, 1] or uint8 and return ``(boxes (N, 4) float64 as
x0, y0, x1, y1 with x = column, scores (N,) float64)``.

OpenCV (``opencv-python-headless<5``, a dependency) is imported lazily, through ``detection.verify``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firebot.detection.verify import grey_uint8  # noqa: F401
from firebot.detection.verify import import_cv2 as _import_cv2


def _xywh_to_xyxy(rects: np.ndarray) -> np.ndarray:
    rects = np.asarray(rects, dtype=np.float64).reshape(-1, 4)
    return np.column_stack(
        [rects[:, 0], rects[:, 1], rects[:, 0] + rects[:, 2], rects[:, 1] + rects[:, 3]]
    )


@dataclass
class HaarCascadeConfig:
    """OpenCV ``detectMultiScale3`` settings (OpenCV's documented defaults)."""

    scale_factor: float = 1.1
    """Pyramid step between scales (OpenCV default 1.1)."""
    min_neighbors: int = 3
    """Raw windows a group needs to be kept (OpenCV default 3)."""
    min_size: int = 24
    """Smallest face side in pixels searched (the cascade's 24×24 training window)."""


class HaarCascadeDetector:
    """OpenCV's frontal-face Haar cascade, scored by its ``levelWeights``."""

    name = "haar_cascade"

    def __init__(self, config: HaarCascadeConfig | None = None):
        self.config = config or HaarCascadeConfig()
        cv2 = _import_cv2()
        path = cv2.data.haarcascades + "haarcascade_frontalface_default.xml"
        self._cascade = cv2.CascadeClassifier(path)
        if self._cascade.empty():
            raise OSError(f"OpenCV could not load the Haar cascade {path!r}")

    def __call__(self, grey: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        image = grey_uint8(grey)
        cfg = self.config
        size = (cfg.min_size, cfg.min_size)
        if image.shape[0] < cfg.min_size or image.shape[1] < cfg.min_size:
            return np.zeros((0, 4)), np.zeros(0)
        rects, _levels, weights = self._cascade.detectMultiScale3(
            image,
            scaleFactor=cfg.scale_factor,
            minNeighbors=cfg.min_neighbors,
            minSize=size,
            outputRejectLevels=True,
        )
        if len(rects) == 0:
            return np.zeros((0, 4)), np.zeros(0)
        boxes = _xywh_to_xyxy(rects)
        scores = np.asarray(weights, dtype=np.float64).reshape(-1)
        # OpenCV's threads return the groups in a varying order; fix it (score, then place).
        order = np.lexsort((boxes[:, 1], boxes[:, 0], -scores))
        return boxes[order], scores[order]


@dataclass
class LBPCascadeConfig:
    """scikit-image ``Cascade.detect_multi_scale`` settings (its gallery example's values)."""

    scale_factor: float = 1.2
    """Pyramid step between scales (scikit-image example: 1.2)."""
    step_ratio: float = 1.0
    """Sliding step as a fraction of the scale (1 = exhaustive, scikit-image example)."""
    min_size: int = 24
    """Smallest face side in pixels searched."""
    min_neighbor_number: int = 4
    """Raw windows a group needs to be kept (scikit-image default 4)."""
    intersection_score_threshold: float = 0.5
    """Intersection / smaller area above which a window joins a group (scikit-image default)."""


def group_windows(
    rects: np.ndarray, intersection_score_threshold: float = 0.5
) -> tuple[np.ndarray, np.ndarray]:
    """Group raw (r, c, width, height) windows as scikit-image's cascade does.

    Each window joins the existing group whose (integer) mean window it overlaps most, if
    intersection / smaller area exceeds the threshold; otherwise it starts a new group.
    Returns (mean windows (G, 4) as r, c, width, height; member counts (G,)).
    """
    rects = np.asarray(rects, dtype=np.int64).reshape(-1, 4)
    sums = np.zeros((len(rects), 4), dtype=np.int64)  # per group: sum of member windows
    counts = np.zeros(len(rects), dtype=np.int64)
    n_groups = 0
    for rect in rects:
        # The windows are sequential by nature (a group's mean moves as it grows); the
        # comparison against every current group is vectorised.
        means = sums[:n_groups] // counts[:n_groups, None]  # scikit-image keeps integer means
        rows = np.minimum(rect[0] + rect[3], means[:, 0] + means[:, 3]) - np.maximum(
            rect[0], means[:, 0]
        )
        cols = np.minimum(rect[1] + rect[2], means[:, 1] + means[:, 2]) - np.maximum(
            rect[1], means[:, 1]
        )
        smaller = np.minimum(rect[2] * rect[3], means[:, 2] * means[:, 3])
        # Guard: a degenerate zero-area mean window overlaps nothing.
        scores = np.where(
            smaller > 0,
            np.maximum(rows, 0) * np.maximum(cols, 0) / np.maximum(smaller, 1),
            0.0,
        )
        if n_groups and scores.max() > intersection_score_threshold:
            best = int(np.argmax(scores))
            sums[best] += rect
            counts[best] += 1
        else:
            sums[n_groups] = rect
            counts[n_groups] = 1
            n_groups += 1
    sums, counts = sums[:n_groups], counts[:n_groups]
    return sums // np.maximum(counts, 1)[:, None], counts


class LBPCascadeDetector:
    """scikit-image's multi-block LBP frontal-face cascade, scored by neighbour count."""

    name = "lbp_cascade"

    def __init__(self, config: LBPCascadeConfig | None = None):
        from skimage.data import lbp_frontal_face_cascade_filename
        from skimage.feature import Cascade

        self.config = config or LBPCascadeConfig()
        self._cascade = Cascade(lbp_frontal_face_cascade_filename())

    def __call__(self, grey: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        image = grey_uint8(grey).astype(np.float32) / 255.0
        cfg = self.config
        if image.shape[0] < cfg.min_size or image.shape[1] < cfg.min_size:
            return np.zeros((0, 4)), np.zeros(0)
        raw = self._cascade.detect_multi_scale(
            image,
            scale_factor=cfg.scale_factor,
            step_ratio=cfg.step_ratio,
            min_size=(cfg.min_size, cfg.min_size),
            max_size=image.shape,
            min_neighbor_number=1,
            # Above 1 no two windows merge: we get every raw window and group them ourselves.
            intersection_score_threshold=1.5,
        )
        if not raw:
            return np.zeros((0, 4)), np.zeros(0)
        rects = np.array([[d["r"], d["c"], d["width"], d["height"]] for d in raw], np.int64)
        rects = rects[np.lexsort((rects[:, 1], rects[:, 0], rects[:, 2]))]
        means, counts = group_windows(rects, cfg.intersection_score_threshold)
        keep = counts >= cfg.min_neighbor_number
        means, counts = means[keep], counts[keep]
        # (r, c, w, h) -> (x0, y0, x1, y1) with x = column.
        xywh = np.column_stack([means[:, 1], means[:, 0], means[:, 2], means[:, 3]])
        return _xywh_to_xyxy(xywh), counts.astype(np.float64)
