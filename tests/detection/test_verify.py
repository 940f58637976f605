"""The Haar cascades' second opinion on a visible image alone (``detection/verify.py``)."""

from __future__ import annotations

import numpy as np
import pytest
import skimage.data

from firebot.detection.detector import Detector
from firebot.detection.paired import PairedConfig, PairedDetector
from firebot.detection.verify import CascadeCheck, CascadeCheckConfig
from firebot.imageio import to_grey_float


@pytest.fixture(scope="module")
def window():
    return Detector.load()


@pytest.fixture(scope="module")
def check():
    return CascadeCheck()


def _alone(window, on: bool) -> PairedDetector:
    config = PairedConfig(visible_alone_cascade_check=on)
    return PairedDetector(window, config, thermal_detector=None, single_shot=None)


def test_the_cascades_second_a_real_face_and_not_the_grass(window, check):
    """The astronaut's face, found by the CNN, is seconded; boxes moved off it are not."""
    grey = to_grey_float(skimage.data.astronaut(), name="astronaut")
    (face,) = _alone(window, on=True).detect(visible=grey)
    box = np.array(face.box)
    side = box[2] - box[0]
    off_face = [box + [2 * side, 2 * side, 2 * side, 2 * side],  # the suit, below right
                box + [0, 2.5 * side, 0, 2.5 * side]]  # fmt: skip
    assert check.agrees(grey, [box, *off_face]).tolist() == [True, False, False]


def test_a_visible_image_alone_drops_confident_boxes_no_cascade_sees(window):
    """scikit-image's grass photo (no face) gets confident CNN boxes at the visible-alone
    operating point; none is a face to the cascades, so none is reported. The astronaut's and
    the cameraman's faces stay."""
    grass = skimage.data.grass()
    plain = _alone(window, on=False).detect(visible=grass)
    assert len(plain) >= 3 and min(d.score for d in plain) >= PairedConfig().visible_alone_threshold
    assert _alone(window, on=True).detect(visible=grass) == []
    for image in (skimage.data.astronaut(), skimage.data.camera()):
        kept = _alone(window, on=True).detect(visible=image)
        assert kept and set(kept) <= set(_alone(window, on=False).detect(visible=image))


def test_the_check_runs_on_the_denoised_frame(window):
    """Salt-and-pepper noise hides a face from the cascades; they are shown the frame the
    network searched, impulses removed, and still second the astronaut's face."""
    grey = to_grey_float(skimage.data.astronaut(), name="astronaut")
    rng = np.random.default_rng(0)
    noisy = grey.copy()
    hit = rng.random(grey.shape) < 0.3
    noisy[hit] = (rng.random(int(hit.sum())) < 0.5).astype(np.float32)
    found = _alone(window, on=True).detect(visible=noisy)
    clean_face = np.array(_alone(window, on=True).detect(visible=grey)[0].box)
    from firebot.detection.boxes import box_iou

    assert found and box_iou(clean_face[None], np.array([d.box for d in found])).max() >= 0.5


def test_cascade_check_bad_input(check):
    grey = np.zeros((64, 64), np.float32)
    with pytest.raises(ValueError, match="grey"):
        check.agrees(np.zeros((64, 64, 3), np.float32), [[0, 0, 10, 10]])
    with pytest.raises(ValueError, match="boxes"):
        check.agrees(grey, [[0, 0, 10]])
    assert check.agrees(grey, np.zeros((0, 4))).shape == (0,)
    assert check.agrees(grey, [[5, 5, 5, 9]]).tolist() == [False]  # no width: nothing there
    for bad, message in [
        ({"context": 0.5}, "context"),
        ({"face_px": 10}, "face_px"),
        ({"size_range": (2.0, 1.0)}, "size_range"),
        ({"scale_factor": 1.0}, "scale_factor"),
        ({"min_iou": 0.0}, "min_iou"),
    ]:
        with pytest.raises(ValueError, match=message):
            CascadeCheckConfig(**bad)
