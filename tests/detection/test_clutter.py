"""The cluttered-frame set: held-out faces and backgrounds, 640×480, seeded, noisy copies."""

from __future__ import annotations

import numpy as np
import pytest

from firebot.detection.evaluation.clutter import (
    ClutterConfig,
    add_noise,
    fit_box_map,
    fit_pair,
    load_clutter_backgrounds,
    make_clutter_sets,
)
from firebot.detection.evaluation.composites import ImagePair, load_face_pairs
from firebot.splits import (
    TNO_VAL_PARTS,
    VIFB_SCENES_WITH_FACES,
    VIFB_VAL_SCENES,
    is_rgbt_val_subject,
    rgbt_subject,
)

SMALL = ClutterConfig(n_scenes=4, noise_levels=(0.0, 0.3))


@pytest.fixture(scope="module")
def faces(shared_data):
    return load_face_pairs(shared_data, limit=8)


@pytest.fixture(scope="module")
def backgrounds(shared_data):
    return load_clutter_backgrounds(shared_data)


def test_backgrounds_are_held_out_registered_640x480(backgrounds):
    """Every background is a held-out VIFB/TNO pair without a real face, both halves 480×640."""
    assert backgrounds
    for bg in backgrounds:
        source, scene = bg.name.split("/")[:2]
        assert (source == "vifb" and scene in VIFB_VAL_SCENES) or (
            source == "tno" and scene in TNO_VAL_PARTS
        )
        assert scene not in VIFB_SCENES_WITH_FACES
        assert bg.visible.shape == bg.thermal.shape == (480, 640)


def test_faces_validation_subjects_sizes_and_same_seed(faces, backgrounds):
    """Pasted faces are validation subjects at 24–120 px; the same seed gives the same set."""
    one = make_clutter_sets(faces, backgrounds, SMALL, seed=3)
    two = make_clutter_sets(faces, backgrounds, SMALL, seed=3)
    for scene in one[0.0]:
        assert all(is_rgbt_val_subject(rgbt_subject(name)) for name in scene.meta["faces"])
        sides = np.array([b[2] - b[0] for b in scene.meta["pasted_boxes"]])
        assert np.all((sides >= 24) & (sides <= 120))
        assert scene.visible.shape == scene.thermal.shape == (480, 640)
    for level in SMALL.noise_levels:
        for a, b in zip(one[level], two[level], strict=True):
            np.testing.assert_array_equal(a.visible, b.visible)
            np.testing.assert_array_equal(a.thermal, b.thermal)
            np.testing.assert_array_equal(a.boxes, b.boxes)


def test_noisy_copy_same_boxes_and_density(faces, backgrounds):
    """The 30 % set is the clean set with ~30 % of pixels at 0 or 1 in each camera, drawn
    independently per camera; the boxes are unchanged."""
    sets = make_clutter_sets(faces, backgrounds, SMALL, seed=0)
    for clean, noisy in zip(sets[0.0], sets[0.3], strict=True):
        np.testing.assert_array_equal(clean.boxes, noisy.boxes)
        for key in ("visible", "thermal"):
            changed = getattr(clean, key) != getattr(noisy, key)
            extreme = np.isin(getattr(noisy, key), (0.0, 1.0))
            assert 0.25 < extreme.mean() < 0.35
            assert np.all(extreme[changed])
        assert not np.array_equal(noisy.visible == 0, noisy.thermal == 0)


def test_fit_pair_keeps_registration():
    """Scaling to cover 640×480 and centre-cropping treats both halves alike."""
    rng = np.random.default_rng(0)
    image = rng.random((240, 320)).astype(np.float32)
    fitted = fit_pair(ImagePair("x", image, image.copy()), 480, 640)
    assert fitted.visible.shape == (480, 640)
    np.testing.assert_array_equal(fitted.visible, fitted.thermal)


def test_bad_inputs():
    """Too-small frames, bad noise levels and unfitted backgrounds fail with a clear message."""
    with pytest.raises(ValueError, match="too small"):
        ClutterConfig(rows=200, cols=200)
    with pytest.raises(ValueError, match="noise levels"):
        ClutterConfig(noise_levels=(0.0, 1.5))
    small = ImagePair("bg", np.zeros((100, 100), np.float32), np.zeros((100, 100), np.float32))
    face = ImagePair("5-TD-A-1", np.ones((64, 64), np.float32), np.ones((64, 64), np.float32))
    with pytest.raises(ValueError, match="fit_pair"):
        make_clutter_sets([face], [small], SMALL)
    assert add_noise([], 0.0, 0) == []


def test_fit_box_map_known_answer():
    """Boxes drawn 0.8 × the faces' width, 1.25 × their height and a tenth of their height
    too low give back the map (1.25, 0.8, 0, -0.1)."""
    gt = np.array([[100.0, 100.0, 150.0, 150.0], [300.0, 200.0, 380.0, 280.0]])
    size = gt[:, 2:] - gt[:, :2]
    centre = (gt[:, :2] + gt[:, 2:]) / 2
    det_size = size * [0.8, 1.25]
    det_centre = centre + [0.0, 0.1] * det_size
    boxes = np.concatenate([det_centre - det_size / 2, det_centre + det_size / 2], axis=1)
    fitted = fit_box_map([(boxes, np.array([0.9, 0.9]))], [gt])
    np.testing.assert_allclose(fitted, (1.25, 0.8, 0.0, -0.1), atol=1e-9)
    with pytest.raises(ValueError, match="no detection"):
        fit_box_map([(boxes + 1000, np.array([0.9, 0.9]))], [gt])


def test_benchmark_script_writes_its_files(shared_data, tmp_path):
    """benchmarks/bench_detector_clutter.py on one frame writes the CSV (every pipeline), the
    plot, the config and the predictions."""
    import csv
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_detector_clutter.py"
    spec = importlib.util.spec_from_file_location("bench_detector_clutter", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = tmp_path / "clutter"
    assert (
        bench.main(
            ["--out", str(out), "--n-scenes", "1", "--levels", "0", "--data", str(shared_data)]
        )
        == 0
    )
    with open(out / "clutter.csv") as f:
        rows = list(csv.DictReader(f))
    expected = [*bench.PIPELINES[:-1], *bench.single_shot_models(), bench.PIPELINES[-1]]
    assert [r["pipeline"] for r in rows] == expected
    assert all(0.0 <= float(r["ap_iou_0.5"]) <= 1.0 for r in rows)
    assert (out / "clutter_ap.png").stat().st_size > 0
    assert {"clutter", "paired", "seed"} <= set(
        __import__("json").loads((out / "config.json").read_text())
    )
    assert (out / "predictions.json").is_file()
