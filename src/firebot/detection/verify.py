"""A second opinion on a visible image alone: do OpenCV's Haar cascades see a face there too?

The window CNN's confident false boxes on real photographs are things no face detector of
another kind would call a face: a white napkin on a dinner table, a kettle, a car's lamp. Its
true boxes are faces that the boosted Haar cascades of Viola & Jones (frontal, frontal "alt2",
profile, the profile one mirrored as well) fire on, at the box's place and size, in some raw
window: the cascades are run on the box's neighbourhood only, with no neighbour grouping
(``minNeighbors=0``), so a single window reaching the last stage counts.

``CascadeCheck.agrees(grey, boxes)`` returns, per box, whether any cascade window overlaps it by
at least ``CascadeCheckConfig.min_iou``. Measured with the shipped window detector, four
refiner passes, never on dlib's photos (``benchmarks/RESULTS.md``, "A second opinion"):

- ``lfw_val`` (validation faces_lfw photos in held-out scenes): all 461 of its true boxes from
  score 0.3 agree, 25 % of its false ones (``benchmarks/bench_cascade_check.py``);
- Tufts' pose set (faces_rgbt visible, nine head turns from left to right profile, 581 crops):
  all 533 faces found at score ≥ 0.5 agree, the profiles too.

It is a check of the visible camera alone: the thermal camera, the pair and the fused frames of
the mission are not grey photographs of the kind the cascades were trained on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firebot.detection.boxes import as_boxes, box_iou

_OPENCV_HINT = (
    "OpenCV is needed for the Haar cascades; install it with "
    "pip install 'opencv-python-headless<5' (or pip install -e '.[dev]')"
)


def import_cv2():
    """OpenCV with its bundled cascades (``cv2.data``), or an ImportError saying how to get it."""
    try:
        import cv2
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise ImportError(_OPENCV_HINT) from error
    if not hasattr(cv2, "data"):  # pragma: no cover - opencv>=5 drops the bundled cascades
        raise ImportError(f"this OpenCV ({cv2.__version__}) has no cv2.data; {_OPENCV_HINT}")
    return cv2


def grey_uint8(image: np.ndarray) -> np.ndarray:
    """A grey (H, W) image as uint8; float input must lie in [0, 1]."""
    image = np.asarray(image)
    if image.ndim != 2:
        raise ValueError(f"cascade detectors take a grey (H, W) image, got shape {image.shape}")
    if image.dtype == np.uint8:
        return image
    if not np.issubdtype(image.dtype, np.floating):
        raise TypeError(f"image dtype must be uint8 or float in [0, 1], got {image.dtype}")
    if image.size and (np.nanmin(image) < 0.0 or np.nanmax(image) > 1.0):
        raise ValueError(
            f"float image values must lie in [0, 1], got [{image.min():.3g}, {image.max():.3g}]"
        )
    return np.round(image * 255.0).astype(np.uint8)


CASCADE_FILES = (
    ("haarcascade_frontalface_default.xml", False),
    ("haarcascade_frontalface_alt2.xml", False),
    ("haarcascade_profileface.xml", False),
    ("haarcascade_profileface.xml", True),  # the profile cascade sees faces turned one way
)
"""OpenCV's bundled cascades (``cv2.data.haarcascades``) and whether each is run mirrored."""


@dataclass(frozen=True)
class CascadeCheckConfig:
    """Where and how the cascades look for a face at a box."""

    context: float = 2.0
    """The neighbourhood searched: a square this many times the box's longer side, centred on it."""
    face_px: int = 96
    """The neighbourhood is resized so that the box's side is this many pixels (the cascades'
    24-px window then steps over it finely, whatever the photo's scale)."""
    size_range: tuple[float, float] = (0.5, 2.0)
    """Cascade windows from this × to this × the box's side are searched."""
    scale_factor: float = 1.1
    """Pyramid step between window sizes (OpenCV's default)."""
    min_iou: float = 0.5
    """A window overlapping the box by at least this IoU agrees with it. The largest that keeps
    every true box of the visible validation scenes and every Tufts pose-set face found (0.3 /
    0.4 / 0.5 / 0.6 / 0.7: false boxes agreed 35 / 30 / 25 / 17 / 9 %; 0.6 loses two profiles,
    0.7 fourteen faces and 0.7 % of the true boxes)."""

    def __post_init__(self):
        if self.context < 1.0:
            raise ValueError(f"context must be >= 1 (the box itself), got {self.context}")
        if self.face_px < 24:
            raise ValueError(f"face_px must be >= 24 (the cascades' window), got {self.face_px}")
        lo, hi = self.size_range
        if not 0 < lo < hi:
            raise ValueError(
                f"size_range must be (low, high) with 0 < low < high, got {self.size_range}"
            )
        if self.scale_factor <= 1.0:
            raise ValueError(f"scale_factor must be > 1, got {self.scale_factor}")
        if not 0.0 < self.min_iou <= 1.0:
            raise ValueError(f"min_iou must be in (0, 1], got {self.min_iou}")


class CascadeCheck:
    """OpenCV's face cascades, loaded once, asked about given boxes."""

    def __init__(self, config: CascadeCheckConfig | None = None):
        self.config = config or CascadeCheckConfig()
        self._cv2 = cv2 = import_cv2()
        self._cascades = []
        for name, mirrored in CASCADE_FILES:
            path = cv2.data.haarcascades + name
            cascade = cv2.CascadeClassifier(path)
            if cascade.empty():
                raise OSError(f"OpenCV could not load the Haar cascade {path!r}")
            self._cascades.append((cascade, mirrored))

    def agrees(self, grey: np.ndarray, boxes) -> np.ndarray:
        """(N,) bool: whether a cascade window lies on each box (x0, y0, x1, y1) of ``grey``
        (H, W), uint8 or float in [0, 1]."""
        image = grey_uint8(grey)
        boxes = as_boxes(boxes, "boxes")
        return np.array([self._agrees_one(image, box) for box in boxes], dtype=bool)

    def _agrees_one(self, image: np.ndarray, box: np.ndarray) -> bool:
        cv2, cfg = self._cv2, self.config
        side = float(max(box[2] - box[0], box[3] - box[1]))
        if side <= 0:
            return False
        cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
        half = cfg.context * side / 2
        x0, x1 = int(max(0, np.floor(cx - half))), int(min(image.shape[1], np.ceil(cx + half)))
        y0, y1 = int(max(0, np.floor(cy - half))), int(min(image.shape[0], np.ceil(cy + half)))
        if x1 - x0 < 2 or y1 - y0 < 2:
            return False
        scale = cfg.face_px / side
        width, height = max(1, round((x1 - x0) * scale)), max(1, round((y1 - y0) * scale))
        interpolation = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
        roi = cv2.resize(image[y0:y1, x0:x1], (width, height), interpolation=interpolation)
        lo, hi = (max(24, round(f * cfg.face_px)) for f in cfg.size_range)
        for cascade, mirrored in self._cascades:
            view = np.ascontiguousarray(roi[:, ::-1]) if mirrored else roi
            # with reject levels out, as the cascade baseline is run (``evaluation.cascades``):
            # the windows that reach the cascade's last stage
            rects, _levels, _weights = cascade.detectMultiScale3(
                view, scaleFactor=cfg.scale_factor, minNeighbors=0, minSize=(lo, lo),
                maxSize=(hi, hi), outputRejectLevels=True,
            )  # fmt: skip
            rects = np.asarray(rects, dtype=np.float64).reshape(-1, 4)
            if not len(rects):
                continue
            if mirrored:
                rects[:, 0] = width - rects[:, 0] - rects[:, 2]
            found = np.column_stack([
                x0 + rects[:, 0] / scale, y0 + rects[:, 1] / scale,
                x0 + (rects[:, 0] + rects[:, 2]) / scale, y0 + (rects[:, 1] + rects[:, 3]) / scale,
            ])  # fmt: skip
            if (box_iou(box[None, :], found) >= cfg.min_iou).any():
                return True
        return False


__all__ = ["CASCADE_FILES", "CascadeCheck", "CascadeCheckConfig", "grey_uint8", "import_cv2"]
