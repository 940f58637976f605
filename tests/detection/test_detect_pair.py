"""Detector.detect_pair: both cameras scored together, the same detections as one by one."""

from __future__ import annotations

import numpy as np
import pytest

from firebot.detection.detector import Detector
from firebot.detection.training.data import default_data_root, salt_and_pepper
from firebot.imageio import load_image, to_grey_float


def _pair(scene: str = "labMan"):
    root = default_data_root()
    visible = root / "vifb" / "visible" / f"{scene}.jpg"
    if not visible.exists():
        pytest.skip(f"needs the shared data ({visible} is missing)")
    thermal = root / "vifb" / "infrared" / f"{scene}.jpg"
    return to_grey_float(load_image(visible)), to_grey_float(load_image(thermal))


@pytest.fixture(scope="module")
def detector():
    return Detector.load()


def _same(a, b, tol=1e-6):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert abs(x.score - y.score) <= tol
        assert np.allclose(x.box, y.box, atol=1e-4)


@pytest.mark.parametrize(
    "overrides",
    [{}, {"score_threshold": 0.05}, {"min_face": 24}, {"min_face": 12, "score_threshold": 0.2}],
    ids=["default", "sweep", "min_face_24", "upscaled_levels"],
)
def test_pair_equals_two_single_frames(detector, overrides):
    """On a real registered VIFB pair, detect_pair gives detect_frame's detections for each
    camera (upscaled pyramid levels and a low sweep threshold included)."""
    visible, thermal = _pair()
    got_v, got_t = detector.detect_pair(visible, thermal, **overrides)
    _same(got_v, detector.detect_frame(visible, **overrides))
    _same(got_t, detector.detect_frame(thermal, **overrides))
    assert got_v or got_t


def test_pair_with_noise_and_without_cascade(detector):
    """With 30 % noise (cleaned by default) and with the cascade off, the pair still equals
    the single-frame calls."""
    visible, thermal = _pair("snow")
    rng = np.random.default_rng(2)
    visible, thermal = salt_and_pepper(visible, 0.3, rng), salt_and_pepper(thermal, 0.3, rng)
    for overrides in ({}, {"cascade": False}):
        got_v, got_t = detector.detect_pair(visible, thermal, **overrides)
        _same(got_v, detector.detect_frame(visible, **overrides))
        _same(got_t, detector.detect_frame(thermal, **overrides))


def test_pair_bad_input(detector):
    """Mismatched sizes, colour frames and unknown options are refused with clear errors."""
    grey = np.zeros((200, 240), np.float32)
    with pytest.raises(ValueError, match="register the pair first"):
        detector.detect_pair(grey, np.zeros((200, 200), np.float32))
    with pytest.raises(ValueError, match="grey float rows × columns"):
        detector.detect_pair(np.zeros((200, 240, 3), np.float32), grey)
    with pytest.raises(ValueError, match="grey float rows × columns"):
        detector.detect_pair(grey, np.zeros((200, 240), np.uint8))
    with pytest.raises(TypeError, match="unknown detection option"):
        detector.detect_pair(grey, grey, min_fase=20)
