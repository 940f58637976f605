"""The thermal training recipe: thermal windows only, training participants only, seeded."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.shared_data


def test_thermal_window_set_sources_and_seed(shared_data):
    """Train windows come from thermal sources only (no visible or fused face, no LFW), the
    held-out participants never appear, and the same seed gives the same windows."""
    from firebot.detection.training.data import (
        _is_thermal_scene,
        build_thermal_window_set,
        thermal_jittered_face_windows,
    )

    one = build_thermal_window_set("train", shared_data, seed=3, scene_limit=4, jitter_copies=1)
    two = build_thermal_window_set("train", shared_data, seed=3, scene_limit=4, jitter_copies=1)
    np.testing.assert_array_equal(one.windows, two.windows)
    faces = set(one.sources[one.labels == 1])
    assert faces == {"rgbt_thermal", "thermal_boxes", "thermal_boxes_jitter", "rgbt_thermal_small"}
    assert not any("visible" in s or "fused" in s or "lfw" in s for s in one.sources)
    assert {"thermal_context"} <= set(one.sources[one.labels == 0])
    # Jittered faces: train participants 1-4 give as many as their boxes, 5-6 ("val") others.
    train = thermal_jittered_face_windows(shared_data, "train", copies=1, rng=0)
    val = thermal_jittered_face_windows(shared_data, "val", copies=1, rng=0)
    assert train and val and len(train) != len(val)
    assert _is_thermal_scene("vifb/car/infrared") and _is_thermal_scene("tno/part_1/RAD_0001")
    assert not _is_thermal_scene("vifb/car/visible")


def test_recipe_is_checked():
    """An unknown recipe is refused with the choices."""
    from firebot.detection.training.train import TrainConfig, load_or_build_windows

    with pytest.raises(ValueError, match="recipe must be"):
        load_or_build_windows(
            TrainConfig(recipe="visible"), __import__("pathlib").Path("/nonexistent"), "train", 0
        )
