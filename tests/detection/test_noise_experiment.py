"""The salt-and-pepper experiment: noise draws, median pre-filter, accuracy and AP curves."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from firebot.detection.evaluation.datasets import BoxedScene
from firebot.detection.evaluation.noise import (
    PAPER_DENSITIES,
    NoiseExperimentConfig,
    degrade_scenes,
    median_prefilter,
    window_accuracy_curve,
)


def test_paper_densities_are_0_to_50_percent_in_5_percent_steps():
    """Eleven densities, 0.00 to 0.50."""
    np.testing.assert_allclose(PAPER_DENSITIES, np.arange(11) * 0.05)


@pytest.fixture(scope="module")
def real_scene(shared_data):
    from firebot.detection.evaluation.datasets import load_dlib_scenes

    return load_dlib_scenes(shared_data)[0]


@pytest.mark.shared_data
def test_degrade_hits_the_density_and_the_median_undoes_most_of_it(real_scene):
    """30 % noise flips ~30 % of pixels; the 3×3 median brings the image close to the clean one."""
    (noisy,) = degrade_scenes([real_scene], 0.30, seed=1)
    (filtered,) = degrade_scenes([real_scene], 0.30, seed=1, median_size=3)
    clean = real_scene.visible
    hit = np.isin(noisy.visible, (0.0, 1.0)) & ~np.isin(clean, (0.0, 1.0))
    assert hit.mean() == pytest.approx(0.30, abs=0.01)
    error_noisy = np.abs(noisy.visible - clean).mean()
    error_filtered = np.abs(filtered.visible - clean).mean()
    assert error_filtered < 0.3 * error_noisy
    # Same draw with and without the filter: filtering the noisy image gives the filtered one.
    np.testing.assert_array_equal(median_prefilter(noisy.visible, 3), filtered.visible)
    again = degrade_scenes([real_scene], 0.30, seed=1)[0]
    np.testing.assert_array_equal(again.visible, noisy.visible)
    np.testing.assert_array_equal(noisy.boxes, real_scene.boxes)


def test_degrade_noises_visible_and_thermal_independently():
    """Each camera gets its own impulse pattern."""
    grey = np.full((60, 80), 0.5, np.float32)
    scene = BoxedScene("flat", np.array([[0, 0, 10, 10]]), visible=grey, thermal=grey.copy())
    (noisy,) = degrade_scenes([scene], 0.2, seed=0)
    assert not np.array_equal(noisy.visible, noisy.thermal)


def test_window_accuracy_curve_known_answer():
    """A brightness classifier: perfect when clean, fooled by 50 % noise, rescued by the median."""
    rng = np.random.default_rng(0)
    faces = rng.uniform(0.75, 0.95, (20, 150, 130)).astype(np.float32)
    others = rng.uniform(0.05, 0.25, (20, 150, 130)).astype(np.float32)
    windows = np.concatenate([faces, others])
    labels = np.r_[np.ones(20), np.zeros(20)].astype(int)

    def classify(w):
        return np.mean(w, axis=(1, 2))  # "face" = bright window

    rows = window_accuracy_curve(classify, windows, labels, 0.7, (0.0, 0.5), 3, seed=0)
    by_key = {(r["density"], r["median_filter"]): r for r in rows}
    assert len(rows) == 4
    assert by_key[(0.0, False)]["accuracy"] == 1.0
    # Half the pixels at 0 / 1 pull a face's mean from 0.85 to ~0.68, under the threshold.
    assert by_key[(0.5, False)]["true_positive_rate"] == 0.0
    assert by_key[(0.5, False)]["true_negative_rate"] == 1.0
    assert by_key[(0.5, True)]["accuracy"] > by_key[(0.5, False)]["accuracy"]


def test_noise_inputs_are_checked():
    """Densities outside [0, 1], even median sizes and one-class window sets are errors."""
    with pytest.raises(ValueError, match="densities"):
        NoiseExperimentConfig(densities=(0.0, 1.5))
    with pytest.raises(ValueError, match="odd"):
        NoiseExperimentConfig(median_size=2)
    with pytest.raises(ValueError, match="both face and non-face"):
        window_accuracy_curve(lambda w: w.mean((1, 2)), np.zeros((3, 150, 130)), np.ones(3), 0.5)
    with pytest.raises(ValueError, match="shape"):
        median_prefilter(np.zeros(5))


@pytest.mark.shared_data
def test_composite_ap_curve_with_haar(shared_data):
    """Haar's AP on composites, clean vs 50 % noise: one row per (density, filter); noise hurts."""
    from firebot.detection.evaluation.composites import (
        CompositeConfig,
        load_face_pairs,
        load_scene_pairs,
        make_composite_scenes,
    )
    from firebot.detection.evaluation.methods import haar_method
    from firebot.detection.evaluation.noise import composite_ap_curve

    faces = load_face_pairs(shared_data, limit=8)
    backgrounds = load_scene_pairs(["vifb/snow", "tno/part_2/heli5"], shared_data)
    scenes = make_composite_scenes(faces, backgrounds, CompositeConfig(n_scenes=3), seed=0)
    rows = composite_ap_curve([haar_method()], scenes, (0.0, 0.5), 3, seed=0)
    assert [(r["density"], r["median_filter"]) for r in rows] == [
        (0.0, False),
        (0.0, True),
        (0.5, False),
        (0.5, True),
    ]
    clean, noisy = rows[0]["ap"], rows[2]["ap"]
    assert clean > 0.5 and noisy < clean


def _detector_or_skip():
    from firebot.detection.detector import DEFAULT_WEIGHTS, Detector

    if not DEFAULT_WEIGHTS.is_file():
        pytest.skip(f"no shipped detector weights at {DEFAULT_WEIGHTS} yet")
    return Detector.load()


@pytest.mark.slow
@pytest.mark.shared_data
def test_noise_cli_writes_csv_plot_and_report(shared_data, tmp_path):
    """``firebot detector noise`` on a tiny budget writes the CSVs, the plot and the report."""
    import argparse

    from firebot.detection.evaluation.cli import register_detector_commands

    _detector_or_skip()
    parser = argparse.ArgumentParser()
    register_detector_commands(parser.add_subparsers(required=True))
    args = parser.parse_args(
        [
            "noise",
            "--out",
            str(tmp_path),
            "--n-composites",
            "1",
            "--n-negatives",
            "20",
            "--data",
            str(shared_data),
            "--no-progress",
            "--no-baselines",
            "--densities",
            "0,0.3",
        ]
    )
    assert args.func(args) == 0
    for name in (
        "noise.csv",
        "noise_windows.csv",
        "noise_ap.csv",
        "noise.json",
        "noise.png",
        "report.html",
        "config.json",
    ):
        assert (tmp_path / name).stat().st_size > 0
    with open(tmp_path / "noise.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and {"window_accuracy", "ap_cnn"} <= set(rows[0])
    assert [(r["density"], r["median_filter"]) for r in rows] == [
        ("0.0", "False"),
        ("0.0", "True"),
        ("0.3", "False"),
        ("0.3", "True"),
    ]
