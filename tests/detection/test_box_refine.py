"""The box refiner: geometry, crops, the shipped network on held-out faces, training, detection."""

from __future__ import annotations

import json

import numpy as np
import pytest

from firebot.cli import main
from firebot.detection import boxes as box_geometry
from firebot.detection import refine as box_refine
from firebot.detection.boxes import box_iou
from firebot.detection.cnn import BoxCNN, build_model, load_model
from firebot.detection.detector import BOX_NAME, DEFAULT_WEIGHTS, Detector
from firebot.detection.training import refine as br
from firebot.detection.windows import crop_to_window


def _random_boxes(rng, n: int, corner_max: float, sizes: tuple[float, float]) -> np.ndarray:
    """``n`` boxes (x0, y0, x1, y1): corners uniform in [0, corner_max), sides in ``sizes``."""
    corner = rng.uniform(0, corner_max, (n, 2))
    return np.concatenate([corner, corner + rng.uniform(*sizes, (n, 2))], axis=1)


def test_offsets_round_trip_and_known_values():
    rng = np.random.default_rng(0)
    windows = _random_boxes(rng, 50, 100, (5, 80))
    faces = _random_boxes(rng, 50, 100, (5, 80))
    offsets = box_geometry.box_offsets(windows, faces)
    np.testing.assert_allclose(box_geometry.apply_offsets(windows, offsets), faces, atol=1e-9)
    # A face half the window's size, a quarter window to the right of its centre.
    got = box_geometry.box_offsets([[0, 0, 100, 200]], [[50, 50, 100, 150]])
    np.testing.assert_allclose(got, [[0.25, 0.0, np.log(0.5), np.log(0.5)]])


def test_geometry_rejects_bad_boxes():
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        box_geometry.apply_offsets(np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"x1 >=? x0"):
        box_geometry.box_offsets([[10, 0, 5, 10]], [[0, 0, 10, 10]])
    with pytest.raises(ValueError, match="must match"):
        box_geometry.apply_offsets([[0, 0, 10, 10]], np.zeros((2, 4)))


def test_crop_region_matches_a_crop_of_the_whole_image():
    from skimage import data as skdata

    grey = skdata.camera().astype(np.float32) / 255
    # Upscaled crops (box smaller than the window) read only interior pixels: identical.
    for box in [(100.3, 50.7, 165.0, 125.1), (-20.0, -10.0, 40.0, 60.0), (480, 470, 530, 530)]:
        np.testing.assert_allclose(
            box_refine.crop_region(grey, box), crop_to_window(grey, box), atol=1e-5
        )
    # A downscaled crop is area-filtered from a slightly different pixel grid: close.
    box = (60.0, 40.0, 380.0, 409.0)
    diff = np.abs(box_refine.crop_region(grey, box) - crop_to_window(grey, box))
    assert diff.mean() < 0.01


def test_jittered_windows_follow_the_configured_ranges():
    rng = np.random.default_rng(3)
    face = np.array([100.0, 100.0, 160.0, 170.0])
    cfg = br.BoxJitterConfig(scale_range=(0.8, 1.25), max_shift=0.2)
    windows = np.array([br.jittered_window(face, rng, cfg) for _ in range(500)])
    width = windows[:, 2] - windows[:, 0]
    base = np.sqrt(60 * 70 / br.WINDOW_ASPECT)
    assert width.min() >= 0.8 * base - 1e-9 and width.max() <= 1.25 * base + 1e-9
    np.testing.assert_allclose((windows[:, 3] - windows[:, 1]) / width, br.WINDOW_ASPECT)
    dx = (windows[:, 0] + windows[:, 2]) / 2 - 130
    assert np.abs(dx).max() <= 0.2 * 60 + 1e-9


def test_samples_targets_point_at_the_face():
    """A synthetic bright square on black: the target box of every sample is the square."""
    img = np.zeros((200, 200), np.float32)
    img[60:140, 70:140] = 1.0
    face = np.array([[70.0, 60.0, 140.0, 140.0]])
    windows, targets = br.jittered_samples([[(img, face)]], 40, np.random.default_rng(0))
    unit = np.tile([[0.0, 0.0, 130.0, 150.0]], (40, 1))
    boxes = box_geometry.apply_offsets(unit, targets.astype(np.float64))
    rows, cols = np.mgrid[0:150, 0:130]
    for w, b in zip(windows, boxes, strict=True):
        x0, y0, x1, y1 = b
        inside = (cols > x0 + 3) & (cols < x1 - 4) & (rows > y0 + 3) & (rows < y1 - 4)
        outside = (cols < x0 - 3) | (cols > x1 + 2) | (rows < y0 - 3) | (rows > y1 + 2)
        assert w[inside].min() >= 200 and w[outside].max(initial=0) <= 55
    with pytest.raises(ValueError, match="no face windows"):
        br.jittered_samples([[(img, np.zeros((0, 4)))]], 5, np.random.default_rng(0))


def test_shipped_refiner_is_a_box_cnn_with_a_card():
    model, card = load_model(DEFAULT_WEIGHTS.with_name(BOX_NAME))
    assert isinstance(model, BoxCNN) and card.arch == "box" and card.seed is not None
    val = card.metrics["val"]
    assert val["iou_at_least_0.5_after"] > val["iou_at_least_0.5_before"]
    assert isinstance(Detector.load().box_refiner, BoxCNN)


@pytest.mark.shared_data
def test_shipped_refiner_moves_held_out_windows_onto_faces(shared_data):
    """faces_lfw validation photos (never trained on): windows drawn around each face at
    0.6–1.6× its size and ±30 % off-centre mostly land on the face after refinement."""
    model, _card = load_model(DEFAULT_WEIGHTS.with_name(BOX_NAME))
    groups = br.validation_groups(shared_data, limit=150)
    windows, targets = br.jittered_samples(list(groups.values()), 600, np.random.default_rng(7))
    m = br.refinement_metrics(model, windows, targets)
    assert m["iou_at_least_0.5_after"] >= m["iou_at_least_0.5_before"] + 0.25
    assert m["mean_iou_after"] >= m["mean_iou_before"] + 0.12


@pytest.mark.shared_data
def test_refinement_puts_more_held_out_thermal_faces_at_iou_half(shared_data):
    """Held-out thermal scenes (participants 5, 6 and the group shots, upscaled ×4 as in the
    evaluation): more faces get a detection at IoU ≥ 0.5 with the refiner than with the raw
    windows (measured 48 vs 41 of 68 faces)."""
    from firebot.detection.evaluation.datasets import load_thermal_scenes

    det = Detector.load()
    found = {}
    for refine in (True, False):
        best = []
        for scene in load_thermal_scenes(shared_data, every=15):
            dets = det.detect(thermal=scene.thermal, refine_boxes=refine)
            iou = box_iou(scene.boxes, np.array([d.box for d in dets]).reshape(-1, 4))
            best.extend(iou.max(axis=1) if iou.size else np.zeros(len(scene.boxes)))
        found[refine] = np.array(best)
    assert len(found[True]) >= 60
    assert (found[True] >= 0.5).mean() >= (found[False] >= 0.5).mean() + 0.05
    assert found[True].mean() > found[False].mean()


def test_detector_refuses_a_wrong_companion(tmp_path):
    from firebot.detection.cnn import ModelCard, save_model

    path = save_model(
        build_model("proposal"), tmp_path / "p.safetensors", ModelCard("proposal", {})
    )
    with pytest.raises(ValueError, match="not a box refiner"):
        Detector.load(box_path=path)
    with pytest.raises(TypeError, match="BoxCNN"):
        Detector(build_model("deep"), box_refiner=build_model("proposal"))


def test_cli_rejects_classifier_flags_for_the_box_refiner(tmp_path, capsys):
    argv = ["detector", "train", "--arch", "box", "--out", str(tmp_path), "--hard-negatives", "3"]
    assert main(argv) == 2
    assert "--hard-negatives do not apply to --arch box" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.shared_data
def test_box_training_resume_equals_uninterrupted(shared_data, tmp_path):
    """``detector train --arch box``: a crash in epoch 2 and a resume give the same weights as
    an uninterrupted run; the file has a card and loads as a detector's refiner."""
    from safetensors.torch import load_file

    small = dict(
        thermal_limit=6,
        mosaic_limit=3,
        val_samples=64,
        val_lfw_limit=10,
        batch_size=32,
    )
    original = br.BoxTrainConfig
    monkey = pytest.MonkeyPatch()
    monkey.setattr(br, "BoxTrainConfig", lambda **kw: original(**{**small, **kw}))
    args = [
        "--arch",
        "box",
        "--seed",
        "2",
        "--data",
        str(shared_data),
        "--epochs",
        "2",
        "--lfw-limit",
        "12",
        "--windows-per-epoch",
        "96",
    ]
    try:
        a, b = tmp_path / "a", tmp_path / "b"
        assert main(["detector", "train", "--out", str(a), *args]) == 0
        metrics, calls = br.refinement_metrics, []

        def crash_in_epoch_2(*x, **kw):
            calls.append(1)
            if len(calls) == 2:
                raise KeyboardInterrupt("simulated crash")
            return metrics(*x, **kw)

        monkey.setattr(br, "refinement_metrics", crash_in_epoch_2)
        with pytest.raises(KeyboardInterrupt):
            main(["detector", "train", "--out", str(b), *args])
        assert json.loads((b / "checkpoint.json").read_text())["epoch"] == 1
        monkey.setattr(br, "refinement_metrics", metrics)
        assert main(["detector", "train", "--out", str(b), *args]) == 0
    finally:
        monkey.undo()
    wa, wb = load_file(a / "box.safetensors"), load_file(b / "box.safetensors")
    assert all(np.array_equal(wa[k].numpy(), wb[k].numpy()) for k in wa)
    assert (a / "box.safetensors").read_bytes() == (b / "box.safetensors").read_bytes()
    card = json.loads((a / "box.json").read_text())
    assert card["arch"] == "box" and card["seed"] == 2
    assert set(card["data"]["train_faces"]) == {"lfw", "mosaic", "thermal"}
    det = Detector.load(DEFAULT_WEIGHTS, box_path=a / "box.safetensors")
    assert isinstance(det.box_refiner, BoxCNN)


def test_fast_and_plain_refiner_paths_agree():
    """The oneDNN path of ``predict_offsets`` equals the plain module on real windows."""
    from skimage import data as skdata

    from firebot.detection import windows

    model, _card = load_model(DEFAULT_WEIGHTS.with_name(BOX_NAME))
    grey = skdata.astronaut().mean(axis=2).astype(np.float32) / 255
    rng = np.random.default_rng(0)
    crops = np.stack(
        [
            box_refine.crop_region(grey, br.jittered_window((180, 40, 330, 230), rng, br.BoxJitterConfig()))
            for _ in range(40)
        ]
    )
    flag = windows.USE_MKLDNN
    try:
        windows.USE_MKLDNN = False
        plain = box_refine.predict_offsets(model, crops)
        windows.USE_MKLDNN = True
        fast = box_refine.predict_offsets(model, crops, batch=16)
    finally:
        windows.USE_MKLDNN = flag
    np.testing.assert_allclose(fast, plain, atol=1e-5)
    assert np.abs(plain).max() > 0.01  # real offsets, not zeros


def test_paired_iou_is_the_diagonal_of_box_iou():
    rng = np.random.default_rng(5)
    a = _random_boxes(rng, 100, 50, (1, 40))
    b = _random_boxes(rng, 100, 50, (1, 40))
    np.testing.assert_allclose(br._paired_iou(a, b), np.diag(box_iou(a, b)), atol=1e-12)


@pytest.mark.shared_data
def test_more_refiner_passes_place_validation_faces_better(shared_data):
    """On the visible validation scenes (validation faces_lfw photos in held-out scenes, never
    trained on) a second and further refiner pass moves boxes onto faces the first left off:
    AP@0.5 0.852 with one pass, 0.907 with four over all 200 (measured); the same windows and
    scores, so only the boxes change. A pass count below one is refused."""
    from firebot.detection.evaluation.metrics import evaluate_detections
    from firebot.detection.training.singleshot import visible_validation_scenes

    scenes = visible_validation_scenes(shared_data)[:60]
    det = Detector.load()
    ap = {}
    for passes in (1, 4):
        preds = []
        for scene in scenes:
            found = det.detect(visible=scene.visible, score_threshold=0.3, refine_passes=passes)
            preds.append((np.array([d.box for d in found]).reshape(-1, 4),
                          np.array([d.score for d in found])))  # fmt: skip
        ap[passes] = evaluate_detections(preds, [s.boxes for s in scenes]).ap
    assert ap[4] >= ap[1] + 0.02, ap
    with pytest.raises(ValueError, match="refine_passes must be >= 1"):
        det.detect(visible=scenes[0].visible, refine_passes=0)
