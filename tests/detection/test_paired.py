"""The paired pipeline: weighted box fusion, spanning-box suppression, real detections, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from firebot.detection.paired import (
    PairedConfig,
    PairedDetector,
    map_boxes,
    spanning_boxes,
    weighted_box_fusion,
)


def _slow_wbf(boxes, scores, weights, iou, box_weights):
    """Reference: the same greedy clustering written box by box."""
    from firebot.detection.boxes import box_iou

    items = [
        (float(s), src, np.asarray(b, float))
        for src, (bs, ss) in enumerate(zip(boxes, scores, strict=True))
        for b, s in zip(bs, ss, strict=True)
    ]
    order = sorted(range(len(items)), key=lambda k: -items[k][0])
    used = [False] * len(items)
    out_boxes, out_scores = [], []
    for k in order:
        if used[k]:
            continue
        members = [
            j
            for j in range(len(items))
            if not used[j]
            and (j == k or box_iou(items[k][2][None], items[j][2][None])[0, 0] >= iou)
        ]
        for j in members:
            used[j] = True
        w = np.array([box_weights[items[j][1]] * max(items[j][0], 1e-6) + 1e-12 for j in members])
        out_boxes.append(sum(wj * items[j][2] for wj, j in zip(w, members, strict=True)) / w.sum())
        best = [
            max([items[j][0] for j in members if items[j][1] == s], default=0.0) for s in (0, 1)
        ]
        out_scores.append(float(np.dot(best, weights) / np.sum(weights)))
    return np.array(out_boxes).reshape(-1, 4), np.array(out_scores)


def test_wbf_known_answer():
    """Two cameras agreeing on a face give one box (score-weighted mean) scored by both;
    a face one camera alone sees keeps that camera's weight of its score."""
    visible = (np.array([[0.0, 0, 10, 10], [50, 50, 60, 60]]), np.array([0.9, 0.8]))
    thermal = (np.array([[1.0, 1, 11, 11]]), np.array([0.6]))
    boxes, scores, support = weighted_box_fusion(
        [visible[0], thermal[0]], [visible[1], thermal[1]], [0.5, 0.5], iou=0.3
    )
    assert len(boxes) == 2
    np.testing.assert_allclose(
        boxes[0], (0.9 * np.r_[0, 0, 10, 10] + 0.6 * np.r_[1, 1, 11, 11]) / 1.5
    )
    np.testing.assert_allclose(scores, [0.75, 0.4])
    np.testing.assert_allclose(support, [[0.9, 0.6], [0.8, 0.0]])
    # Box weights 0 / 1: an agreeing cluster takes the thermal box, a lone visible box stays.
    boxes, _, _ = weighted_box_fusion(
        [visible[0], thermal[0]], [visible[1], thermal[1]], [0.5, 0.5], 0.3, [0.0, 1.0]
    )
    np.testing.assert_allclose(boxes, [[1, 1, 11, 11], [50, 50, 60, 60]], atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_wbf_equals_slow_reference(seed):
    """The vectorised fusion equals a box-by-box reference on random detections."""
    rng = np.random.default_rng(seed)

    def random_boxes(n):
        xy = rng.uniform(0, 200, (n, 2))
        wh = rng.uniform(20, 60, (n, 2))
        return np.concatenate([xy, xy + wh], axis=1), rng.uniform(0.05, 1, n)

    (bv, sv), (bt, st) = random_boxes(15), random_boxes(12)
    fast_b, fast_s, _ = weighted_box_fusion([bv, bt], [sv, st], [0.6, 0.4], 0.3, [0.2, 0.8])
    slow_b, slow_s = _slow_wbf([bv, bt], [sv, st], [0.6, 0.4], 0.3, [0.2, 0.8])
    np.testing.assert_allclose(fast_b, slow_b, atol=1e-9)
    np.testing.assert_allclose(fast_s, slow_s, atol=1e-12)


def test_wbf_bad_input():
    """Mismatched lists, box/score counts and negative weights are refused."""
    box = np.array([[0.0, 0, 1, 1]])
    with pytest.raises(ValueError, match="one weight per source"):
        weighted_box_fusion([box], [np.ones(1)], [1.0, 1.0])
    with pytest.raises(ValueError, match="1 boxes but 2 scores"):
        weighted_box_fusion([box], [np.ones(2)], [1.0])
    with pytest.raises(ValueError, match=">= 0"):
        weighted_box_fusion([box], [np.ones(1)], [-1.0])
    empty = weighted_box_fusion([np.zeros((0, 4))] * 2, [np.zeros(0)] * 2, [1, 1])
    assert empty[0].shape == (0, 4) and empty[1].shape == (0,)


def test_spanning_box_dropped_only_with_two_confident_inside():
    """A box around two confident faces is flagged; one face inside, or two unconfident
    ones, is not."""
    faces = np.array([[10.0, 10, 40, 40], [60, 10, 90, 40]])
    span = np.array([[5.0, 5, 95, 45]])
    boxes = np.concatenate([faces, span])
    assert spanning_boxes(boxes, np.array([0.9, 0.9, 0.95]), 0.5).tolist() == [
        False,
        False,
        True,
    ]
    assert not spanning_boxes(boxes, np.array([0.9, 0.3, 0.95]), 0.5).any()
    assert not spanning_boxes(boxes[[0, 2]], np.array([0.9, 0.95]), 0.5).any()


def test_map_boxes_and_config_errors():
    """A box map rescales about the shifted centre; bad settings name the field."""
    np.testing.assert_allclose(
        map_boxes(np.array([[0.0, 0, 10, 20]]), (2.0, 0.5, 0.0, 0.1)), [[-5, 7, 15, 17]]
    )
    with pytest.raises(ValueError, match="visible_weight"):
        PairedConfig(visible_weight=-1)
    with pytest.raises(ValueError, match="wbf_iou"):
        PairedConfig(wbf_iou=0)
    with pytest.raises(ValueError, match="thermal_box_map"):
        PairedConfig(thermal_box_map=(0.0, 1.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def paired():
    return PairedDetector.load()


@pytest.fixture(scope="module")
def clutter_scenes(shared_data):
    from firebot.detection.evaluation.clutter import ClutterConfig, load_clutter_sets

    config = ClutterConfig(n_scenes=6, noise_levels=(0.0,))
    return load_clutter_sets(shared_data, config, seed=0)[0.0]


@pytest.mark.shared_data
def test_paired_finds_pasted_faces_deterministically(paired, clutter_scenes):
    """On real cluttered pairs the paired pipeline finds most pasted faces at IoU >= 0.5,
    and the same pair gives the same detections."""
    from firebot.detection.boxes import box_iou

    found = total = 0
    for scene in clutter_scenes:
        dets = paired.detect(scene.visible, scene.thermal, min_face=24)
        boxes = np.array([d.box for d in dets]).reshape(-1, 4)
        if len(boxes):
            found += int((box_iou(scene.boxes, boxes).max(axis=1) >= 0.5).sum())
        total += len(scene.boxes)
    assert found >= 0.8 * total
    scene = clutter_scenes[0]
    assert paired.detect(scene.visible, scene.thermal) == paired.detect(
        scene.visible, scene.thermal
    )


@pytest.mark.shared_data
def test_paired_bad_input_and_single_camera(paired, clutter_scenes):
    """Pairs of different shapes are refused; one image alone is the plain detector (less
    boxes spanning two confident ones)."""
    scene = clutter_scenes[0]
    with pytest.raises(ValueError, match="does not match visible image size"):
        paired.detect(scene.visible, scene.thermal[:-10])
    with pytest.raises(TypeError, match="unknown paired option"):
        paired.detect(scene.visible, scene.thermal, bogus=1)
    alone = paired.detect(visible=scene.visible)
    cfg = paired.config
    plain = paired.detector.detect(
        visible=scene.visible,
        refine_passes=cfg.visible_alone_refine_passes,
        score_threshold=cfg.visible_alone_threshold,
    )
    # the plain detector's, less spanning boxes and boxes no Haar cascade seconds (verify.py)
    assert alone and set(alone) <= set(plain)
    thermal_alone = paired.detect(thermal=scene.thermal)
    assert thermal_alone  # the thermal camera keeps its own model and threshold


def test_the_visible_alone_operating_point_is_for_the_shipped_model_only():
    """A visible image alone runs the window detector at ``visible_alone_*``; other weights
    keep their own threshold, and a bad pass count is refused."""
    from skimage import data as skdata

    from firebot.detection.detector import DEFAULT_WEIGHTS

    shipped = PairedDetector.load()
    image = skdata.astronaut()
    got = shipped.detect(visible=image)
    want = shipped.detector.detect(visible=image, refine_passes=4, score_threshold=0.71)
    assert got and set(got) <= set(want)
    assert all(d.score >= 0.71 for d in got)
    other = PairedDetector.load(DEFAULT_WEIGHTS)  # any path: not known to be the shipped one
    assert other.config.visible_alone_threshold is None
    with pytest.raises(ValueError, match="visible_alone_refine_passes must be >= 1"):
        PairedConfig(visible_alone_refine_passes=0)


@pytest.mark.shared_data
def test_cli_pipelines(shared_data, clutter_scenes, tmp_path):
    """`firebot detect` runs the paired pipeline by default with both images, `--pipeline
    paper` gives the fuse-then-detect detections, and a pipeline missing its image fails."""
    from firebot.cli import main
    from firebot.detection.detector import Detector, prepare_frame
    from firebot.imageio import save_png, to_uint8

    scene = clutter_scenes[1]
    vis, th = tmp_path / "v.png", tmp_path / "t.png"
    save_png(vis, to_uint8(scene.visible))
    save_png(th, to_uint8(scene.thermal))
    args = ["detect", "--visible", str(vis), "--thermal", str(th)]
    assert main([*args, "--out", str(tmp_path / "paired")]) == 0
    assert main([*args, "--pipeline", "paper", "--out", str(tmp_path / "paper")]) == 0
    from firebot.imageio import load_image

    assert main([*args, "--pipeline", "windows", "--out", str(tmp_path / "windows")]) == 0
    shipped = PairedDetector.load()
    for name, method in (("paired", "single-shot"), ("windows", "windows")):
        found = json.loads((tmp_path / name / "detections.json").read_text())["detections"]
        expected = shipped.detect(load_image(vis), load_image(th), method=method)
        assert [d["box"] for d in found] == [e.to_dict()["box"] for e in expected]
    paper = json.loads((tmp_path / "paper" / "detections.json").read_text())["detections"]
    fused = prepare_frame(load_image(vis), load_image(th))
    assert [d["box"] for d in paper] == [
        d.to_dict()["box"] for d in Detector.load().detect_frame(fused)
    ]
    assert (
        main(
            ["detect", "--visible", str(vis), "--pipeline", "thermal", "--out", str(tmp_path / "x")]
        )
        == 2
    )


def test_lone_camera_still_reports_a_sure_face():
    """A face only one camera sees scores lone_weight × its score (reported when sure); both
    cameras agreeing score at least that; weak agreement never lowers a score."""
    paired = PairedDetector.__new__(PairedDetector)
    paired.config = PairedConfig()
    face = np.array([[100.0, 100, 140, 146]])
    none = (np.zeros((0, 4)), np.zeros(0))
    _, alone = paired.fuse((face, np.array([0.95])), none)
    np.testing.assert_allclose(alone, [0.7 * 0.95])
    assert alone[0] >= paired.config.score_threshold
    _, weak = paired.fuse((face, np.array([0.95])), (face, np.array([0.1])))
    np.testing.assert_allclose(weak, alone)
    _, both = paired.fuse((face, np.array([0.95])), (face, np.array([0.9])))
    np.testing.assert_allclose(both, [(0.95 + 0.9) / 2])
    _, unsure = paired.fuse((face, np.array([0.8])), none)
    assert unsure[0] < paired.config.score_threshold


def test_operating_points_known_answer():
    """Best-F1 and precision-floor thresholds read off a hand-made ranking."""
    from firebot.detection.evaluation.metrics import operating_points

    gt = [np.array([[0.0, 0, 10, 10], [20, 0, 30, 10], [40, 0, 50, 10]])]
    boxes = np.array([[0.0, 0, 10, 10], [20, 0, 30, 10], [60, 0, 70, 10], [40, 0, 50, 10]])
    scores = np.array([0.9, 0.8, 0.7, 0.6])  # TP, TP, FP, TP
    points = operating_points([(boxes, scores)], gt, min_precision=0.9)
    assert points["precision_floor"] == {
        "threshold": 0.8,
        "precision": 1.0,
        "recall": 2 / 3,
        "f1": 0.8,
    }
    assert points["best_f1"]["threshold"] == 0.6  # P 0.75, R 1: F1 0.857 > 0.8


@pytest.fixture(scope="module")
def clutter_20(shared_data):
    """The first benchmark-distribution draw of 20 frames (seed 0), clean and at 30 %."""
    from firebot.detection.evaluation.clutter import ClutterConfig, load_clutter_sets

    return load_clutter_sets(shared_data, ClutterConfig(n_scenes=20, noise_levels=(0.0, 0.3)))


def _clutter_predictions(paired, scenes):
    """Per pipeline, each frame's (boxes, scores) down to the sweep threshold."""
    import dataclasses

    from firebot.detection.boxes import THERMAL_BOX_CONTEXT
    from firebot.detection.evaluation.clutter import CLUTTER_MIN_FACE

    cfg = dataclasses.replace(paired.config, min_face=CLUTTER_MIN_FACE)
    common = {"score_threshold": cfg.sweep_threshold, "min_face": CLUTTER_MIN_FACE}

    def arrays(found):
        return np.array([d.box for d in found]).reshape(-1, 4), np.array([d.score for d in found])

    out = {k: [] for k in ("paired", "visible", "thermal", "visible_mapped", "thermal_mapped")}
    for scene in scenes:
        cameras = paired.camera_boxes(scene.visible, scene.thermal, cfg)
        out["paired"].append(paired.fuse(*cameras, cfg))
        out["visible_mapped"].append((map_boxes(cameras[0][0], cfg.visible_box_map), cameras[0][1]))
        out["thermal_mapped"].append((map_boxes(cameras[1][0], cfg.thermal_box_map), cameras[1][1]))
        out["visible"].append(arrays(paired.detector.detect(visible=scene.visible, **common)))
        boxes, scores = arrays(paired.detector.detect_frame(scene.thermal, box_scale=1.0, **common))
        out["thermal"].append(
            (map_boxes(boxes, (1 / THERMAL_BOX_CONTEXT,) * 2 + (0.0, 0.0)), scores)
        )
    return out


@pytest.mark.shared_data
@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_paired_beats_the_better_camera_on_clutter(paired, clutter_20, noise):
    """On cluttered 640×480 pairs, the windows method's AP@0.5 >= the best single camera +
    0.01, clean and at 30 % salt-and-pepper; the single cameras include each camera's windows
    with the paired pipeline's own box map."""
    from firebot.detection.evaluation.metrics import evaluate_detections

    scenes = clutter_20[noise]
    gts = [s.boxes for s in scenes]
    predictions = _clutter_predictions(paired, scenes)
    ap = {k: evaluate_detections(p, gts, 0.5).ap for k, p in predictions.items()}
    best_single = max(v for k, v in ap.items() if k != "paired")
    assert ap["paired"] >= best_single + 0.01, ap


@pytest.mark.shared_data
def test_default_operating_point_on_clutter(paired, clutter_20):
    """Acceptance (issue 11): at the shipped default threshold the paired pipeline has
    precision >= 0.9 at recall >= 0.85 on clean cluttered pairs (what `detect` reports)."""
    from firebot.detection.evaluation.clutter import CLUTTER_MIN_FACE
    from firebot.detection.evaluation.metrics import evaluate_detections

    predictions = []
    for scene in clutter_20[0.0]:
        found = paired.detect(scene.visible, scene.thermal, min_face=CLUTTER_MIN_FACE)
        assert all(d.score >= paired.threshold for d in found)
        predictions.append(
            (np.array([d.box for d in found]).reshape(-1, 4), np.array([d.score for d in found]))
        )
    metrics = evaluate_detections(predictions, [s.boxes for s in clutter_20[0.0]], 0.5)
    assert metrics.precision >= 0.9 and metrics.recall >= 0.85, metrics.row()


@pytest.mark.shared_data
def test_one_blind_camera_still_finds_faces(paired, clutter_20):
    """With the visible half blank (dense smoke) the pair still reports faces the thermal
    camera sees, and with the thermal half blank those the visible camera sees: a second
    camera never makes the robot blind."""
    from firebot.detection.boxes import box_iou
    from firebot.detection.evaluation.clutter import CLUTTER_MIN_FACE

    scenes = clutter_20[0.0][:10]
    n_faces = sum(len(s.boxes) for s in scenes)
    for blind in ("visible", "thermal"):
        found = 0
        for scene in scenes:
            images = {"visible": scene.visible, "thermal": scene.thermal}
            images[blind] = np.full_like(scene.visible, 0.5)
            dets = paired.detect(images["visible"], images["thermal"], min_face=CLUTTER_MIN_FACE)
            boxes = np.array([d.box for d in dets]).reshape(-1, 4)
            if len(boxes):
                found += int((box_iou(scene.boxes, boxes).max(axis=1) >= 0.3).sum())
        assert found >= 0.4 * n_faces, (blind, found, n_faces)


def _pair_and_single_cameras_ap(paired, scenes):
    from firebot.detection.evaluation.clutter import CLUTTER_MIN_FACE
    from firebot.detection.evaluation.metrics import evaluate_detections

    gts = [s.boxes for s in scenes]
    predictions = _clutter_predictions(paired, scenes)
    # each camera's own model, searched from the same 24 px as the pair
    alone = {"single_threshold": 0.05, "min_face": CLUTTER_MIN_FACE}
    if paired.thermal_detector is not None:
        predictions["thermal_alone_model"] = [
            _arrays(paired.detect(thermal=s.thermal, **alone)) for s in scenes
        ]
    if paired.visible_detector is not None:
        predictions["visible_alone_model"] = [
            _arrays(paired.detect(visible=s.visible, **alone)) for s in scenes
        ]
    sweep = {"min_face": CLUTTER_MIN_FACE, "single_shot_threshold": 0.05, "score_threshold": 0.05}
    default = [_arrays(paired.detect(s.visible, s.thermal, **sweep)) for s in scenes]
    ap = {k: evaluate_detections(p, gts, 0.5).ap for k, p in predictions.items() if k != "paired"}
    return evaluate_detections(default, gts, 0.5).ap, ap


@pytest.mark.shared_data
def test_the_default_pair_detection_is_never_below_the_better_camera(paired, clutter_20):
    """Two cameras never see less than one: on clean and noisy clutter the pair's AP@0.5 is at
    least the best single camera's (window detector or single-shot thermal model)."""
    for noise in (0.0, 0.3):
        pair, single = _pair_and_single_cameras_ap(paired, clutter_20[noise])
        assert pair >= max(single.values()), (noise, pair, single)


@pytest.mark.shared_data
@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_the_default_pair_detection_beats_the_better_camera_on_clutter(paired, clutter_20, noise):
    """Acceptance (issue 11): what ``detect`` runs on a pair (the single-shot pair model when
    it ships) reaches AP@0.5 >= the best single camera + 0.01, clean and at 30 %; the single
    cameras are the window detector's (as shipped and with the paired box map) and each
    camera's own shipped model (the single-shot thermal model; the visible one when it ships),
    searched from the same 24 px. Full benchmark: +0.016 clean, +0.051 at 30 %."""
    pair, single = _pair_and_single_cameras_ap(paired, clutter_20[noise])
    assert pair >= max(single.values()) + 0.01, (pair, single)


def _arrays(found):
    return np.array([d.box for d in found]).reshape(-1, 4), np.array([d.score for d in found])
