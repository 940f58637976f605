"""Detection metrics (known answers), evaluation datasets, cascade baselines, evaluate CLI."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from firebot.detection.boxes import box_iou
from firebot.detection.evaluation.metrics import (
    average_precision,
    evaluate_detections,
    match_detections,
    precision_recall_curve,
)

# ----------------------------------------------------------------------------- metrics


def test_box_iou_known_values():
    """IoU is 1 for equal boxes, 0 for disjoint ones, 1/3 for two halves-overlapping squares."""
    a = np.array([[0, 0, 10, 10]])
    b = np.array([[0, 0, 10, 10], [20, 20, 30, 30], [5, 0, 15, 10]])
    np.testing.assert_allclose(box_iou(a, b), [[1.0, 0.0, 1 / 3]])


def test_match_is_greedy_by_score_and_uses_each_face_once():
    """The best-scoring of two detections of one face is the hit; the other is a false positive."""
    gt = np.array([[0, 0, 10, 10]])
    boxes = np.array([[1, 1, 11, 11], [0, 0, 10, 10]])
    np.testing.assert_array_equal(match_detections(boxes, [0.6, 0.9], gt), [False, True])
    np.testing.assert_array_equal(match_detections(boxes, [0.9, 0.6], gt), [True, False])


def test_match_respects_iou_threshold():
    """A detection overlapping by IoU just under 0.5 is a miss, just over is a hit."""
    gt = np.array([[0, 0, 10, 10]])
    under = np.array([[0, 0, 10, 20.5]])  # IoU = 100 / 205 < 0.5
    over = np.array([[0, 0, 10, 19.5]])  # IoU = 100 / 195 > 0.5
    assert not match_detections(under, [1.0], gt)[0]
    assert match_detections(over, [1.0], gt)[0]


def test_average_precision_hand_computed_example():
    """Hit, miss, hit on 2 faces: precision 1, 1/2, 2/3 at recall 1/2, 1/2, 1 gives AP 5/6."""
    gt = [np.array([[0, 0, 10, 10], [20, 0, 30, 10]])]
    boxes = np.array([[0, 0, 10, 10], [50, 50, 60, 60], [20, 0, 30, 10]])
    result = evaluate_detections([(boxes, np.array([0.9, 0.8, 0.7]))], gt)
    np.testing.assert_allclose(result.precision_curve, [1.0, 0.5, 2 / 3])
    np.testing.assert_allclose(result.recall_curve, [0.5, 0.5, 1.0])
    assert result.ap == pytest.approx(0.5 * 1.0 + 0.5 * 2 / 3)
    assert (result.precision, result.recall) == (pytest.approx(2 / 3), 1.0)


def test_ap_pools_images_and_counts_missed_faces():
    """AP pools detections of all images; a face never detected caps recall and AP at 1/2."""
    gts = [np.array([[0, 0, 10, 10]]), np.array([[0, 0, 10, 10]])]
    preds = [(np.array([[0, 0, 10, 10]]), np.array([0.5])), (np.zeros((0, 4)), np.zeros(0))]
    result = evaluate_detections(preds, gts)
    assert result.ap == pytest.approx(0.5)
    assert result.recall == 0.5 and result.n_ground_truth == 2


def test_tied_scores_form_one_threshold():
    """With one constant score AP is precision × recall, whatever the order of the ties."""
    gt = np.array([[0, 0, 10, 10], [20, 0, 30, 10], [40, 0, 50, 10]])
    hits = np.array([[0, 0, 10, 10], [20, 0, 30, 10]])
    miss = np.array([[100, 100, 110, 110]])
    for boxes in (np.vstack([hits, miss]), np.vstack([miss, hits])):
        result = evaluate_detections([(boxes, np.ones(3))], [gt])
        assert result.ap == pytest.approx((2 / 3) * (2 / 3))


def test_operating_threshold_limits_precision_and_recall_not_ap():
    """Low-scoring detections extend the PR curve but not the reported precision and recall."""
    gt = [np.array([[0, 0, 10, 10], [20, 0, 30, 10]])]
    boxes = np.array([[0, 0, 10, 10], [20, 0, 30, 10]])
    result = evaluate_detections([(boxes, np.array([0.9, 0.2]))], gt, operating_threshold=0.5)
    assert result.ap == pytest.approx(1.0)
    assert (result.recall, result.precision, result.n_detections) == (0.5, 1.0, 1)


def test_precision_recall_curve_empty_and_average_precision_checks():
    """No detections → empty curve and AP 0; recall out of order is rejected."""
    p, r, t = precision_recall_curve(np.zeros(0), np.zeros(0, bool), 3)
    assert len(p) == len(r) == len(t) == 0
    assert average_precision(p, r) == 0.0
    with pytest.raises(ValueError, match="non-decreasing"):
        average_precision(np.array([1.0, 1.0]), np.array([0.5, 0.2]))


@pytest.mark.parametrize(
    ("boxes", "message"),
    [
        (np.zeros((2, 3)), "shape"),
        (np.array([[10, 0, 0, 10]]), "x1 >= x0"),
        (np.array([[0, 0, np.nan, 10]]), "NaN"),
    ],
)
def test_bad_boxes_are_named(boxes, message):
    """Malformed boxes raise a ValueError that says what is wrong."""
    with pytest.raises(ValueError, match=message):
        evaluate_detections([(boxes, np.ones(len(boxes)))], [np.array([[0, 0, 1, 1]])])


def test_mismatched_inputs_and_no_ground_truth_are_errors():
    """Different image counts, box/score counts, or a dataset without faces are clear errors."""
    one = (np.array([[0, 0, 1, 1]]), np.ones(1))
    with pytest.raises(ValueError, match="images of predictions"):
        evaluate_detections([one, one], [np.zeros((0, 4))])
    with pytest.raises(ValueError, match="scores"):
        match_detections(np.array([[0, 0, 1, 1]]), np.ones(2), np.array([[0, 0, 1, 1]]))
    with pytest.raises(ValueError, match="no ground-truth"):
        evaluate_detections([one], [np.zeros((0, 4))])


# ----------------------------------------------------------------------------- datasets


def _write_thermal_tree(root, labels: dict[str, str]):
    from PIL import Image

    images = root / "thermal_faces_boxes" / "images"
    boxes = root / "thermal_faces_boxes" / "boxes_yolo"
    images.mkdir(parents=True)
    boxes.mkdir(parents=True)
    for stem, text in labels.items():
        Image.fromarray(np.full((120, 160, 3), 90, np.uint8)).save(images / f"{stem}.jpeg")
        (boxes / f"{stem}.txt").write_text(text)


def test_thermal_loader_recovers_run_together_yolo_records(tmp_path):
    """Class glued to cx and two boxes on one line are split into boxes, not dropped."""
    from firebot.detection.evaluation.datasets import load_thermal_scenes

    _write_thermal_tree(
        tmp_path,
        {
            "5_1": "00.500000 0.500000 0.250000 0.500000\n",
            "5_2": "0 0.250000 0.250000 0.125000 0.250000 0 0.750000 0.750000 0.125000 0.250000\n",
            "4_1": "0 0.5 0.5 0.1 0.1\n",  # a training participant: not loaded
        },
    )
    scenes = load_thermal_scenes(tmp_path, upscale=2)
    assert [s.name for s in scenes] == ["5_1", "5_2"]
    assert scenes[0].thermal.shape == (240, 320)
    np.testing.assert_allclose(scenes[0].boxes, [[120, 60, 200, 180]], atol=1e-6)
    np.testing.assert_allclose(
        scenes[1].boxes, [[60, 30, 100, 90], [220, 150, 260, 210]], atol=1e-6
    )


def test_thermal_loader_rejects_unparseable_labels(tmp_path):
    """A label file with text that is no box is an error naming the file."""
    from firebot.detection.evaluation.datasets import load_thermal_scenes

    _write_thermal_tree(tmp_path, {"6_1": "0 0.5 0.5 0.1\n"})
    with pytest.raises(ValueError, match="6_1.txt"):
        load_thermal_scenes(tmp_path)


@pytest.mark.shared_data
def test_real_heldout_thermal_labels_parse_completely(shared_data):
    """group1_16's run-together lines give its 6 faces; group1_7's 0-px box is set aside."""
    from firebot.detection.evaluation.datasets import load_thermal_scenes, thermal_scene_names

    names = thermal_scene_names(shared_data)
    assert len(names) == 535 and not any(n.split("_")[0] in "1234" for n in names)
    loaded = load_thermal_scenes(shared_data, names=["group1_16", "group1_7"])
    scenes = {s.name: s for s in loaded}
    assert len(scenes["group1_16"].boxes) == 6
    assert len(scenes["group1_7"].boxes) == 6
    assert len(scenes["group1_7"].meta["degenerate_boxes"]) == 1


@pytest.mark.shared_data
def test_dlib_scenes_have_18_faces(shared_data):
    """Dataset (a) is the 4 boxed photos with 18 faces, boxes inside each image."""
    from firebot.detection.evaluation.datasets import load_dlib_scenes

    scenes = load_dlib_scenes(shared_data)
    assert len(scenes) == 4 and sum(len(s.boxes) for s in scenes) == 18
    for scene in scenes:
        rows, cols = scene.shape
        assert scene.boxes[:, 2].max() <= cols and scene.boxes[:, 3].max() <= rows


# ----------------------------------------------------------------------------- baselines


@pytest.fixture(scope="module")
def dlib_scenes(shared_data):
    from firebot.detection.evaluation.datasets import load_dlib_scenes

    return load_dlib_scenes(shared_data)


@pytest.mark.shared_data
def test_haar_cascade_finds_most_dlib_faces(dlib_scenes):
    """OpenCV's Haar cascade, run through the evaluation, scores AP > 0.5 on dataset (a)."""
    from firebot.detection.evaluation.methods import evaluate_method, haar_method

    result = evaluate_method(haar_method(), dlib_scenes, "a")
    assert result.metrics.ap > 0.5 and result.metrics.recall > 0.5


@pytest.mark.shared_data
def test_lbp_grouping_reproduces_scikit_image(dlib_scenes):
    """Our neighbour-count grouping returns scikit-image's own boxes at 4 neighbours."""
    from skimage.data import lbp_frontal_face_cascade_filename
    from skimage.feature import Cascade

    from firebot.detection.evaluation.cascades import LBPCascadeDetector

    grey = dlib_scenes[0].visible
    boxes, counts = LBPCascadeDetector()(grey)
    reference = Cascade(lbp_frontal_face_cascade_filename()).detect_multi_scale(
        np.round(grey * 255).astype(np.float32) / 255, 1.2, 1, (24, 24), grey.shape
    )
    expected = sorted(
        (d["c"], d["r"], d["c"] + d["width"], d["r"] + d["height"]) for d in reference
    )
    assert sorted(map(tuple, boxes.astype(int).tolist())) == expected
    assert counts.min() >= 4


def test_cascade_input_checks():
    """Cascades take a grey image; colour or out-of-range floats are named errors."""
    from firebot.detection.evaluation.cascades import grey_uint8

    with pytest.raises(ValueError, match="grey"):
        grey_uint8(np.zeros((4, 4, 3), np.float32))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        grey_uint8(np.full((4, 4), 2.0))


# ----------------------------------------------------------------------------- CLI


def _run_cli(argv: list[str]) -> int:
    """Parse and run ``firebot detector <argv>`` with only this module's commands."""
    import argparse

    from firebot.detection.evaluation.cli import register_detector_commands

    parser = argparse.ArgumentParser(prog="firebot detector")
    register_detector_commands(parser.add_subparsers(required=True))
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.mark.slow
@pytest.mark.shared_data
def test_evaluate_cli_writes_table_curves_and_report(shared_data, tmp_path):
    """``firebot detector evaluate`` (Haar only, tiny sets) writes its five files and resumes."""
    argv = [
        "evaluate",
        "--out",
        str(tmp_path),
        "--methods",
        "haar_cascade",
        "--n-composites",
        "2",
        "--thermal-every",
        "200",
        "--data",
        str(shared_data),
        "--no-progress",
    ]
    assert _run_cli(argv) == 0
    for name in (
        "evaluation.csv",
        "evaluation.json",
        "pr_curves.png",
        "report.html",
        "config.json",
    ):
        assert (tmp_path / name).stat().st_size > 0
    with open(tmp_path / "evaluation.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["dataset"] for r in rows] == [
        "a_dlib",
        "b_thermal",
        "c_composite",
        "c_composite_sp30",
        "c_composite_sp30_median",
    ]
    assert all(0 <= float(r["ap"]) <= 1 for r in rows)
    first = json.loads((tmp_path / "evaluation.json").read_text())["rows"]
    assert _run_cli(argv) == 0  # second run reads the cache and gives the same numbers
    assert json.loads((tmp_path / "evaluation.json").read_text())["rows"] == first


def test_evaluate_cli_rejects_unknown_method(tmp_path):
    """An unknown --methods entry is a ValueError listing the choices (the CLI's exit 2)."""
    with pytest.raises(ValueError, match="unknown method 'yolo'; choose from cnn"):
        _run_cli(["evaluate", "--out", str(tmp_path), "--methods", "yolo"])


# ----------------------------------------------------------------------------- CNN adapter


def test_cnn_method_checks_its_sweep_threshold():
    """The PR sweep must start at or below the model's decision threshold."""
    from firebot.detection.cnn import build_model
    from firebot.detection.detector import Detector
    from firebot.detection.evaluation.methods import CNNMethod

    detector = Detector(build_model("paper"))
    assert CNNMethod(detector, 0.05).operating_threshold == detector.threshold
    with pytest.raises(ValueError, match="sweep_threshold"):
        CNNMethod(detector, detector.threshold + 0.1)


@pytest.mark.shared_data
def test_cnn_method_passes_both_images_and_keeps_detect_boxes(shared_data):
    """The CNN method returns exactly ``Detector.detect`` on the fused pair at the sweep threshold."""
    from firebot.detection.detector import DEFAULT_WEIGHTS
    from firebot.detection.evaluation.composites import (
        CompositeConfig,
        load_face_pairs,
        load_scene_pairs,
        make_composite_scenes,
    )
    from firebot.detection.evaluation.methods import load_cnn_method

    if not DEFAULT_WEIGHTS.is_file():
        pytest.skip(f"no shipped detector weights at {DEFAULT_WEIGHTS} yet")
    method = load_cnn_method(sweep_threshold=0.05)
    faces = load_face_pairs(shared_data, limit=4)
    backgrounds = load_scene_pairs(["vifb/snow"], shared_data)
    (scene,) = make_composite_scenes(faces, backgrounds, CompositeConfig(n_scenes=1), seed=2)
    boxes, scores = method(scene)
    expected = method.detector.detect(scene.visible, scene.thermal, score_threshold=0.05)
    np.testing.assert_allclose(boxes, np.array([d.box for d in expected]).reshape(-1, 4))
    np.testing.assert_allclose(scores, [d.score for d in expected])
    assert np.all(scores >= 0.05)


@pytest.mark.shared_data
def test_prediction_cache_resumes_and_reuses_subsets(dlib_scenes, tmp_path):
    """Cached scenes are not recomputed; a new scene is; results equal a fresh run."""
    from firebot.detection.evaluation.cli import PredictionCache
    from firebot.detection.evaluation.methods import haar_method, run_method

    calls = []
    haar = haar_method()

    class Counting:
        name, operating_threshold, detector = haar.name, haar.operating_threshold, haar.detector

        def __call__(self, scene):
            calls.append(scene.name)
            return haar(scene)

    first, _ = PredictionCache(tmp_path, "a", Counting()).run(dlib_scenes[:2])
    both, _ = PredictionCache(tmp_path, "a", Counting()).run(dlib_scenes[:3])
    assert calls == [s.name for s in dlib_scenes[:3]]
    fresh, _ = run_method(haar, dlib_scenes[:3])
    for (b1, s1), (b2, s2) in zip(both, fresh, strict=True):
        np.testing.assert_array_equal(b1, b2)
        np.testing.assert_array_equal(s1, s2)
    np.testing.assert_array_equal(first[0][0], fresh[0][0])


def test_cli_help_texts_render():
    """``firebot detector --help`` and each sub-command's help format without error."""
    import argparse

    from firebot.detection.evaluation.cli import register_detector_commands

    parser = argparse.ArgumentParser(prog="firebot detector")
    sub = parser.add_subparsers()
    register_detector_commands(sub)
    assert "noise" in parser.format_help() and "evaluate" in parser.format_help()
    for name in ("evaluate", "noise"):
        assert "--out" in sub.choices[name].format_help()
