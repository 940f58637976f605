"""The single-shot thermal detector: targets, decoding, resumable training, the shipped model."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from firebot.detection.cnn import CentreNet, CentreNetConfig, load_model
from firebot.detection.singleshot import (
    THERMAL_CENTRE_WEIGHTS,
    SingleShotDetector,
    decode,
    pad_to_multiple,
)
from firebot.detection.training.singleshot import (
    CentreTrainConfig,
    centre_loss,
    heat_targets,
    make_batch,
    train_centre,
    training_scenes,
)


def _output_from_targets(boxes: np.ndarray, rows: int, cols: int, stride: int = 4):
    """The network output that would say exactly these faces (heat logit ±, regression)."""
    heat, cells, regression = heat_targets(boxes, rows, cols, stride)
    out = torch.zeros(5, rows // stride, cols // stride)
    out[0] = torch.where(torch.from_numpy(heat) >= 1.0, 8.0, -8.0)
    for (i, j), target in zip(cells, regression, strict=True):
        out[1:, i, j] = torch.from_numpy(target)
    return out, heat


def test_targets_peak_at_each_face_centre_and_decode_back_to_the_boxes():
    boxes = np.array(
        [[10.0, 20.0, 22.0, 35.0], [60.0, 8.0, 100.0, 58.0], [130.0, 70.0, 137.0, 79.0]]
    )
    out, heat = _output_from_targets(boxes, 96, 144)
    assert heat.shape == (24, 36) and heat.max() == 1.0 and (heat >= 1.0).sum() == 3
    # The peak's spread grows with the face: the 40 px face's heat reaches farther.
    assert heat[8, 20 + 2] > heat[18, 33 + 2]
    found, scores = decode(out, 4, 0.5)
    order = np.argsort(found[:, 0])
    np.testing.assert_allclose(found[order], boxes, atol=1e-4)
    assert np.all(scores > 0.99)


def test_decode_keeps_only_local_maxima_above_the_threshold():
    out = torch.full((5, 10, 10), -8.0)
    out[0, 4, 4], out[0, 4, 5], out[0, 8, 1] = 2.0, 1.0, -0.5  # 0.88, 0.73 (not a peak), 0.38
    boxes, scores = decode(out, 4, 0.3)
    assert len(boxes) == 2 and set(np.round(scores, 2)) == {0.88, 0.38}
    assert len(decode(out, 4, 0.5)[0]) == 1


def test_centre_net_runs_on_any_padded_size_and_gives_cells_of_four_pixels():
    model = CentreNet().eval()
    frame = pad_to_multiple(np.random.default_rng(0).random((121, 161), np.float32), 16)
    assert frame.shape == (128, 176)
    with torch.no_grad():
        out = model(torch.from_numpy(frame)[None, None])
    assert out.shape == (1, 5, 32, 44)


def test_loss_falls_when_the_network_fits_one_batch(shared_data):
    scenes = training_scenes(shared_data)[:8]
    cfg = CentreTrainConfig(batch=4, crop_rows=64, crop_cols=80)
    torch.manual_seed(0)
    model = CentreNet(CentreNetConfig(channels=(8, 8, 16, 16, 16)))
    batch = make_batch(scenes, np.random.default_rng(1), cfg, 4)
    assert batch[0].shape == (4, 1, 64, 80) and len(batch[2]) > 0
    optimizer = torch.optim.Adam(model.parameters(), 3e-3)
    first = None
    for _ in range(25):
        loss, _parts = centre_loss(model(batch[0]), *batch[1:])
        first = float(loss.detach()) if first is None else first
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    assert float(loss.detach()) < 0.6 * first


def test_training_never_reads_the_held_out_participants(shared_data):
    with pytest.raises(ValueError, match="held out"):
        training_scenes(shared_data, participants=("1", "5"))
    names = {len(training_scenes(shared_data))}
    assert names == {516}  # participants 1-4 only


@pytest.mark.slow
def test_a_stopped_run_resumed_gives_the_same_weights(shared_data, tmp_path):
    cfg = CentreTrainConfig(steps=4, batch=4, crop_rows=64, crop_cols=80, checkpoint_every=2)
    net = CentreNetConfig(channels=(8, 8, 16, 16, 16))
    kwargs = {"seed": 3, "data_root": shared_data, "net_config": net, "progress": False}
    whole = train_centre(cfg, tmp_path / "whole", **kwargs)
    train_centre(cfg, tmp_path / "crashed", stop_after=2, **kwargs)
    assert not (tmp_path / "crashed" / "thermal_centre.safetensors").exists()
    resumed = train_centre(cfg, tmp_path / "crashed", **kwargs)
    a, b = load_model(whole)[0].state_dict(), load_model(resumed)[0].state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    card = load_model(resumed)[1]
    assert card.seed == 3 and card.training["history"][-1]["step"] == 4


needs_weights = pytest.mark.skipif(
    not THERMAL_CENTRE_WEIGHTS.exists(), reason="no shipped thermal_centre.safetensors"
)


def _thermal_ap(detector, scenes) -> float:
    from firebot.detection.evaluation.metrics import evaluate_detections

    predictions = []
    for scene in scenes:
        found = detector.detect(thermal=scene.thermal, score_threshold=0.05)
        predictions.append(
            (np.array([d.box for d in found]).reshape(-1, 4), np.array([d.score for d in found]))
        )
    return evaluate_detections(predictions, [s.boxes for s in scenes], 0.5).ap


@needs_weights
def test_shipped_model_finds_validation_participants_faces_with_their_boxes(shared_data):
    """Issue 11's bar: AP@0.5 >= 0.7 on every frame of participants 5 and 6 (never trained
    on), at the default box convention (the YOLO box); the window detector scores 0.41 there.
    The shipped model has 0.777 (benchmarks/RESULTS.md, "Thermal alone")."""
    from firebot.detection.evaluation.datasets import load_thermal_scenes

    scenes = load_thermal_scenes(shared_data, participants=("5", "6"))
    assert len(scenes) == 301
    assert _thermal_ap(SingleShotDetector.load(), scenes) >= 0.7


@needs_weights
def test_shipped_model_finds_faces_seen_by_another_thermal_camera(shared_data):
    """The clutter set's thermal halves (FLIR Vue Pro heads in VIFB / TNO infrared scenes,
    validation subjects, held-out scenes): a model trained on the Lepton scenes alone scored
    0.03 here; the shipped one also learnt from other cameras' composites."""
    from firebot.detection.evaluation.clutter import ClutterConfig, load_clutter_sets
    from firebot.detection.evaluation.metrics import evaluate_detections

    scenes = load_clutter_sets(shared_data, ClutterConfig(n_scenes=10, noise_levels=(0.0,)))[0.0]
    detector = SingleShotDetector.load()
    predictions = []
    for scene in scenes:
        found = detector.detect(thermal=scene.thermal, score_threshold=0.05, min_face=24)
        predictions.append(
            (np.array([d.box for d in found]).reshape(-1, 4), np.array([d.score for d in found]))
        )
    assert evaluate_detections(predictions, [s.boxes for s in scenes], 0.5).ap >= 0.9


@needs_weights
def test_shipped_model_beats_the_window_model_on_group_shots_it_never_saw(shared_data):
    """The group shots are read by no training or choice; there the single-shot model is
    ahead of the window detector it replaces for thermal images (0.65 vs 0.41 here)."""
    from firebot.detection.detector import Detector
    from firebot.detection.evaluation.datasets import load_thermal_scenes

    scenes = load_thermal_scenes(shared_data, participants=("group1",), every=6)
    single_shot = _thermal_ap(SingleShotDetector.load(), scenes)
    assert single_shot >= _thermal_ap(Detector.load(), scenes) + 0.05


@needs_weights
def test_shipped_model_is_deterministic_and_refuses_visible_images():
    from skimage import data

    detector = SingleShotDetector.load()
    grey = data.camera().astype(np.float32) / 255
    first = detector.detect(thermal=grey, score_threshold=0.05)
    assert first and first == detector.detect(thermal=grey, score_threshold=0.05)
    # The frozen, inference-optimised copy finds what the module itself finds.
    plain = detector.detect(thermal=grey, score_threshold=0.05, frozen=False)
    assert len(plain) == len(first)
    np.testing.assert_allclose([d.box for d in plain], [d.box for d in first], atol=1e-3)
    np.testing.assert_allclose([d.score for d in plain], [d.score for d in first], atol=1e-5)
    with pytest.raises(ValueError, match="reads the thermal camera only"):
        detector.detect(visible=grey)
    with pytest.raises(ValueError, match="grey float rows × columns"):
        detector.detect_frame(np.zeros((4, 5, 3), np.float32))
    with pytest.raises(ValueError, match="holds a DeepCNN, not a CentreNet"):
        SingleShotDetector.load(THERMAL_CENTRE_WEIGHTS.with_name("detector.safetensors"))


def test_pair_training_frames_use_training_subjects_and_scenes_only(shared_data, monkeypatch):
    from firebot.detection.evaluation import composites
    from firebot.detection.training import singleshot
    from firebot.splits import is_rgbt_val_subject, rgbt_subject

    seen_scenes, seen_faces = [], []
    real_load, real_make = composites.load_scene_pairs, composites.make_composite_scenes

    def load_spy(names, root=None):
        seen_scenes.extend(names)
        return real_load(names, root)

    def make_spy(faces, scenes, config=None, seed=0):
        seen_faces.extend(f.name for f in faces)
        return real_make(faces, scenes, config, seed)

    monkeypatch.setattr(composites, "load_scene_pairs", load_spy)
    monkeypatch.setattr(composites, "make_composite_scenes", make_spy)
    frames = singleshot.pair_training_frames(shared_data, n_frames=6, seed=0)
    held_out = set(composites.heldout_scene_names(shared_data)) | {"vifb/labMan"}
    assert seen_scenes and not set(seen_scenes) & held_out
    assert seen_faces and not any(is_rgbt_val_subject(rgbt_subject(f)) for f in seen_faces)
    composite, smoke = frames[:6], frames[6:]
    assert len(smoke) == 516  # the training participants' thermal scenes, visible flat
    for pair, boxes in composite:
        assert pair.shape == (2, 120, 160) and pair.dtype == np.uint8 and len(boxes) >= 1
        widths = boxes[:, 2] - boxes[:, 0]
        assert np.all((widths > 6) & (widths < 45))
    flat = smoke[0][0][0]
    assert flat.min() == flat.max()


@needs_weights
def test_a_thermal_image_alone_goes_to_the_single_shot_model():
    from firebot.detection.paired import PairedDetector, thermal_alone_detector

    assert isinstance(thermal_alone_detector(), SingleShotDetector)
    paired = PairedDetector.load()
    assert isinstance(paired.thermal_detector, SingleShotDetector)
    assert (
        PairedDetector.load(
            THERMAL_CENTRE_WEIGHTS.with_name("detector.safetensors")
        ).thermal_detector
        is None
    )


def test_visible_training_frames_use_training_photos_and_face_free_scenes_only(
    shared_data, monkeypatch
):
    from firebot.detection.training import data, singleshot

    splits = []
    real_files, real_scenes = data.lfw_files, data.scene_images

    def files_spy(root=None, split="train", limit=None):
        splits.append(("lfw", split))
        return real_files(root, split, limit)

    def scenes_spy(root=None, split="train", limit=None):
        splits.append(("scenes", split))
        return real_scenes(root, split, limit)

    monkeypatch.setattr(data, "lfw_files", files_spy)
    monkeypatch.setattr(data, "scene_images", scenes_spy)
    frames = singleshot.visible_training_frames(shared_data, n_frames=12, seed=0)
    assert splits == [("lfw", "train"), ("scenes", "train")]
    low, high = singleshot.VISIBLE_FACE_WIDTH_PX
    for frame, boxes in frames:
        assert frame.shape == (240, 320) and frame.dtype == np.uint8 and 1 <= len(boxes) <= 5
        widths = boxes[:, 2] - boxes[:, 0]
        assert np.all((widths >= low - 1) & (widths <= high + 1))
        assert np.all(boxes[:, :2] >= 0) and np.all(boxes[:, 2] <= 320) and np.all(boxes[:, 3] <= 240)
    again = singleshot.visible_training_frames(shared_data, n_frames=12, seed=0)
    assert all(np.array_equal(a[0], b[0]) for a, b in zip(frames, again, strict=True))
    splits.clear()
    singleshot.visible_training_frames(shared_data, n_frames=2, seed=0, split="val")
    assert splits == [("lfw", "val"), ("scenes", "val")]


def test_a_visible_model_reads_the_visible_camera_and_a_visible_image_alone_goes_to_it():
    from skimage import data

    from firebot.detection.detector import Detector
    from firebot.detection.paired import PairedDetector

    torch.manual_seed(0)
    model = CentreNet(CentreNetConfig(camera="visible", threshold=0.0)).eval()
    visible = SingleShotDetector(model)
    assert visible.camera == "visible" and SingleShotDetector(CentreNet().eval()).camera == "thermal"
    photo = data.astronaut()
    found = visible.detect(visible=photo)
    assert found  # threshold 0: every peak of the untrained heat map is a "face"
    with pytest.raises(ValueError, match="reads the visible camera only"):
        visible.detect(thermal=photo)
    with pytest.raises(ValueError, match=r"give a visible image \(visible=\)"):
        visible.detect()
    paired = PairedDetector(Detector.load(), visible_detector=visible)
    alone = {d.box for d in paired.detect(visible=photo)}
    # the visible model's boxes (those spanning two confident ones dropped), not the windows'
    assert alone and alone <= {d.box for d in found}
    assert not alone & {d.box for d in PairedDetector(Detector.load()).detect(visible=photo)}
    with pytest.raises(ValueError, match="visible_detector must be"):
        PairedDetector(Detector.load(), visible_detector=SingleShotDetector(CentreNet().eval()))
