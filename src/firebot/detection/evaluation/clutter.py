"""The cluttered-frame set: registered visible/thermal 640×480 composites, clean and noisy.

Issue 11's benchmark (``benchmarks/bench_detector_clutter.py``). It reuses the composite
builder of :mod:`~firebot.detection.evaluation.composites` (``make_composite_scenes``) with
three changes:

- **Backgrounds at robot resolution.** Every held-out VIFB / TNO fire-sequence pair
  (``VIFB_VAL_SCENES``, ``TNO_VAL_PARTS``; ``VIFB_SCENES_WITH_FACES`` left out, as there) is
  scaled to cover 640×480 and centre-cropped, the same way for both halves, so the pair stays
  registered.
- **Small faces.** Validation-subject faces_rgbt pairs are pasted at 24–120 px (the side of the
  pasted crop; the ground-truth box is its central 85 %, as in the composites), the range a
  robot sees from a few metres. Detectors are therefore run with ``min_face=24``
  (:data:`CLUTTER_MIN_FACE`), Haar with its own 24 px minimum.
- **Impulse noise.** Each set is also built at 10/20/30/40 % salt-and-pepper density
  (``training.data.salt_and_pepper``) on both halves, drawn independently per camera (two
  sensors), from one seed per level.

Two seeds give two disjoint draws of the same distribution: ``seed=0`` is the benchmark,
``seed=1`` (:data:`TUNING_SEED`) the set the paired pipeline's default threshold and fusion
settings were chosen on. Everything is a pure function of the seed.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from firebot.detection.evaluation.composites import (
    CompositeConfig,
    ImagePair,
    heldout_scene_names,
    load_face_pairs,
    load_scene_pairs,
    make_composite_scenes,
)
from firebot.detection.evaluation.datasets import BoxedScene
from firebot.detection.training.data import salt_and_pepper

CLUTTER_MIN_FACE = 24.0
"""Smallest face searched on the clutter set (the smallest pasted crop)."""
BENCHMARK_SEED = 0
"""Seed of the benchmark draw."""
TUNING_SEED = 1
"""Seed of the draw the paired pipeline's settings were chosen on (never the benchmark's)."""
NOISE_LEVELS = (0.0, 0.1, 0.2, 0.3, 0.4)
"""Salt-and-pepper densities of the benchmark."""


@dataclass
class ClutterConfig:
    """How the cluttered-frame set is drawn."""

    n_scenes: int = 80
    """Composite frames per noise level (about 160 faces at 1–3 a frame)."""
    rows: int = 480
    """Frame height, pixels."""
    cols: int = 640
    """Frame width, pixels."""
    paste_size_min: int = 24
    """Smallest side of a pasted face crop, pixels."""
    paste_size_max: int = 120
    """Largest side of a pasted face crop, pixels."""
    faces_min: int = 1
    """Fewest faces in a frame."""
    faces_max: int = 3
    """Most faces in a frame."""
    noise_levels: tuple[float, ...] = NOISE_LEVELS
    """Salt-and-pepper densities (0 = the clean set)."""
    composite: dict = field(default_factory=dict)
    """Other ``CompositeConfig`` fields (``gt_box_fraction``, ``feather_fraction``, …)."""

    def __post_init__(self):
        if self.rows < 2 * self.paste_size_max or self.cols < 2 * self.paste_size_max:
            raise ValueError(
                f"frame {self.rows}×{self.cols} is too small for {self.paste_size_max} px faces"
            )
        for level in self.noise_levels:
            if not 0.0 <= level < 1.0:
                raise ValueError(f"noise levels must be in [0, 1), got {level}")

    def composite_config(self) -> CompositeConfig:
        return CompositeConfig(
            n_scenes=self.n_scenes,
            faces_min=self.faces_min,
            faces_max=self.faces_max,
            paste_size_min=self.paste_size_min,
            paste_size_max=self.paste_size_max,
            **self.composite,
        )


def fit_pair(pair: ImagePair, rows: int, cols: int) -> ImagePair:
    """Scale a registered pair to cover rows × cols and centre-crop it (both halves alike)."""
    import cv2

    height, width = pair.visible.shape
    k = max(rows / height, cols / width)
    out_r, out_c = max(rows, int(np.ceil(height * k))), max(cols, int(np.ceil(width * k)))
    top, left = (out_r - rows) // 2, (out_c - cols) // 2
    interp = cv2.INTER_AREA if k < 1 else cv2.INTER_LINEAR

    def fit(image):
        big = cv2.resize(image, (out_c, out_r), interpolation=interp)
        return np.ascontiguousarray(big[top : top + rows, left : left + cols], dtype=np.float32)

    return ImagePair(pair.name, fit(pair.visible), fit(pair.thermal))


def load_clutter_backgrounds(
    root: str | os.PathLike | None = None, config: ClutterConfig | None = None
) -> list[ImagePair]:
    """The held-out background pairs (no scene with a real face) at the set's frame size."""
    config = config or ClutterConfig()
    pairs = load_scene_pairs(heldout_scene_names(root), root)
    return [fit_pair(p, config.rows, config.cols) for p in pairs]


def add_noise(scenes: Sequence[BoxedScene], density: float, seed: int) -> list[BoxedScene]:
    """The same scenes with salt-and-pepper noise on every image (independent per camera)."""
    if density == 0:
        return list(scenes)
    rng = np.random.default_rng([seed, int(round(density * 1000))])
    out = []
    for scene in scenes:
        noisy = {
            key: None if image is None else salt_and_pepper(image, density, rng)
            for key, image in (("visible", scene.visible), ("thermal", scene.thermal))
        }
        meta = {**scene.meta, "salt_and_pepper": density}
        out.append(BoxedScene(scene.name, scene.boxes.copy(), meta=meta, **noisy))
    return out


def make_clutter_sets(
    faces: Sequence[ImagePair],
    backgrounds: Sequence[ImagePair],
    config: ClutterConfig | None = None,
    seed: int = BENCHMARK_SEED,
) -> dict[float, list[BoxedScene]]:
    """{noise density: scenes}: one composite draw, then each noise level added to it."""
    config = config or ClutterConfig()
    for bg in backgrounds:
        if bg.visible.shape != (config.rows, config.cols):
            raise ValueError(
                f"background {bg.name!r} is {bg.visible.shape}, not {config.rows}×{config.cols}; "
                "pass it through fit_pair first"
            )
    clean = make_composite_scenes(faces, backgrounds, config.composite_config(), seed=seed)
    return {level: add_noise(clean, level, seed) for level in config.noise_levels}


def load_clutter_sets(
    root: str | os.PathLike | None = None,
    config: ClutterConfig | None = None,
    seed: int = BENCHMARK_SEED,
) -> dict[float, list[BoxedScene]]:
    """The cluttered-frame sets read from the shared data (validation faces, held-out scenes)."""
    config = config or ClutterConfig()
    return make_clutter_sets(
        load_face_pairs(root), load_clutter_backgrounds(root, config), config, seed
    )


def fit_box_map(
    predictions: Sequence[tuple[np.ndarray, np.ndarray]],
    ground_truths: Sequence[np.ndarray],
    score_threshold: float = 0.5,
    min_iou: float = 0.3,
) -> tuple[float, float, float, float]:
    """The median (width ×, height ×, centre dx / width, centre dy / height) that moves a
    detector's boxes onto the ground-truth boxes (``paired.BoxMap``).

    Each ground-truth face is paired with the detection (scoring >= ``score_threshold``) that
    overlaps it most, when that IoU is at least ``min_iou``; medians are robust to the few
    faces found at a wrong scale. The horizontal shift is fixed at 0: faces are left-right
    symmetric, so a fitted one is noise.
    """
    from firebot.detection.boxes import as_boxes, box_iou

    ratios = []
    for (boxes, scores), gt in zip(predictions, ground_truths, strict=True):
        boxes = as_boxes(boxes)[np.asarray(scores).reshape(-1) >= score_threshold]
        gt = as_boxes(gt, "ground truth")
        if len(boxes) == 0 or len(gt) == 0:
            continue
        overlap = box_iou(gt, boxes)
        best = overlap.argmax(axis=1)
        for g in np.flatnonzero(overlap[np.arange(len(gt)), best] >= min_iou):
            box = boxes[best[g]]
            size = box[2:] - box[:2]
            gt_size = gt[g, 2:] - gt[g, :2]
            shift = ((gt[g, :2] + gt[g, 2:]) - (box[:2] + box[2:])) / 2 / size
            ratios.append([*(gt_size / size), *shift])
    if not ratios:
        raise ValueError(f"no detection overlaps a ground-truth box by IoU >= {min_iou}")
    median = np.median(np.array(ratios), axis=0)
    return (float(median[0]), float(median[1]), 0.0, float(median[3]))
