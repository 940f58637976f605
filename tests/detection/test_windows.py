"""Sliding windows: the paper's geometry, and the fast paths equal the crop-every-window reference."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.nn import functional as F

from firebot.detection.cnn import DeepCNN, PaperCNN, load_model
from firebot.detection.detector import DEFAULT_WEIGHTS, PAPER_WEIGHTS
from firebot.detection.windows import (
    crop_windows,
    deep_fast_scores,
    deep_reference_scores,
    paper_fast_scores,
    reference_scores,
    window_origins,
)


def _scene(rows: int, cols: int) -> np.ndarray:
    """A real grey photograph (scikit-image's astronaut) resized to rows × columns."""
    import cv2
    from skimage import data

    grey = cv2.cvtColor(data.astronaut(), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255
    return cv2.resize(grey, (cols, rows), interpolation=cv2.INTER_AREA)


def test_paper_window_grid_on_640x480():
    """130×150 windows every 13 columns / 15 rows: 40 × 23 positions on a 640×480 frame."""
    assert len(window_origins(640, 130, 13)) == 40
    assert len(window_origins(480, 150, 15)) == 23
    assert window_origins(100, 130, 13).size == 0


def test_crop_windows_takes_the_right_pixels():
    """A cropped window equals the frame slice at its origin."""
    frame = np.arange(200 * 180, dtype=np.float32).reshape(200, 180)
    crops = crop_windows(frame, np.array([0, 15]), np.array([13, 26]))
    assert crops.shape == (4, 150, 130)
    np.testing.assert_array_equal(crops[3], frame[15:165, 26:156])


def test_paper_fast_path_equals_reference_with_shipped_weights():
    """Shared-convolution scores equal crop-every-window scores (max |Δ| ≤ 1e-5), odd strides."""
    model, _ = load_model(PAPER_WEIGHTS)
    frame = _scene(241, 300)  # odd sizes; both parities of origin in rows and columns
    fast, rows, cols = paper_fast_scores(model, frame)
    ref, rows_ref, cols_ref = reference_scores(model, frame)
    np.testing.assert_array_equal(rows, rows_ref)
    np.testing.assert_array_equal(cols, cols_ref)
    assert fast.shape == (len(rows), len(cols)) == (7, 14)
    assert np.max(np.abs(fast - ref)) <= 1e-5
    assert np.ptp(ref) > 1e-3  # the scores vary, so equality is not trivial


@pytest.mark.parametrize("stride", [(15, 13), (14, 12), (1, 3)])
def test_paper_fast_path_equals_reference_for_any_stride(stride):
    """Random-weight paper net: the four-phase pooling is exact for even and odd strides."""
    torch.manual_seed(0)
    model = PaperCNN().eval()
    with torch.no_grad():
        model.fc.weight.mul_(5)  # spread the probabilities away from 0.5
    frame = (
        np.random.default_rng(0).random((156, 140), dtype=np.float32)
        if stride == (1, 3)
        else _scene(190, 181)
    )
    fast, _, _ = paper_fast_scores(model, frame, *stride)
    ref, _, _ = reference_scores(model, frame, *stride)
    assert np.max(np.abs(fast - ref)) <= 1e-5
    assert np.ptp(ref) > 1e-3


def test_deep_fast_path_equals_reference_with_shipped_weights():
    """Deep net on the stem-pooled frame equals classifying each 150×130 crop (20 px grid)."""
    model, _ = load_model(DEFAULT_WEIGHTS)
    assert isinstance(model, DeepCNN)
    frame = _scene(230, 215)
    ref, rows, cols = deep_reference_scores(model, frame)
    pooled = F.avg_pool2d(torch.from_numpy(frame)[None, None], 5)[0, 0].numpy()
    fast = deep_fast_scores(model, pooled)[: len(rows), : len(cols)]
    assert fast.shape == ref.shape == (5, 5)
    assert np.max(np.abs(fast - ref)) <= 1e-5


def test_frame_smaller_than_a_window_is_refused():
    """A frame smaller than 150×130 raises a ValueError naming the sizes."""
    model = PaperCNN()
    with pytest.raises(ValueError, match="smaller than one 150×130 window"):
        paper_fast_scores(model, np.zeros((149, 300), np.float32))
    with pytest.raises(ValueError, match="smaller than one"):
        reference_scores(model, np.zeros((200, 100), np.float32))
    with pytest.raises(TypeError, match="float"):
        reference_scores(model, np.zeros((200, 200), np.uint8))


def test_cascade_scores_equal_the_deep_score_map():
    """With every proposal accepted, the cascade's second-stage scores equal the deep net's
    fully convolutional score map at the same boxes (the two stages share one grid)."""
    from firebot.detection.detector import Detector

    det = Detector.load()
    assert det.proposal is not None
    frame = _scene(240, 320)
    boxes_c, scores_c, _level = det._cascade_level(frame, 60.0, threshold=0.0)
    boxes_d, scores_d = det._conv_level(frame, 60.0)
    assert len(boxes_c) > 20
    lookup = {tuple(np.round(b, 3)): s for b, s in zip(boxes_d, scores_d, strict=True)}
    matched = [
        abs(lookup[tuple(np.round(b, 3))] - s) for b, s in zip(boxes_c, scores_c, strict=True)
    ]
    assert max(matched) <= 1e-5
