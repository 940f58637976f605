"""The detector's speed paths (oneDNN layers, the sparse second stage) give the plain paths'
outputs: same boxes, scores within 1e-5."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from firebot.detection import detector as detect
from firebot.detection import windows
from firebot.detection.cnn import DeepCNN
from firebot.detection.detector import Detector
from firebot.detection.windows import block_mean, conv_score_map, deep_fast_scores, deep_scores_at


def _scene(rows: int, cols: int) -> np.ndarray:
    """A real grey photograph (scikit-image's astronaut) resized to rows × columns."""
    import cv2
    from skimage import data

    grey = cv2.cvtColor(data.astronaut(), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255
    return cv2.resize(grey, (cols, rows), interpolation=cv2.INTER_AREA)


@pytest.fixture(scope="module")
def detector() -> Detector:
    det = Detector.load()
    assert det.proposal is not None and isinstance(det.model, DeepCNN)
    return det


def test_onednn_score_maps_equal_the_modules(detector, monkeypatch):
    """conv_score_map on oneDNN tensors equals the nets' own score_map, for both stages."""
    level = _scene(180, 230)
    fast_deep = conv_score_map(detector.model, level[None])
    fast_prop = conv_score_map(detector.proposal, block_mean(level, 2)[None])
    monkeypatch.setattr(windows, "USE_MKLDNN", False)
    plain_deep = conv_score_map(detector.model, level[None])
    plain_prop = conv_score_map(detector.proposal, block_mean(level, 2)[None])
    assert fast_deep.shape == plain_deep.shape == (1, 38, 52)
    assert np.max(np.abs(fast_deep - plain_deep)) <= 1e-5
    assert np.max(np.abs(fast_prop - plain_prop)) <= 1e-5
    assert np.ptp(plain_deep) > 0.5  # real scores, not a constant map


def test_onednn_copy_follows_weight_changes(detector):
    """Changing a net's weights in place rebuilds its oneDNN copy (no stale scores)."""
    import copy

    model = copy.deepcopy(detector.model)
    level = _scene(120, 140)
    before = conv_score_map(model, level[None])
    with torch.no_grad():
        model.head.bias[1] += 3.0
    after = conv_score_map(model, level[None])
    assert np.all(after > before)


@pytest.mark.parametrize("fraction", [0.02, 0.3, 1.0])
def test_sparse_second_stage_equals_the_dense_map(detector, fraction):
    """deep_scores_at equals the dense score map at the asked entries: few (sparse layers),
    some, and all of them (the dense fallback of each layer)."""
    level = _scene(217, 289)
    dense = deep_fast_scores(detector.model, level)
    n_r, n_c = (level.shape[0] - 30) // 4 + 1, (level.shape[1] - 26) // 4 + 1
    rng = np.random.default_rng(0)
    flat = np.sort(rng.choice(n_r * n_c, max(1, int(fraction * n_r * n_c)), replace=False))
    ii, jj = np.divmod(flat, n_c)
    sparse = deep_scores_at(detector.model, level, ii, jj)
    assert sparse.shape == (len(ii),)
    assert np.max(np.abs(sparse - dense[ii, jj])) <= 1e-5


def test_sparse_second_stage_refuses_windows_outside_the_frame(detector):
    """Asking for a window past the frame's edge is a clear error."""
    level = _scene(100, 100)
    with pytest.raises(ValueError, match="does not fit"):
        deep_scores_at(detector.model, level, np.array([50]), np.array([0]))
    with pytest.raises(TypeError, match="DeepCNN"):
        deep_scores_at(detector.proposal, level, np.array([0]), np.array([0]))


def test_fast_detection_equals_the_plain_paths(detector, monkeypatch):
    """Full pyramid detection: the fast paths give the same boxes and scores (≤ 1e-5) as the
    plain module calls with a full-level or crop second stage."""
    frame = _scene(240, 320)
    fast = detector.detect_frame(frame, score_threshold=0.05)
    fast_raw = detector.score_levels(frame)
    monkeypatch.setattr(windows, "USE_MKLDNN", False)
    monkeypatch.setattr(detect, "USE_SPARSE_SECOND_STAGE", False)
    plain = detector.detect_frame(frame, score_threshold=0.05)
    plain_raw = detector.score_levels(frame)
    assert len(fast) == len(plain) > 3
    for a, b in zip(fast, plain, strict=True):
        np.testing.assert_allclose(a.box, b.box, atol=1e-9)
        assert abs(a.score - b.score) <= 1e-5
    np.testing.assert_allclose(fast_raw[0], plain_raw[0], atol=1e-9)
    assert np.max(np.abs(fast_raw[1] - plain_raw[1])) <= 1e-5


def test_block_mean_fast_case_equals_the_reshaped_mean():
    """The 2×2 block mean by strided slices equals numpy's reshaped mean (odd sizes cut)."""
    frame = np.random.default_rng(3).random((157, 212), dtype=np.float32)
    expected = frame[:156].reshape(78, 2, 106, 2).mean(axis=(1, 3), dtype=np.float32)
    got = block_mean(frame, 2)
    assert got.shape == (78, 106)
    assert np.max(np.abs(got - expected)) <= 1e-7


def test_levels_in_parallel_give_the_same_windows(detector):
    """torch_threads=2 scores the pyramid levels on two threads: same boxes, same scores,
    same order as one thread."""
    import dataclasses

    frame = _scene(240, 320)
    one = detector.score_levels(frame)
    two = detector.score_levels(frame, dataclasses.replace(detector.config, torch_threads=2))
    assert len(one[1]) > 20
    np.testing.assert_array_equal(one[0], two[0])
    np.testing.assert_array_equal(one[1], two[1])


def test_detect_frames_equals_frame_by_frame(detector):
    """The batched pyramid of equal-size frames gives each frame's own detections."""
    import cv2
    from skimage import data

    plain = Detector(detector.model, config=detect.DetectConfig(min_face=24, score_threshold=0.05))
    frames = [_scene(150, 200), cv2.resize(data.camera().astype(np.float32) / 255, (200, 150))]
    frames.append(np.ascontiguousarray(frames[0][:, ::-1]))
    batched = plain.detect_frames(np.stack(frames), batch=2)
    assert sum(map(len, batched)) > 10
    for frame, found in zip(frames, batched, strict=True):
        single = plain.detect_frame(frame)
        assert len(found) == len(single)
        np.testing.assert_allclose([d.box for d in found], [d.box for d in single], atol=1e-6)
        np.testing.assert_allclose([d.score for d in found], [d.score for d in single], atol=1e-5)
    with pytest.raises(ValueError, match="stack"):
        plain.detect_frames(frames[0])
    with pytest.raises(ValueError, match="smaller than one detection window"):
        plain.detect_frames(np.zeros((2, 20, 20), np.float32))
