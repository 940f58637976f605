"""The paper's noise experiment: salt-and-pepper densities 0–50 %, with and without a median filter.

Two measurements per density (and per pre-filter setting):

- window accuracy: the detector's ``classify_windows`` on the validation subjects' face and
  non-face windows (``data.load_face_windows(split="val")``), a window counted as a face when
  its probability reaches the model's threshold;
- detection AP at IoU 0.5 on the composite scenes (c), noise added to the visible and the
  thermal image independently (each camera has its own dead and saturated pixels).

The pre-filter is a 3×3 median (``scipy.ndimage.median_filter``), the classical remedy for
impulse noise, applied to each noisy image (or window) before the detector sees it. At each
density the same noise draw is used with and without the filter and for every method (the
noise generator is seeded by (seed, density)), so the curves differ by the filter and the
method only.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import median_filter

from firebot.detection.evaluation.datasets import BoxedScene
from firebot.detection.training.data import salt_and_pepper

PAPER_DENSITIES = tuple(round(0.05 * i, 2) for i in range(11))
"""Salt-and-pepper densities of the paper's experiment: 0 to 50 % in steps of 5 %."""


@dataclass
class NoiseExperimentConfig:
    """Settings of ``firebot detector noise``."""

    densities: tuple[float, ...] = PAPER_DENSITIES
    """Fractions of pixels set to 0 or 1 (paper: 0–50 % in 5 % steps)."""
    median_size: int = 3
    """Side of the median pre-filter (3×3)."""
    n_composites: int = 30
    """Composite scenes (c) for the AP curve (the evaluation command uses more)."""
    n_negative_windows: int | None = None
    """Non-face validation windows; None = as many as face windows."""
    seed: int = 0
    """Seeds the composites and every noise draw."""
    baselines: tuple[str, ...] = field(default_factory=lambda: ("haar_cascade",))
    """Cascade methods also run on the noisy composites, for reference."""

    def __post_init__(self):
        for density in self.densities:
            if not 0.0 <= density <= 1.0:
                raise ValueError(f"salt-and-pepper densities must be in [0, 1], got {density}")
        if self.median_size < 1 or self.median_size % 2 == 0:
            raise ValueError(f"median_size must be odd and >= 1, got {self.median_size}")


def noise_rng(seed: int, density: float) -> np.random.Generator:
    """The generator of one density's noise: the same for every method and filter setting."""
    return np.random.default_rng([int(seed), int(round(density * 10_000))])


def median_prefilter(image: np.ndarray, size: int = 3) -> np.ndarray:
    """Median-filter an image (H, W) or each window of a stack (N, H, W)."""
    image = np.asarray(image)
    if image.ndim == 3:
        return median_filter(image, size=(1, size, size), mode="nearest")
    if image.ndim == 2:
        return median_filter(image, size=size, mode="nearest")
    raise ValueError(f"median pre-filter takes (H, W) or (N, H, W), got shape {image.shape}")


def degrade_scene(
    scene: BoxedScene, density: float, rng: np.random.Generator, median_size: int = 0
) -> BoxedScene:
    """Salt-and-pepper noise on each image of ``scene``, then a median of ``median_size`` (0: none)."""

    def degrade(image):
        if image is None:
            return None
        noisy = salt_and_pepper(image, density, rng) if density > 0 else image
        return median_prefilter(noisy, median_size) if median_size else noisy

    return BoxedScene(
        scene.name,
        scene.boxes,
        degrade(scene.visible),
        degrade(scene.thermal),
        meta={**scene.meta, "noise_density": density, "median_size": median_size},
    )


def degrade_scenes(
    scenes: Sequence[BoxedScene], density: float, seed: int, median_size: int = 0
) -> list[BoxedScene]:
    """:func:`degrade_scene` over a dataset with the noise generator of (seed, density)."""
    rng = noise_rng(seed, density)
    return [degrade_scene(s, density, rng, median_size) for s in scenes]


def window_accuracy_curve(
    classify: Callable[[np.ndarray], np.ndarray],
    windows: np.ndarray,
    labels: np.ndarray,
    threshold: float,
    densities: Sequence[float] = PAPER_DENSITIES,
    median_size: int = 3,
    seed: int = 0,
) -> list[dict]:
    """Accuracy, true-positive and true-negative rate per (density, pre-filter) on windows."""
    windows = np.asarray(windows, np.float32)
    labels = np.asarray(labels).astype(bool)
    if len(windows) != len(labels):
        raise ValueError(f"{len(windows)} windows but {len(labels)} labels")
    if labels.all() or not labels.any():
        raise ValueError("window accuracy needs both face and non-face windows")
    rows = []
    for density in densities:
        noisy = salt_and_pepper(windows, density, noise_rng(seed, density)) if density else windows
        for size in (0, median_size):
            inputs = median_prefilter(noisy, size) if size else noisy
            is_face = np.asarray(classify(inputs)) >= threshold
            correct = is_face == labels
            rows.append(
                {
                    "density": float(density),
                    "median_filter": bool(size),
                    "accuracy": round(float(correct.mean()), 6),
                    "true_positive_rate": round(float(correct[labels].mean()), 6),
                    "true_negative_rate": round(float(correct[~labels].mean()), 6),
                    "n_windows": len(labels),
                }
            )
    return rows


def composite_ap_curve(
    methods: Sequence,
    scenes: Sequence[BoxedScene],
    densities: Sequence[float] = PAPER_DENSITIES,
    median_size: int = 3,
    seed: int = 0,
    progress: bool = False,
    run: Callable | None = None,
) -> list[dict]:
    """AP at IoU 0.5 (and precision, recall) per (density, pre-filter, method) on ``scenes``.

    ``run(method, scenes, label) -> (predictions, seconds per scene)`` runs a method (default
    ``evaluation.methods.run_method``; the CLI passes a cached one so a long run can resume).
    """
    from firebot.detection.evaluation.methods import run_method, score_predictions

    if run is None:

        def run(method, degraded, label):
            return run_method(method, degraded, progress, f"{label}/{method.name}")

    rows = []
    for density in densities:
        for size in (0, median_size):
            degraded = degrade_scenes(scenes, density, seed, size)
            for method in methods:
                label = f"sp{round(density * 100):02d}{'_median' if size else ''}"
                predictions, seconds = run(method, degraded, label)
                result = score_predictions(
                    predictions, degraded, label, method.name, method.operating_threshold, seconds
                )
                rows.append(
                    {
                        "density": float(density),
                        "median_filter": bool(size),
                        "method": method.name,
                        "ap": round(result.metrics.ap, 6),
                        "precision": round(result.metrics.precision, 6),
                        "recall": round(result.metrics.recall, 6),
                        "n_ground_truth": result.metrics.n_ground_truth,
                    }
                )
    return rows
