"""Detection: planted faces are found, the shipped model's real accuracy, bad input, the CLI."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from firebot.cli import main
from firebot.detection.boxes import nms
from firebot.detection.detector import (
    PAPER_WEIGHTS,
    DetectConfig,
    Detection,
    Detector,
    detect,
    pyramid_face_widths,
)
from firebot.detection.training import data as vdata
from firebot.imageio import load_image, save_png


def _iou(a, b) -> float:
    w = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    h = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = w * h
    return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter)


def _points_at(found, head) -> bool:
    """A refined box (the facial region) lies on a pasted head crop: its centre inside the
    crop and its area 30–100 % of the crop's."""
    x0, y0, x1, y1 = found
    area, head_area = (x1 - x0) * (y1 - y0), (head[2] - head[0]) * (head[3] - head[1])
    centre_inside = head[0] < (x0 + x1) / 2 < head[2] and head[1] < (y0 + y1) / 2 < head[3]
    return centre_inside and 0.3 * head_area <= area <= head_area


def _planted_pair(shared_data, face_width: int, at=(150, 90), scene="manCall", face_index=0):
    """A validation-subject face pair pasted into a held-out VIFB scene pair; (vis, ir, box)."""
    import cv2

    vis_path, th_path = vdata.rgbt_pairs(shared_data, "val")[face_index]
    assert scene in vdata.VIFB_VAL_SCENES
    vis = load_image(shared_data / "vifb" / "visible" / f"{scene}.jpg").copy()
    ir = load_image(shared_data / "vifb" / "infrared" / f"{scene}.jpg").copy()
    if ir.ndim == 2:
        ir = np.repeat(ir[:, :, None], 3, axis=2)
    face_h = int(round(face_width * 150 / 130))
    x0, y0 = at
    for scene_img, face_path in ((vis, vis_path), (ir, th_path)):
        face = load_image(face_path)
        face = cv2.resize(face, (face_width, face_h), interpolation=cv2.INTER_AREA)
        scene_img[y0 : y0 + face_h, x0 : x0 + face_width] = face
    return vis, ir, (x0, y0, x0 + face_width, y0 + face_h)


def test_nms_keeps_the_best_of_overlapping_boxes():
    """Of two heavily overlapping boxes only the higher score survives; a far box stays."""
    boxes = np.array([[0, 0, 10, 10], [1, 1, 11, 11], [50, 50, 60, 60]], float)
    keep = nms(boxes, np.array([0.6, 0.9, 0.7]), 0.3)
    assert keep.tolist() == [1, 2]


def test_default_min_face_follows_small_frames():
    """40 px on a 640×480 frame, 12 px on the 160×120 thermal camera's frames."""
    from firebot.detection.detector import resolved_min_face

    assert resolved_min_face((480, 640), DetectConfig()) == 40
    assert resolved_min_face((120, 160), DetectConfig()) == 12
    assert resolved_min_face((120, 160), DetectConfig(min_face=30)) == 30


@pytest.mark.shared_data
def test_small_thermal_faces_are_found(shared_data):
    """On held-out 160×120 thermal scenes (participants 5, 6) most boxed faces are detected."""
    labels = vdata.load_thermal_boxes(shared_data)
    det = Detector.load()
    found = total = 0
    stems = sorted(k for k in labels if vdata.thermal_participant(k) in ("5", "6"))[::20]
    for stem in stems:
        img = load_image(shared_data / "thermal_faces_boxes" / "images" / f"{stem}.jpeg")
        gt = vdata.yolo_to_pixel_boxes(labels[stem], img.shape[1], img.shape[0])
        dets = det.detect(thermal=img)
        for box in gt:
            total += 1
            found += any(_iou(d.box, box) >= 0.3 for d in dets)
    assert total >= 10 and found / total >= 0.5, (found, total)


def test_box_scale_shrinks_boxes_about_their_centres():
    """box_scale=0.8 returns the same detections with boxes 0.8× as wide and high."""
    from skimage import data

    det = Detector.load()
    a = det.detect(data.astronaut(), score_threshold=0.0, max_detections=5)
    b = det.detect(data.astronaut(), score_threshold=0.0, max_detections=5, box_scale=0.8)
    for da, db in zip(a, b, strict=True):
        assert da.score == db.score
        np.testing.assert_allclose(
            np.subtract(db.box[2:], db.box[:2]),
            0.8 * np.subtract(da.box[2:], da.box[:2]),
            rtol=1e-9,
        )


def test_thermal_alone_reports_the_thermal_training_box_convention():
    """A thermal image alone gets boxes 1/THERMAL_BOX_CONTEXT of the window (the skin-tight
    convention its training faces were widened from); visible keeps the window; an explicit
    box_scale wins; a non-positive one is refused."""
    from skimage import data

    from firebot.detection.boxes import THERMAL_BOX_CONTEXT

    det = Detector.load()
    grey = data.camera()
    options = {"score_threshold": 0.0, "max_detections": 5}
    visible = det.detect(visible=grey, **options)
    thermal = det.detect(thermal=grey, **options)
    assert [d.score for d in visible] == [d.score for d in thermal]
    for v, t in zip(visible, thermal, strict=True):
        np.testing.assert_allclose(
            np.subtract(t.box[2:], t.box[:2]),
            np.subtract(v.box[2:], v.box[:2]) / THERMAL_BOX_CONTEXT,
            rtol=1e-9,
        )
    same = det.detect(thermal=grey, box_scale=1.0, **options)
    assert [d.box for d in same] == [d.box for d in visible]
    with pytest.raises(ValueError, match="box_scale must be positive"):
        det.detect(visible=grey, box_scale=0.0)


def test_pyramid_spans_min_face_to_whole_frame():
    """Face widths grow by scale_step from min_face up to the largest window that fits."""
    widths = pyramid_face_widths((480, 640), DetectConfig(min_face=40, scale_step=1.2))
    assert widths[0] == 40 and widths[-1] <= 480 * 130 / 150 < widths[-1] * 1.2
    assert np.allclose(np.diff(np.log(widths)), np.log(1.2))


@pytest.mark.shared_data
@pytest.mark.parametrize("face_width", [48, 110])
def test_planted_fused_face_is_found_at_its_place(shared_data, face_width):
    """A validation face pasted into a held-out scene pair is found (IoU ≥ 0.5) and the top
    detection lies on it; fewer than 10 false alarms in the 614×450 scene (5–8 measured:
    bushes and the grass texture — precision is what the AP evaluation measures).

    The pasted faces_rgbt crop is the whole head (the classifier's window for these crops), so
    the raw windows are checked against it; the refined box is the facial region (LFW's
    convention), for this profile the face in front of the ear: it must point at the head.
    (It runs past the nose into the background by about a fifth of its width: faces_lfw has
    few profiles to learn that box from.)"""
    vis, ir, box = _planted_pair(shared_data, face_width)
    dets = detect(vis, ir, refine_boxes=False)
    assert dets, "no detection"
    assert max(_iou(d.box, box) for d in dets) >= 0.5
    top = max(dets, key=lambda d: d.score)
    assert _iou(top.box, box) >= 0.4  # the 20 px window grid shifts the smallest faces a little
    assert sum(_iou(d.box, box) < 0.1 for d in dets) < 10
    refined = max(detect(vis, ir), key=lambda d: d.score)
    x0, y0, x1, y1 = refined.box
    assert _points_at(refined.box, box)


@pytest.mark.shared_data
def test_either_image_alone_also_works(shared_data):
    """Visible alone and thermal alone both find the planted face: a raw window at IoU ≥ 0.5
    with the pasted head, and a refined box on it."""
    vis, ir, box = _planted_pair(shared_data, 90, at=(300, 120), scene="fight", face_index=3)
    for kwargs in ({"visible": vis}, {"thermal": ir}):
        dets = detect(**kwargs, refine_boxes=False)
        assert any(_iou(d.box, box) >= 0.5 for d in dets), kwargs.keys()
        assert any(_points_at(d.box, box) for d in detect(**kwargs)), kwargs.keys()


@pytest.mark.shared_data
def test_shipped_model_accuracy_on_validation_sample(shared_data):
    """On a validation sample (held-out subjects and scenes) the shipped cascade is ≥ 97%
    right clean and ≥ 95% (the issue's figure) with 30% salt-and-pepper noise."""
    windows, labels = vdata.load_face_windows(
        "val", shared_data, rgbt_limit=40, n_negatives=120, seed=3
    )
    det = Detector.load()
    for density, bound in ((0.0, 0.97), (0.3, 0.95)):
        x = vdata.salt_and_pepper(windows, density, 4) if density else windows
        acc = np.mean((det.classify_windows(x) >= det.threshold) == (labels == 1))
        assert acc >= bound, (density, acc)


def test_bad_inputs_are_clear_errors():
    """Too small, mismatched sizes, no image, wrong window shape: each names the problem."""
    det = Detector.load()
    with pytest.raises(ValueError, match="smaller than one detection window"):
        det.detect(np.zeros((10, 10), np.float32))
    with pytest.raises(ValueError, match="smaller than one detection window"):
        det.detect(np.zeros((30, 30), np.float32), min_face=40)
    with pytest.raises(ValueError, match="does not match visible image size"):
        det.detect(np.zeros((200, 200, 3), np.uint8), np.zeros((200, 210), np.uint8))
    with pytest.raises(ValueError, match="give a visible image"):
        det.detect()
    with pytest.raises(ValueError, match=r"windows must be \(N, 150, 130\)"):
        det.classify_windows(np.zeros((2, 130, 150), np.float32))
    with pytest.raises(TypeError, match="unknown detection option"):
        det.detect(np.zeros((200, 200), np.float32), min_fac=3)


def test_detection_box_is_in_input_coordinates():
    """Boxes lie inside the frame and are JSON-ready (x0 < x1, y0 < y1)."""
    from skimage import data

    det = Detector.load()
    dets = det.detect(data.astronaut(), score_threshold=0.0, max_detections=50)
    assert dets and all(isinstance(d, Detection) for d in dets)
    for d in dets:
        x0, y0, x1, y1 = d.box
        assert -1 <= x0 < x1 <= 513 and -1 <= y0 < y1 <= 513
        assert set(d.to_dict()) == {"box", "score"}


def test_paper_network_detector_runs_on_the_pyramid():
    """The paper's network also detects through the pyramid (big faces only, it is slow)."""
    from skimage import data

    det = Detector.load(PAPER_WEIGHTS, DetectConfig(min_face=150, score_threshold=0.0))
    dets = det.detect(data.astronaut())
    assert dets and all(0 <= d.score <= 1 for d in dets)


@pytest.mark.shared_data
def test_cli_detect_single_and_batch(shared_data, tmp_path):
    """`firebot detect` writes detections.json + overlay.png; folder mode one JSON per stem."""
    vis, ir, box = _planted_pair(shared_data, 100)
    vis_dir, th_dir = tmp_path / "vis", tmp_path / "th"
    for i, (v, t) in enumerate([(vis, ir), (vis[:, ::-1].copy(), ir[:, ::-1].copy())]):
        save_png(vis_dir / f"frame{i}.png", v)
        save_png(th_dir / f"frame{i}.png", t)
    out = tmp_path / "one"
    assert (
        main(
            [
                "detect",
                "--visible",
                str(vis_dir / "frame0.png"),
                "--thermal",
                str(th_dir / "frame0.png"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    result = json.loads((out / "detections.json").read_text())
    assert any(_points_at(d["box"], box) for d in result["detections"])
    raw = tmp_path / "raw"
    argv = ["detect", "--visible", str(vis_dir / "frame0.png"), "--out", str(raw), "--no-refine"]
    assert main([*argv, "--thermal", str(th_dir / "frame0.png")]) == 0
    raw_boxes = [d["box"] for d in json.loads((raw / "detections.json").read_text())["detections"]]
    assert any(_iou(b, box) >= 0.5 for b in raw_boxes)  # the window frames the pasted head
    assert load_image(out / "overlay.png").shape == vis.shape
    out_b = tmp_path / "batch"
    assert (
        main(
            [
                "detect",
                "--visible-dir",
                str(vis_dir),
                "--thermal-dir",
                str(th_dir),
                "--out",
                str(out_b),
            ]
        )
        == 0
    )
    assert sorted(p.name for p in out_b.glob("*.json")) == ["frame0.json", "frame1.json"]
    assert main(["detect", "--thermal-dir", str(th_dir), "--out", str(tmp_path / "t")]) == 0


def test_cli_detect_errors(tmp_path, capsys):
    """Mismatched pair sizes and missing inputs exit 2 with a one-line message."""
    save_png(tmp_path / "v.png", np.zeros((200, 200), np.uint8))
    save_png(tmp_path / "t.png", np.zeros((180, 200), np.uint8))
    code = main(
        [
            "detect",
            "--visible",
            str(tmp_path / "v.png"),
            "--thermal",
            str(tmp_path / "t.png"),
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert code == 2 and "does not match" in capsys.readouterr().err
    assert main(["detect", "--out", str(tmp_path / "o")]) == 2
    assert (
        main(["detect", "--visible", str(tmp_path / "missing.png"), "--out", str(tmp_path / "o")])
        == 2
    )


@pytest.mark.slow
@pytest.mark.shared_data
def test_train_smoke_resume_equals_uninterrupted(shared_data, tmp_path):
    """A tiny `detector train` writes weights + card; crashed in epoch 2 and resumed = 2 epochs
    straight (the cosine schedule depends on the planned epochs, so a crash is simulated)."""
    from safetensors.torch import load_file

    args = [
        "--seed",
        "1",
        "--data",
        str(shared_data),
        "--n-negatives",
        "40",
        "--lfw-limit",
        "8",
        "--web-limit",
        "4",
        "--hard-negatives",
        "10",
        "--mine-after-epoch",
        "1",
        "--windows-per-epoch",
        "64",
        "--mine-min-face",
        "120",
    ]
    small = {"rgbt_limit": 6, "scene_limit": 2}
    import firebot.detection.training.train as train_mod

    original = train_mod.TrainConfig
    # The CLI has no flags for these two smoke-test sizes: narrow the defaults for this test.
    monkey = pytest.MonkeyPatch()
    monkey.setattr(
        train_mod, "TrainConfig", lambda **kw: original(**{**small, "batch_size": 16, **kw})
    )
    try:
        a, b = tmp_path / "a", tmp_path / "b"
        assert main(["detector", "train", "--out", str(a), "--epochs", "2", *args]) == 0
        b.mkdir()
        for name in ("windows_train.npz", "windows_val.npz"):
            shutil.copy(a / name, b / name)
        # A crash in epoch 2 (after epoch 1's checkpoint), then the same command again.
        evaluate, calls = train_mod.evaluate_model, []

        def crash_in_epoch_2(*a, **kw):
            calls.append(1)
            if len(calls) == 2:
                raise KeyboardInterrupt("simulated crash")
            return evaluate(*a, **kw)

        monkey.setattr(train_mod, "evaluate_model", crash_in_epoch_2)
        with pytest.raises(KeyboardInterrupt):
            main(["detector", "train", "--out", str(b), "--epochs", "2", *args])
        assert json.loads((b / "checkpoint.json").read_text())["epoch"] == 1
        monkey.setattr(train_mod, "evaluate_model", evaluate)
        assert main(["detector", "train", "--out", str(b), "--epochs", "2", *args]) == 0
    finally:
        monkey.undo()
    wa, wb = load_file(a / "detector.safetensors"), load_file(b / "detector.safetensors")
    assert all(np.array_equal(wa[k].numpy(), wb[k].numpy()) for k in wa)
    card = json.loads((a / "detector.json").read_text())
    assert card["seed"] == 1 and card["arch"] == "deep"
    assert "clean" in card["metrics"]["val"] and card["data"]["hard_negatives"] >= 0
    Detector.load(a / "detector.safetensors")  # the trained file loads as a detector
