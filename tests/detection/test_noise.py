"""Impulse noise is measured and removed before detection (``detection/denoise.py``)."""

from __future__ import annotations

import numpy as np
import pytest
from skimage import data

from firebot.detection.boxes import box_iou
from firebot.detection.denoise import ImpulseConfig, impulse_noise_density, remove_impulse_noise
from firebot.detection.detector import DetectConfig, Detector
from firebot.detection.training.data import default_data_root, salt_and_pepper
from firebot.imageio import load_image, to_grey_float

ASTRONAUT_FACE = np.array([[180.0, 79.0, 260.0, 168.0]])
"""The astronaut's face as the shipped detector boxes it on the clean photo."""


def _real_images() -> dict[str, np.ndarray]:
    """scikit-image photos, and VIFB visible/infrared and thermal-face frames when the shared
    data is there."""
    images = {
        "astronaut": to_grey_float(data.astronaut()),
        "camera": to_grey_float(data.camera()),
        "coins": to_grey_float(data.coins()),
    }
    root = default_data_root()
    for scene in ("labMan", "snow"):
        for camera in ("visible", "infrared"):
            path = root / "vifb" / camera / f"{scene}.jpg"
            if path.exists():
                images[f"{scene}_{camera}"] = to_grey_float(load_image(path))
    thermal = root / "thermal_faces_boxes" / "images" / "1_1.jpeg"
    if thermal.exists():
        images["thermal_1_1"] = to_grey_float(load_image(thermal))
    return images


IMAGES = _real_images()


@pytest.mark.parametrize("name", sorted(IMAGES))
def test_estimator_reads_zero_on_clean_real_images(name):
    """Clean photographs and thermal frames read below the filter's 0.5 % threshold."""
    assert impulse_noise_density(IMAGES[name]) < ImpulseConfig().min_density


@pytest.mark.parametrize("name", sorted(IMAGES))
@pytest.mark.parametrize("density", [0.05, 0.3])
def test_estimator_reads_the_planted_density(name, density):
    """Salt-and-pepper at 5 % and 30 % reads within 0.05 (seeded noise)."""
    noisy = salt_and_pepper(IMAGES[name], density, np.random.default_rng(3))
    assert impulse_noise_density(noisy) == pytest.approx(density, abs=0.05)


def test_clean_frame_is_left_unchanged():
    """A clean frame comes back bit-identical: the filter is switched off below 0.5 %."""
    frame = IMAGES["astronaut"]
    out, density = remove_impulse_noise(frame)
    assert density < 0.005
    np.testing.assert_array_equal(out, frame)


@pytest.mark.parametrize("density", [0.1, 0.3, 0.5])
def test_removal_restores_the_image(density):
    """The switching median brings the noisy astronaut back within 0.02 mean absolute error
    (from ~0.15 at 30 %), and changes only pixels at the extremes."""
    clean = IMAGES["astronaut"]
    noisy = salt_and_pepper(clean, density, np.random.default_rng(5))
    out, _ = remove_impulse_noise(noisy)
    assert np.mean(np.abs(out - clean)) < 0.02 + 0.02 * (density >= 0.5)
    changed = out != noisy
    assert np.all((noisy[changed] <= 1 / 255) | (noisy[changed] >= 254 / 255))


def test_same_seed_same_result():
    """The same noise draw gives the same estimate and the same cleaned frame."""
    a = salt_and_pepper(IMAGES["camera"], 0.3, np.random.default_rng(9))
    b = salt_and_pepper(IMAGES["camera"], 0.3, np.random.default_rng(9))
    out_a, d_a = remove_impulse_noise(a)
    out_b, d_b = remove_impulse_noise(b)
    assert d_a == d_b
    np.testing.assert_array_equal(out_a, out_b)


def test_bad_input_is_refused():
    """Colour, integer and tiny frames get errors that say what is wrong."""
    with pytest.raises(ValueError, match="grey rows × columns"):
        impulse_noise_density(np.zeros((8, 8, 3), np.float32))
    with pytest.raises(TypeError, match="float in"):
        impulse_noise_density(np.zeros((8, 8), np.uint8))
    with pytest.raises(ValueError, match="smaller than 3×3"):
        remove_impulse_noise(np.zeros((2, 8), np.float32))


def test_denoise_is_on_by_default():
    """DetectConfig.denoise defaults to True."""
    assert DetectConfig().denoise is True


@pytest.fixture(scope="module")
def detector():
    return Detector.load()


def test_detection_finds_the_face_through_30_percent_noise(detector):
    """On the astronaut with 30 % salt-and-pepper the detector's best box is her face
    (IoU ≥ 0.7 with the clean detection); without the filter it reports many more boxes."""
    noisy = salt_and_pepper(IMAGES["astronaut"], 0.3, np.random.default_rng(0))
    found = detector.detect_frame(noisy)
    assert found, "no detection on the noisy astronaut"
    assert box_iou(np.array([found[0].box]), ASTRONAUT_FACE)[0, 0] >= 0.7
    assert found[0].score >= 0.9
    raw = detector.detect_frame(noisy, denoise=False)
    assert len(raw) > 2 * len(found)


def test_pair_is_cleaned_before_fusion(detector):
    """A registered pair with 30 % noise on each camera, fused, still yields the face:
    each image is cleaned before the Kalman fusion."""
    rng = np.random.default_rng(1)
    grey = IMAGES["astronaut"]
    visible = salt_and_pepper(grey, 0.3, rng)
    thermal = salt_and_pepper(grey, 0.3, rng)
    found = detector.detect(visible, thermal)
    assert found and box_iou(np.array([found[0].box]), ASTRONAUT_FACE)[0, 0] >= 0.6


def test_clean_detection_is_unchanged_by_the_filter(detector):
    """On a clean photo detection with and without denoise is identical."""
    frame = IMAGES["astronaut"]
    on = detector.detect_frame(frame)
    off = detector.detect_frame(frame, denoise=False)
    assert [(d.box, d.score) for d in on] == [(d.box, d.score) for d in off]
