"""VIFB metrics: agreement with the published values, known answers, colour rule, bad input."""

from __future__ import annotations

import csv
from collections import defaultdict

import numpy as np
import pytest

from firebot.fusion.metrics import (
    METRIC_NAMES,
    MetricEvaluator,
    compute_metrics,
    entropy,
    mutual_information,
    qabf,
    spatial_frequency,
    ssim,
)
from firebot.imageio import load_image


@pytest.mark.shared_data
def test_metrics_agree_with_vifb_published_values(shared_data):
    """On VIFB's 105 published fused images every metric is within 1 % for ≥ 95 % of images."""
    vifb = shared_data / "vifb"
    published = {}
    with open(vifb / "published_metrics.csv", newline="") as f:
        for row in csv.DictReader(f):
            published[(row["image"], row["method"], row["metric"])] = float(row["value"])
    fused_files = sorted((vifb / "fused").glob("*.jpg"))
    assert len(fused_files) == 105
    by_image = defaultdict(list)
    for path in fused_files:
        image, method = path.stem.split("_", 1)
        by_image[image].append((method, path))
    within = defaultdict(list)
    for image, entries in by_image.items():
        evaluator = MetricEvaluator(
            load_image(vifb / "visible" / f"{image}.jpg"),
            load_image(vifb / "infrared" / f"{image}.jpg"),
        )
        for method, path in entries:
            for metric, value in evaluator.evaluate(load_image(path)).items():
                ref = published[(image, method, metric)]
                within[metric].append(abs(value - ref) <= 0.01 * abs(ref))
    assert set(within) == set(METRIC_NAMES)
    fractions = {m: float(np.mean(v)) for m, v in within.items()}
    assert all(len(v) == 105 for v in within.values())
    assert min(fractions.values()) >= 0.95, fractions


def test_entropy_known_answers():
    """EN is 0 for a constant image and 8 bits for all 256 levels equally often."""
    assert entropy(np.full((16, 16), 77.0)) == 0.0
    assert entropy(np.arange(256, dtype=float).reshape(16, 16)) == pytest.approx(8.0)


def test_mutual_information_known_answers():
    """MI of an image with itself is its entropy (nats); with an independent image it is ~0."""
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (256, 256)).astype(float)
    counts = np.bincount(img.astype(int).ravel(), minlength=256) / img.size
    h = -np.sum(counts[counts > 0] * np.log(counts[counts > 0]))
    assert mutual_information(img, img) == pytest.approx(h, rel=1e-9)
    # 16 levels: the plug-in estimate's bias, (16 − 1)² / (2 N) nats, is then negligible.
    a = rng.integers(0, 16, (256, 256)).astype(float)
    b = rng.integers(0, 16, (256, 256)).astype(float)
    assert mutual_information(a, b) < 0.005


def test_ssim_and_qabf_of_identical_images_are_top():
    """SSIM(x, x) = 1; Qabf with the fused equal to both sources is the model's ceiling."""
    rng = np.random.default_rng(1)
    img = np.clip(rng.normal(128, 40, (64, 64)), 0, 255)
    assert ssim(img, img) == pytest.approx(1.0)
    assert qabf(img, img, img) == pytest.approx(0.9994 * 0.9879 / (1 + np.exp(-22 * 0.2)), rel=1e-3)
    assert qabf(img, img, np.zeros_like(img)) < 0.01  # all edges lost


def test_spatial_frequency_known_answer():
    """SF of alternating columns 0/10 is √(10² · (N−1)/N)."""
    img = np.tile([0.0, 10.0], (4, 4))  # 4 × 8
    assert spatial_frequency(img) == pytest.approx(np.sqrt(100 * 7 * 4 / 32))


def test_colour_fused_image_averages_channels_with_grey_infrared():
    """A colour fused image scores as the mean of its channels, each with the grey infrared."""
    rng = np.random.default_rng(2)
    visible = rng.integers(0, 256, (40, 50, 3)).astype(np.uint8)
    infrared = rng.integers(0, 256, (40, 50)).astype(np.uint8)
    fused = rng.integers(0, 256, (40, 50, 3)).astype(np.uint8)
    whole = compute_metrics(visible, infrared, fused, ["EN", "MI", "Qabf", "PSNR"])
    per = [
        compute_metrics(visible[:, :, k], infrared, fused[:, :, k], ["EN", "MI", "Qabf", "PSNR"])
        for k in range(3)
    ]
    for metric, value in whole.items():
        assert value == pytest.approx(np.mean([p[metric] for p in per]), rel=1e-12)


def test_float_fused_image_is_scored_as_saved_uint8():
    """A float [0, 1] fused image scores exactly like its rounded uint8 PNG."""
    rng = np.random.default_rng(3)
    visible = rng.integers(0, 256, (30, 40)).astype(np.uint8)
    infrared = rng.integers(0, 256, (30, 40)).astype(np.uint8)
    fused = rng.random((30, 40)).astype(np.float32)
    as_uint8 = np.clip(np.rint(fused.astype(np.float64) * 255), 0, 255).astype(np.uint8)
    assert compute_metrics(visible, infrared, fused) == compute_metrics(visible, infrared, as_uint8)


def test_metric_bad_input():
    """Size mismatch and unknown metric names are named in the error."""
    img = np.zeros((10, 12), np.uint8)
    with pytest.raises(ValueError, match="does not match"):
        compute_metrics(img, img, np.zeros((10, 13), np.uint8))
    with pytest.raises(ValueError, match="unknown metric"):
        compute_metrics(img, img, img, ["EN", "Sharpness"])
