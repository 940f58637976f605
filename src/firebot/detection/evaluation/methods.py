"""The detectors under evaluation, behind one interface, and the loop that runs them.

A *method* is called on a :class:`~firebot.detection.evaluation.datasets.BoxedScene` and returns
``(boxes (N, 4), scores (N,))``. It also names its ``operating_threshold``: detections scoring
below it trace the rest of the precision-recall curve for AP, but are not what the method
would report, so precision and recall leave them out.

- ``cnn``: our detector (``Detector.detect``), given every image the scene has (visible and
  thermal → Kalman-fused first). It is run with ``score_threshold=sweep_threshold`` (0.05) for
  the curve; its operating threshold is the model's classification threshold.
- ``haar_cascade``: OpenCV's, on the visible image (grey), or the thermal one when that is all
  the scene has. Scores are its ``levelWeights``; every returned box is an operating one.
- ``haar_cascade_n1``: the same with ``minNeighbors=1``. OpenCV's score cannot recover the
  windows its grouping dropped, so a longer curve needs a second run; on our data this setting
  gives Haar its highest AP (e.g. dlib photos 0.80 vs 0.72 at the default 3), and the CNN is
  compared with the better of the two.
- ``lbp_cascade``: scikit-image's, same images. Run with ``min_neighbor_number=1`` for the
  curve (score = neighbour count); its operating threshold is its default of 4 neighbours.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from firebot.detection.evaluation.cascades import (
    HaarCascadeConfig,
    HaarCascadeDetector,
    LBPCascadeConfig,
    LBPCascadeDetector,
)
from firebot.detection.evaluation.datasets import BoxedScene
from firebot.detection.evaluation.metrics import (
    IOU_THRESHOLD,
    DetectionMetrics,
    evaluate_detections,
)


class SceneMethod(Protocol):
    name: str
    operating_threshold: float

    def __call__(self, scene: BoxedScene) -> tuple[np.ndarray, np.ndarray]: ...


class CascadeMethod:
    """A grey-image cascade detector run on the scene's visible (else thermal) image."""

    def __init__(self, detector, operating_threshold: float = -np.inf):
        self.detector = detector
        self.name = detector.name
        self.operating_threshold = float(operating_threshold)

    def __call__(self, scene: BoxedScene) -> tuple[np.ndarray, np.ndarray]:
        return self.detector(scene.grey())


def haar_method(config: HaarCascadeConfig | None = None, name: str | None = None) -> CascadeMethod:
    """OpenCV's Haar cascade (default: its default settings, ``minNeighbors=3``)."""
    method = CascadeMethod(HaarCascadeDetector(config))
    method.name = name or method.name
    return method


def lbp_method(config: LBPCascadeConfig | None = None) -> CascadeMethod:
    """scikit-image's LBP cascade, swept from 1 neighbour, operating at ``min_neighbor_number``."""
    config = config or LBPCascadeConfig()
    sweep = replace(config, min_neighbor_number=1)
    return CascadeMethod(LBPCascadeDetector(sweep), config.min_neighbor_number)


class CNNMethod:
    """Our detector: ``Detector.detect(visible=..., thermal=...)`` with a low sweep threshold."""

    def __init__(self, detector, sweep_threshold: float = 0.05, name: str = "cnn"):
        if not 0.0 <= sweep_threshold <= detector.threshold:
            raise ValueError(
                f"sweep_threshold {sweep_threshold} must lie in [0, the model's threshold "
                f"{detector.threshold}]"
            )
        self.detector = detector
        self.name = name
        self.sweep_threshold = float(sweep_threshold)
        self.operating_threshold = float(detector.threshold)

    def __call__(self, scene: BoxedScene) -> tuple[np.ndarray, np.ndarray]:
        detections = self.detector.detect(
            visible=scene.visible, thermal=scene.thermal, score_threshold=self.sweep_threshold
        )
        if not detections:
            return np.zeros((0, 4)), np.zeros(0)
        boxes = np.array([d.box for d in detections], dtype=np.float64)
        return boxes, np.array([d.score for d in detections], dtype=np.float64)


def load_cnn_method(weights=None, sweep_threshold: float = 0.05, name: str = "cnn") -> CNNMethod:
    """Load a trained detector (None → the shipped default weights) as a method."""
    from firebot.detection.detector import Detector

    return CNNMethod(Detector.load(weights), sweep_threshold, name)


def run_method(
    method: SceneMethod, scenes: Sequence[BoxedScene], progress: bool = False, desc: str = ""
) -> tuple[list[tuple[np.ndarray, np.ndarray]], float]:
    """Each scene's (boxes, scores) and the mean seconds per scene."""
    from tqdm import tqdm

    predictions = []
    start = time.perf_counter()
    for scene in tqdm(scenes, desc=desc or method.name, disable=not progress, leave=False):
        boxes, scores = method(scene)
        predictions.append(
            (
                np.asarray(boxes, np.float64).reshape(-1, 4),
                np.asarray(scores, np.float64).reshape(-1),
            )
        )
    seconds = (time.perf_counter() - start) / max(len(scenes), 1)
    return predictions, seconds


@dataclass
class MethodResult:
    """One method on one dataset at one or more IoU thresholds."""

    dataset: str
    method: str
    metrics: DetectionMetrics
    """At IoU 0.5 (the acceptance criterion)."""
    ap_iou_03: float
    """AP at IoU 0.3: the same detections, a criterion insensitive to box conventions."""
    seconds_per_image: float

    def row(self) -> dict:
        return {
            "dataset": self.dataset,
            "method": self.method,
            **self.metrics.row(),
            "ap_iou_0.3": round(self.ap_iou_03, 6),
            "seconds_per_image": round(self.seconds_per_image, 4),
        }


def score_predictions(
    predictions: Sequence[tuple[np.ndarray, np.ndarray]],
    scenes: Sequence[BoxedScene],
    dataset: str,
    method_name: str,
    operating_threshold: float,
    seconds_per_image: float = float("nan"),
) -> MethodResult:
    """Score saved per-scene predictions at IoU 0.5 (and 0.3)."""
    gts = [s.boxes for s in scenes]
    metrics = evaluate_detections(predictions, gts, IOU_THRESHOLD, operating_threshold)
    loose = evaluate_detections(predictions, gts, 0.3, operating_threshold)
    return MethodResult(dataset, method_name, metrics, loose.ap, seconds_per_image)


def evaluate_method(
    method: SceneMethod,
    scenes: Sequence[BoxedScene],
    dataset: str,
    progress: bool = False,
) -> MethodResult:
    """Run ``method`` over ``scenes`` and score it at IoU 0.5 (and 0.3)."""
    predictions, seconds = run_method(method, scenes, progress, f"{dataset}/{method.name}")
    return score_predictions(
        predictions, scenes, dataset, method.name, method.operating_threshold, seconds
    )
