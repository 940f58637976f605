"""Box geometry, in one place: validation, IoU, non-maximum suppression, window ↔ face offsets.

A box is (x0, y0, x1, y1) in continuous pixel coordinates, x = column; area = (x1 − x0)·(y1 − y0).
Detection's runtime (``detector``, ``refine``), its training and its evaluation all use these.
"""

from __future__ import annotations

import numpy as np

THERMAL_BOX_CONTEXT = 1.25
"""thermal_faces_boxes face boxes are widened by this factor to cover the whole head: the
classifier's thermal window. ``detector`` divides a thermal-alone box by it to give back the
YOLO (skin-tight) convention."""


def as_boxes(boxes, name: str = "boxes") -> np.ndarray:
    """Validate and return boxes as (N, 4) float64 with x1 >= x0, y1 >= y0."""
    arr = np.asarray(boxes, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 4))
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"{name} must have shape (N, 4) as x0, y0, x1, y1, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contain NaN or infinite coordinates")
    if np.any(arr[:, 2] < arr[:, 0]) or np.any(arr[:, 3] < arr[:, 1]):
        raise ValueError(f"{name} need x1 >= x0 and y1 >= y0 (x0, y0, x1, y1 order)")
    return arr


def box_iou(boxes_a, boxes_b) -> np.ndarray:
    """Intersection over union of every pair: (N, 4), (M, 4) -> (N, M)."""
    a = as_boxes(boxes_a, "boxes_a")
    b = as_boxes(boxes_b, "boxes_b")
    x0 = np.maximum(a[:, None, 0], b[None, :, 0])
    y0 = np.maximum(a[:, None, 1], b[None, :, 1])
    x1 = np.minimum(a[:, None, 2], b[None, :, 2])
    y1 = np.minimum(a[:, None, 3], b[None, :, 3])
    intersection = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b[None, :] - intersection
    # Guard: two zero-area boxes have union 0; their IoU is 0, not NaN.
    return np.divide(intersection, union, out=np.zeros_like(intersection), where=union > 0)


def nms(
    boxes: np.ndarray,
    scores: np.ndarray,
    iou: float,
    limit: int | None = None,
    containment: float = 1.0,
) -> np.ndarray:
    """Greedy non-maximum suppression; indices of the kept boxes, best first.

    A box is also dropped when more than ``containment`` of its own area lies inside a better
    box (a nose-and-mouth window inside a detected face has a small IoU with it)."""
    order = np.argsort(-scores, kind="stable")
    x0, y0, x1, y1 = boxes.T
    area = (x1 - x0) * (y1 - y0)
    keep = []
    while order.size and (limit is None or len(keep) < limit):
        i = order[0]
        keep.append(i)
        rest = order[1:]
        w = np.clip(np.minimum(x1[i], x1[rest]) - np.maximum(x0[i], x0[rest]), 0, None)
        h = np.clip(np.minimum(y1[i], y1[rest]) - np.maximum(y0[i], y0[rest]), 0, None)
        inter = w * h
        union = area[i] + area[rest] - inter
        inside = inter / np.maximum(area[rest], 1e-12)
        order = rest[(inter / np.maximum(union, 1e-12) <= iou) & (inside <= containment)]
    return np.array(keep, dtype=np.int64)


def as_positive_boxes(boxes, name: str = "boxes") -> np.ndarray:
    """``as_boxes`` with a positive width and height (offsets take their log)."""
    boxes = as_boxes(boxes, name)
    if np.any(boxes[:, 2] <= boxes[:, 0]) or np.any(boxes[:, 3] <= boxes[:, 1]):
        raise ValueError(f"{name} must have x1 > x0 and y1 > y0 in every row")
    return boxes


def box_offsets(windows, faces) -> np.ndarray:
    """The (N, 4) regression targets that move each window onto its face (both (N, 4)):
    centre difference / window size (x, y), log size ratio (x, y)."""
    windows, faces = as_positive_boxes(windows, "windows"), as_positive_boxes(faces, "faces")
    if windows.shape != faces.shape:
        raise ValueError(f"windows {windows.shape} and faces {faces.shape} must match")
    size_w, size_f = windows[:, 2:] - windows[:, :2], faces[:, 2:] - faces[:, :2]
    centre_w = (windows[:, :2] + windows[:, 2:]) / 2
    centre_f = (faces[:, :2] + faces[:, 2:]) / 2
    return np.concatenate([(centre_f - centre_w) / size_w, np.log(size_f / size_w)], axis=1)


def apply_offsets(windows, offsets) -> np.ndarray:
    """The boxes that ``offsets`` (N, 4) (see ``box_offsets``) make of ``windows`` (N, 4)."""
    windows = as_positive_boxes(windows, "windows")
    offsets = np.asarray(offsets, dtype=np.float64)
    if offsets.shape != windows.shape:
        raise ValueError(f"offsets {offsets.shape} must match windows {windows.shape}")
    size = windows[:, 2:] - windows[:, :2]
    centre = (windows[:, :2] + windows[:, 2:]) / 2 + offsets[:, :2] * size
    half = size * np.exp(offsets[:, 2:]) / 2
    return np.concatenate([centre - half, centre + half], axis=1)
