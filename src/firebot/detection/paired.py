"""Paired detection: both cameras read before any decision, never fused pixel by pixel first.

``PairedDetector.detect(visible, thermal)`` runs, by default (``PairedConfig.method``), the
single-shot pair model when it ships (``singleshot.py``: ``CentreNet`` over the visible and
registered thermal frames stacked as two channels, one pass per octave, boxes regressed in the
data's own convention). ``method="windows"`` runs the window detector's late fusion described
below, which was the default before the single-shot model and stays selectable
(``firebot detect --pipeline windows``). Both beat the better single camera on the clutter
benchmark; the single-shot model is the more accurate and 5–9× the faster
(``benchmarks/RESULTS.md``).

The windows method: each camera searched on its own, the boxes merged (late fusion).

The paper fuses the visible and thermal frames first (Kalman, per pixel) and searches the fused
frame. On cluttered frames that loses what the detector needs: a fused face is neither a
visible face nor a thermal one, and the fused frame scores below the better camera alone
(``benchmarks/RESULTS.md``, cluttered frames). The paired pipeline keeps both views:

1. the detector searches the visible frame and the registered thermal frame, each on its own,
   down to a low ``sweep_threshold`` (``Detector.detect_pair``: the same network, pyramid,
   denoising and NMS as ``detect``). The raw windows are kept (no box refiner) and each
   camera's are mapped onto the face box by a fixed ``*_box_map`` (scale and vertical shift);
2. **weighted box fusion** (WBF; Solovyev, Wang & Gabruseva, "Weighted boxes fusion", Image
   and Vision Computing 2021) clusters the boxes of both cameras by IoU. A cluster's box is
   the score-weighted mean of its members with per-camera coordinate weights (by default the
   thermal box when there is one: the warm head outlines the face more consistently than the
   visible window, which profiles and hair pull about). Its score is the weighted mean of each
   camera's best score, a camera without a box there counting 0, but at least
   ``lone_weight`` × the best camera's score: a face both cameras see outranks what one
   camera alone can claim, and a face one camera alone sees (smoke, glass) is still reported
   when that camera is sure;
3. a box containing two or more confident boxes (one spanning two people) is dropped, then
   ordinary NMS removes overlaps between clusters.

With one image only, ``detect`` is the plain detector on that image; a visible image alone
runs the window detector at its own operating point (``PairedConfig.visible_alone_*``: four
box-refiner passes, the best-F1 threshold of the visible validation scenes, and OpenCV's Haar
cascades as a second opinion on each box, ``verify.py``). All settings, the box
maps and the default threshold were chosen on the tuning draw of the cluttered set
(``evaluation.clutter.TUNING_SEED``, faces and backgrounds held out of training), never on the
benchmark draw.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from firebot.config import with_overrides
from firebot.detection.boxes import as_boxes, box_iou, nms
from firebot.detection.denoise import remove_impulse_noise
from firebot.detection.detector import WEIGHTS_DIR, Detection, Detector, prepare_frame

THERMAL_WEIGHTS = WEIGHTS_DIR / "thermal.safetensors"
"""A window model of the thermal camera (``firebot detector train --recipe thermal``), used for
a thermal image alone when it ships and the single-shot model below does not."""


def _shipped_single_shot(path):
    """The single-shot model at ``path`` when it ships, else None."""
    from firebot.detection.singleshot import SingleShotDetector

    return SingleShotDetector.load(path) if path.exists() else None


def pair_single_shot():
    """The shipped single-shot pair model (``singleshot.PAIR_CENTRE_WEIGHTS``), or None."""
    from firebot.detection.singleshot import PAIR_CENTRE_WEIGHTS

    return _shipped_single_shot(PAIR_CENTRE_WEIGHTS)


def visible_alone_detector():
    """The shipped single-shot model of the visible camera alone
    (``singleshot.VISIBLE_CENTRE_WEIGHTS``), or None (the window detector is used)."""
    from firebot.detection.singleshot import VISIBLE_CENTRE_WEIGHTS

    return _shipped_single_shot(VISIBLE_CENTRE_WEIGHTS)


def thermal_alone_detector(config=None):
    """The shipped detector for a thermal image alone: the single-shot ``CentreNet``
    (``singleshot.THERMAL_CENTRE_WEIGHTS``) when it ships, else ``THERMAL_WEIGHTS``, else None
    (the shared window model). ``config``: a ``DetectConfig`` for a window model."""
    from firebot.detection.singleshot import THERMAL_CENTRE_WEIGHTS

    if THERMAL_CENTRE_WEIGHTS.exists():
        return _shipped_single_shot(THERMAL_CENTRE_WEIGHTS)
    if THERMAL_WEIGHTS.exists():
        return Detector.load(THERMAL_WEIGHTS, config)
    return None


BoxMap = tuple[float, float, float, float]
"""(width ×, height ×, centre x shift / width, centre y shift / height) applied to a box."""


@dataclass
class PairedConfig:
    """Late-fusion options (chosen on the clutter set's tuning draw, see the module doc)."""

    method: str = "single-shot"
    """single-shot: a pair goes to the single-shot pair model (``singleshot.py``: one pass
    over both cameras stacked) when the detector has one; windows: each camera's window
    detections merged by weighted box fusion (the options below)."""
    single_shot_threshold: float | None = None
    """Threshold of the single-shot pair model; None: its card's (chosen on the tuning draw)."""
    score_threshold: float = 0.6
    """Report fused boxes scoring at least this: the shipped operating point. On the tuning
    draw (all noise levels pooled) the best-F1 threshold is 0.63 and precision stays >= 0.9
    down to 0.47, where it falls steeply (0.87 at 0.45); 0.6 keeps a margin from both."""
    sweep_threshold: float = 0.05
    """Each camera's detector keeps boxes down to this score before fusion."""
    visible_weight: float = 0.5
    """Weight of the visible camera's best score in a cluster's score."""
    thermal_weight: float = 0.5
    """Weight of the thermal camera's best score in a cluster's score."""
    visible_box_weight: float = 0.0
    """Weight of the visible boxes in a cluster's coordinates (× score). 0: a cluster with a
    thermal box takes the thermal box, and a visible box only stands alone."""
    thermal_box_weight: float = 1.0
    """Weight of the thermal boxes in a cluster's coordinates (× score)."""
    wbf_iou: float = 0.3
    """Boxes of the two cameras overlapping by at least this IoU are one face."""
    lone_weight: float = 0.7
    """A cluster scores at least this × its best camera's score: a face one camera alone sees
    (smoke hides it from the visible camera, glass from the thermal one) is still reported
    when that camera is sure (>= ``score_threshold`` / 0.7 = 0.86 by default)."""
    refine: bool = False
    """Run the box refiner on each camera's windows. Off: on the tuning draw the refiner's
    boxes (trained on frontal LFW faces and skin-tight thermal boxes) scatter more than the
    raw windows mapped by ``visible_box_map`` / ``thermal_box_map``."""
    visible_box_map: BoxMap = (1.17, 1.02, 0.0, -0.056)
    """Maps a visible window onto the face box (median over matched faces of the tuning draw,
    ``evaluation.clutter.fit_box_map``)."""
    thermal_box_map: BoxMap = (0.94, 0.81, 0.0, -0.027)
    """Maps a thermal window onto the face box (as ``visible_box_map``)."""
    containment_fraction: float = 0.7
    """A box counts as inside another when this fraction of its area lies within it."""
    containment_count: int = 2
    """Drop a box that contains at least this many confident boxes (0: never)."""
    nms_iou: float = 0.3
    """After fusion: drop a box overlapping a better one by more than this IoU."""
    nms_containment: float = 0.6
    """After fusion: drop a box lying more than this fraction inside a better one."""
    min_face: float | None = None
    """Smallest face width searched in each camera (None: the detector's default)."""
    single_threshold: float | None = None
    """Threshold for one image alone (the plain detector); None: the model's own, or for a
    visible image alone ``visible_alone_threshold``."""
    visible_alone_threshold: float | None = 0.71
    """Threshold of the shipped window detector for a visible image alone, with
    ``visible_alone_refine_passes``: the best-F1 threshold of the detector's own scores on the
    visible validation scenes (``training.singleshot.visible_validation_scenes``, validation
    faces_lfw photos in held-out scenes, 0.707: P 0.923, R 0.818 there;
    ``benchmarks/bench_visible_photos.py`` prints it). With ``visible_alone_cascade_check`` the
    pipeline's best-F1 threshold there is 0.50 (P 0.910, R 0.892), against P 0.967, R 0.812 at
    0.71; 0.71 is kept for its precision (``benchmarks/RESULTS.md``, "A second opinion").
    The model's own 0.5 is its window-classification threshold, not a frame's operating point
    (precision 0.52 on real group photos). None: the model's own (for other weights)."""
    visible_alone_refine_passes: int = 4
    """Box-refiner passes for a visible image alone (``DetectConfig.refine_passes``). On the
    visible validation scenes AP@0.5 is 0.852 with one pass, 0.880 / 0.896 / 0.907 / 0.890
    with 2 / 3 / 4 / 6."""
    visible_alone_cascade_check: bool = True
    """For a visible image alone, drop the window detector's boxes on which none of OpenCV's
    Haar cascades fires (``verify.CascadeCheck``: a second detector of another kind). On the
    visible validation scenes the cascades agree with all 461 true boxes from score 0.3 and
    with 25 % of the false ones; at ``visible_alone_threshold`` precision goes 0.925 → 0.967 at
    the same recall, 0.812 (``benchmarks/bench_cascade_check.py``, ``bench_visible_photos.py``)."""

    def __post_init__(self):
        for name in (
            "visible_weight",
            "thermal_weight",
            "visible_box_weight",
            "thermal_box_weight",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.visible_weight + self.thermal_weight <= 0:
            raise ValueError("at least one camera score weight must be positive")
        if self.visible_alone_refine_passes < 1:
            raise ValueError(
                f"visible_alone_refine_passes must be >= 1, got {self.visible_alone_refine_passes}"
            )
        if self.method not in ("single-shot", "windows"):
            raise ValueError(f"method must be 'single-shot' or 'windows', got {self.method!r}")
        if not 0.0 <= self.lone_weight <= 1.0:
            raise ValueError(f"lone_weight must be in [0, 1], got {self.lone_weight}")
        if not 0.0 < self.wbf_iou <= 1.0:
            raise ValueError(f"wbf_iou must be in (0, 1], got {self.wbf_iou}")
        if not 0.0 <= self.sweep_threshold <= 1.0:
            raise ValueError(f"sweep_threshold must be in [0, 1], got {self.sweep_threshold}")
        for name in ("visible_box_map", "thermal_box_map"):
            box_map = tuple(float(v) for v in getattr(self, name))
            if len(box_map) != 4 or box_map[0] <= 0 or box_map[1] <= 0:
                raise ValueError(f"{name} must be (width ×, height ×, dx, dy) with positive scales")
            setattr(self, name, box_map)


def map_boxes(boxes: np.ndarray, box_map: BoxMap) -> np.ndarray:
    """Boxes (N, 4) rescaled about their shifted centres by ``box_map`` (see ``BoxMap``)."""
    boxes = as_boxes(boxes)
    scale_x, scale_y, shift_x, shift_y = box_map
    size = boxes[:, 2:] - boxes[:, :2]
    centre = (boxes[:, :2] + boxes[:, 2:]) / 2 + np.array([shift_x, shift_y]) * size
    half = size * np.array([scale_x, scale_y]) / 2
    return np.concatenate([centre - half, centre + half], axis=1)


def weighted_box_fusion(
    boxes: Sequence[np.ndarray],
    scores: Sequence[np.ndarray],
    weights: Sequence[float],
    iou: float = 0.4,
    box_weights: Sequence[float] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge the boxes of several sources: (boxes (K, 4), scores (K,), support (K, S)).

    ``boxes[s]`` (N_s, 4) and ``scores[s]`` (N_s,) are source s's detections. Clusters are
    grown greedily from the best remaining box: every box with IoU >= ``iou`` with it joins
    (vectorised over boxes; one iteration per cluster). A cluster's box is the mean of its
    members weighted by ``box_weights[s]`` (default: ``weights``) × score; its score is
    Σ_s w_s · (best score of source s in the cluster) / Σ_s w_s, so a source without a member
    contributes 0. ``support[k, s]`` is source s's best score in cluster k (0 when absent).
    """
    if not (len(boxes) == len(scores) == len(weights)) or not boxes:
        raise ValueError("give one boxes array, one scores array and one weight per source")
    weights = np.asarray(weights, dtype=np.float64)
    if np.any(weights < 0) or weights.sum() <= 0:
        raise ValueError(f"source weights must be >= 0 with a positive sum, got {weights}")
    all_boxes = [as_boxes(b, f"boxes of source {s}") for s, b in enumerate(boxes)]
    all_scores = [np.asarray(sc, np.float64).reshape(-1) for sc in scores]
    for s, (b, sc) in enumerate(zip(all_boxes, all_scores, strict=True)):
        if len(b) != len(sc):
            raise ValueError(f"source {s}: {len(b)} boxes but {len(sc)} scores")
    n_sources = len(all_boxes)
    box = np.concatenate(all_boxes)
    score = np.concatenate(all_scores)
    source = np.concatenate([np.full(len(b), s) for s, b in enumerate(all_boxes)])
    if len(box) == 0:
        return np.zeros((0, 4)), np.zeros(0), np.zeros((0, n_sources))
    overlap = box_iou(box, box)  # (N, N)
    coord = weights if box_weights is None else np.asarray(box_weights, dtype=np.float64)
    if coord.shape != weights.shape or np.any(coord < 0):
        raise ValueError(f"give one box weight >= 0 per source, got {box_weights}")
    # (+1e-12: a cluster of zero-weight members still averages to a box.)
    member_weight = coord[source] * np.maximum(score, 1e-6) + 1e-12
    remaining = np.ones(len(box), dtype=bool)
    order = np.argsort(-score, kind="stable")
    fused_boxes, support = [], []
    for seed in order:
        if not remaining[seed]:
            continue
        members = remaining & (overlap[seed] >= iou)
        members[seed] = True
        remaining &= ~members
        w = member_weight[members]
        fused_boxes.append((box[members] * w[:, None]).sum(0) / w.sum())
        best = np.zeros(n_sources)
        np.maximum.at(best, source[members], score[members])
        support.append(best)
    support = np.array(support)
    fused_scores = support @ weights / weights.sum()
    return np.array(fused_boxes), fused_scores, support


def spanning_boxes(
    boxes: np.ndarray,
    scores: np.ndarray,
    confident: float,
    fraction: float = 0.7,
    count: int = 2,
) -> np.ndarray:
    """Flags (N,): boxes that contain at least ``count`` other boxes scoring >= ``confident``,
    each lying at least ``fraction`` inside it (a box spanning two people)."""
    boxes = as_boxes(boxes)
    scores = np.asarray(scores, np.float64).reshape(-1)
    if count <= 0 or len(boxes) < count + 1:
        return np.zeros(len(boxes), dtype=bool)
    x0 = np.maximum(boxes[:, None, 0], boxes[None, :, 0])
    y0 = np.maximum(boxes[:, None, 1], boxes[None, :, 1])
    x1 = np.minimum(boxes[:, None, 2], boxes[None, :, 2])
    y1 = np.minimum(boxes[:, None, 3], boxes[None, :, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)  # (N, N): i holds j
    area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    inside = inter / np.maximum(area[None, :], 1e-12) >= fraction  # j lies inside i
    np.fill_diagonal(inside, False)
    inside &= (scores[None, :] >= confident) & (area[None, :] < area[:, None])
    return inside.sum(axis=1) >= count


class PairedDetector:
    """The paired (late-fusion) pipeline around a loaded :class:`Detector`."""

    def __init__(
        self,
        detector: Detector | None = None,
        config: PairedConfig | None = None,
        thermal_detector=None,
        single_shot=None,
        visible_detector=None,
    ):
        self.detector = detector if detector is not None else Detector.load()
        self.config = config or PairedConfig()
        self.thermal_detector = thermal_detector
        """Used for a thermal image alone (None: ``detector``): a ``Detector`` or a
        ``singleshot.SingleShotDetector``."""
        if single_shot is not None and single_shot.in_channels != 2:
            raise ValueError("single_shot must be a pair model (two input channels)")
        self.single_shot = single_shot
        """The single-shot pair model for a registered pair (None: the windows method)."""
        if visible_detector is not None and getattr(visible_detector, "camera", "") != "visible":
            raise ValueError("visible_detector must be a one-camera model of the visible camera")
        self.visible_detector = visible_detector
        """Used for a visible image alone (None: ``detector``): a visible single-shot model."""
        self._cascade_check = None

    def cascade_check(self):
        """The Haar cascades that second a visible image alone's boxes (loaded on first use)."""
        if self._cascade_check is None:
            from firebot.detection.verify import CascadeCheck

            self._cascade_check = CascadeCheck()
        return self._cascade_check

    def seconded(self, visible, found: list[Detection]) -> list[Detection]:
        """The detections of a visible image alone on which a Haar cascade fires too
        (``PairedConfig.visible_alone_cascade_check``), in their order."""
        if not found:
            return found
        grey = prepare_frame(visible=visible)
        if self.detector.config.denoise:  # the cascades see what the network saw
            grey, _ = remove_impulse_noise(grey)
        agrees = self.cascade_check().agrees(grey, [d.box for d in found])
        return [d for d, keep in zip(found, agrees, strict=True) if keep]

    @classmethod
    def load(
        cls, path=None, config: PairedConfig | None = None, thermal_path="auto", **detector_kwargs
    ):
        """``Detector.load(path, **detector_kwargs)`` wrapped in the paired pipeline.

        ``thermal_path``: the model for a thermal image alone; "auto" = the shipped thermal
        model (``thermal_alone_detector``) when ``path`` is the shipped default, None =
        ``path``'s model. With a ``path``, a visible image alone keeps that model's own
        threshold (``visible_alone_threshold`` is the shipped model's).
        """
        detector = Detector.load(path, **detector_kwargs)
        thermal = single_shot = visible = None
        if thermal_path == "auto":
            if path is None:
                thermal = thermal_alone_detector(detector_kwargs.get("config"))
        elif thermal_path is not None:
            thermal = Detector.load(thermal_path, **detector_kwargs)
        if path is None:
            single_shot = pair_single_shot()
            visible = visible_alone_detector()
        else:  # the visible-alone threshold was chosen for the shipped model, not for these
            config = replace(config or PairedConfig(), visible_alone_threshold=None)
        return cls(detector, config, thermal, single_shot, visible)

    def uses_single_shot(self, config: PairedConfig | None = None) -> bool:
        """Whether a registered pair goes to the single-shot pair model."""
        cfg = config or self.config
        return self.single_shot is not None and cfg.method == "single-shot"

    @property
    def threshold(self) -> float:
        """The score threshold a pair's reported faces pass."""
        if self.uses_single_shot():
            chosen = self.config.single_shot_threshold
            return self.single_shot.threshold if chosen is None else float(chosen)
        return float(self.config.score_threshold)

    def _camera_overrides(self, cfg: PairedConfig) -> dict:
        overrides = {
            "score_threshold": cfg.sweep_threshold,
            "box_scale": 1.0,
            "refine_boxes": cfg.refine,
        }
        if cfg.min_face is not None:
            overrides["min_face"] = cfg.min_face
        return overrides

    def camera_boxes(
        self, visible: np.ndarray, thermal: np.ndarray, config: PairedConfig | None = None
    ) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """Each camera's (boxes (N, 4), scores (N,)) down to ``sweep_threshold``, unmapped,
        for a registered pair of equal-size grey float frames."""
        cfg = config or self.config
        overrides = self._camera_overrides(cfg)
        pair = getattr(self.detector, "detect_pair", None)
        if pair is not None:  # both cameras in one pass where they can share work
            found = pair(visible, thermal, **overrides)
        else:
            found = [self.detector.detect_frame(f, **overrides) for f in (visible, thermal)]
        return tuple(
            (
                np.array([d.box for d in dets], np.float64).reshape(-1, 4),
                np.array([d.score for d in dets], np.float64),
            )
            for dets in found
        )

    def fuse(
        self,
        visible: tuple[np.ndarray, np.ndarray],
        thermal: tuple[np.ndarray, np.ndarray],
        config: PairedConfig | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Fused (boxes, scores), best first and unthresholded, of each camera's
        (boxes, scores) as ``camera_boxes`` returns them."""
        cfg = config or self.config
        boxes, scores, support = weighted_box_fusion(
            [
                map_boxes(visible[0], cfg.visible_box_map),
                map_boxes(thermal[0], cfg.thermal_box_map),
            ],
            [visible[1], thermal[1]],
            [cfg.visible_weight, cfg.thermal_weight],
            cfg.wbf_iou,
            box_weights=[cfg.visible_box_weight, cfg.thermal_box_weight],
        )
        if len(boxes) == 0:
            return boxes, scores
        # Agreement ranks a face above what one camera alone can claim, never below it.
        scores = np.maximum(scores, cfg.lone_weight * support.max(axis=1))
        spanning = spanning_boxes(
            boxes, scores, cfg.score_threshold, cfg.containment_fraction, cfg.containment_count
        )
        boxes, scores = boxes[~spanning], scores[~spanning]
        keep = nms(boxes, scores, cfg.nms_iou, None, cfg.nms_containment)
        return boxes[keep], scores[keep]

    def detect(self, visible=None, thermal=None, **overrides) -> list[Detection]:
        """Faces in a registered visible/thermal pair (either alone: the plain detector, its
        boxes spanning two confident ones dropped as in the pair).

        Keyword overrides are ``PairedConfig`` fields (``score_threshold=0.05`` for a
        precision–recall sweep)."""
        cfg = with_overrides(self.config, overrides, "paired option")
        if visible is None or thermal is None:
            single = {} if cfg.min_face is None else {"min_face": cfg.min_face}
            if cfg.single_threshold is not None:
                single["score_threshold"] = cfg.single_threshold
            detector = self.detector
            if visible is None and self.thermal_detector is not None:
                detector = self.thermal_detector
            elif thermal is None and self.visible_detector is not None:
                detector = self.visible_detector
            elif thermal is None:  # the window detector, at its visible-alone operating point
                single["refine_passes"] = cfg.visible_alone_refine_passes
                if cfg.single_threshold is None and cfg.visible_alone_threshold is not None:
                    single["score_threshold"] = cfg.visible_alone_threshold
            found = detector.detect(visible, thermal, **single)
            if "refine_passes" in single and cfg.visible_alone_cascade_check:
                found = self.seconded(visible, found)
            if len(found) <= cfg.containment_count:
                return found
            boxes = np.array([d.box for d in found])
            scores = np.array([d.score for d in found])
            confident = single.get("score_threshold", detector.threshold)
            spanning = spanning_boxes(
                boxes, scores, confident, cfg.containment_fraction, cfg.containment_count
            )
            return [d for d, drop in zip(found, spanning, strict=True) if not drop]
        v = prepare_frame(visible=visible)
        t = prepare_frame(thermal=thermal)
        if self.uses_single_shot(cfg) and v.shape == t.shape:
            return self.single_shot.detect_frame(  # v, t are grey float already
                np.stack([v, t]), min_face=cfg.min_face, score_threshold=cfg.single_shot_threshold
            )
        if v.shape != t.shape:
            raise ValueError(
                f"thermal image size {t.shape[0]}×{t.shape[1]} (rows × columns) does not match "
                f"visible image size {v.shape[0]}×{v.shape[1]}; register the pair first"
            )
        boxes, scores = self.fuse(*self.camera_boxes(v, t, cfg), cfg)
        keep = scores >= cfg.score_threshold
        return [
            Detection(tuple(float(c) for c in b), float(s))
            for b, s in zip(boxes[keep], scores[keep], strict=True)
        ]


__all__ = [
    "THERMAL_WEIGHTS",
    "pair_single_shot",
    "thermal_alone_detector",
    "visible_alone_detector",
    "PairedConfig",
    "PairedDetector",
    "spanning_boxes",
    "weighted_box_fusion",
]
