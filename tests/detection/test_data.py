"""Training data: split rules, YOLO parsing, noise, cropping, augmentation, real window sets."""

from __future__ import annotations

import numpy as np
import pytest

from firebot.detection.training import data as vdata
from firebot.detection.windows import crop_to_window


def test_yolo_parser_recovers_run_together_boxes():
    """A class digit run into cx ("00.16") and a normal line both parse to boxes."""
    text = "0 0.418750 0.179167 0.100000 0.158333\n00.162500 0.279167 0.050000 0.091667\n"
    boxes = vdata.parse_yolo_boxes(text)
    np.testing.assert_allclose(
        boxes, [[0.41875, 0.179167, 0.1, 0.158333], [0.1625, 0.279167, 0.05, 0.091667]]
    )
    two_on_one_line = "0 0.1 0.2 0.3 0.4 0 0.5 0.6 0.7 0.8"
    assert vdata.parse_yolo_boxes(two_on_one_line).shape == (2, 4)


def test_yolo_parser_refuses_garbage():
    """Text that is not a box is an error, not silently dropped."""
    with pytest.raises(ValueError, match="unparsed content"):
        vdata.parse_yolo_boxes("0 0.1 0.2 0.3 0.4\nhello")


def test_yolo_to_pixels():
    """Normalised centre/size boxes map to pixel corners."""
    px = vdata.yolo_to_pixel_boxes(np.array([[0.5, 0.5, 0.25, 0.5]]), 160, 120)
    np.testing.assert_allclose(px, [[60, 30, 100, 90]])


def test_split_rules():
    """Subject ids come from the file name; validation subjects and held-out participants."""
    assert vdata.rgbt_subject("15-TD-A-3.jpg") == 15
    assert vdata.is_rgbt_val_subject(15) and not vdata.is_rgbt_val_subject(16)
    assert vdata.is_thermal_train_file("4_100") and not vdata.is_thermal_train_file("5_1")
    assert not vdata.is_thermal_train_file("group1_3")
    with pytest.raises(ValueError, match="does not start with"):
        vdata.rgbt_subject("abc.jpg")


def test_salt_and_pepper_density_and_seed():
    """About `density` of the pixels become 0 or 1, half each; same seed → same noise."""
    img = np.full((200, 300), 0.5, np.float32)
    noisy = vdata.salt_and_pepper(img, 0.3, 0)
    assert abs(np.mean(noisy != 0.5) - 0.3) < 0.01
    assert abs(np.mean(noisy == 0.0) - np.mean(noisy == 1.0)) < 0.01
    np.testing.assert_array_equal(noisy, vdata.salt_and_pepper(img, 0.3, 0))
    assert noisy.dtype == np.float32 and img.min() == 0.5  # input untouched
    with pytest.raises(ValueError, match="density"):
        vdata.salt_and_pepper(img, 1.5)


def test_crop_to_window_maps_box_to_window():
    """A box crop is resized to 150×130; a constant region stays constant, borders replicate."""
    img = np.zeros((100, 100), np.float32)
    img[20:80, 30:70] = 1.0
    win = crop_to_window(img, (30, 20, 70, 80))
    assert win.shape == (150, 130)
    assert win[10:-10, 10:-10].min() > 0.99
    outside = crop_to_window(img, (-50, -50, 10, 10))  # mostly past the edge
    assert outside.shape == (150, 130) and outside.max() == 0.0


def test_augmentation_is_seeded_and_in_range():
    """Same rng seed → same augmented batch; values stay in [0, 1] float32."""
    rng = np.random.default_rng(0)
    wins = (rng.random((6, 150, 130)) * 255).astype(np.uint8)
    a = vdata.augment_windows(wins, np.random.default_rng(5))
    b = vdata.augment_windows(wins, np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)
    assert a.dtype == np.float32 and a.min() >= 0 and a.max() <= 1
    assert not np.allclose(a, wins / 255.0)


@pytest.mark.shared_data
def test_real_splits_never_share_a_subject(shared_data):
    """faces_rgbt train and validation pairs have disjoint subjects; both are non-empty."""
    train = {vdata.rgbt_subject(v.name) for v, _ in vdata.rgbt_pairs(shared_data, "train")}
    val = {vdata.rgbt_subject(v.name) for v, _ in vdata.rgbt_pairs(shared_data, "val")}
    assert train and val and not (train & val)
    assert all(s % vdata.RGBT_VAL_MODULUS == 0 for s in val)


@pytest.mark.shared_data
def test_every_thermal_label_file_parses(shared_data):
    """All thermal_faces_boxes label files parse (malformed lines included) with sane boxes."""
    labels = vdata.load_thermal_boxes(shared_data)
    assert len(labels) == 1051
    boxes = np.concatenate([b for b in labels.values() if len(b)])
    assert len(boxes) >= 1400
    assert np.all((boxes >= 0) & (boxes <= 1))
    # One label in the data is a zero-width stray click (group1_7: w = 0, h = 0.008); the
    # window builder's min_size drops it, everything else has a real extent.
    assert np.sum(np.any(boxes[:, 2:] <= 0, axis=1)) == 1
    assert len(labels["group1_16"]) == 6  # the file whose class digits run into cx


@pytest.mark.shared_data
def test_load_face_windows_validation_sample(shared_data):
    """Validation windows are float32 (N, 150, 130) in [0, 1] with both classes present."""
    windows, labels = vdata.load_face_windows(
        "val",
        shared_data,
        rgbt_limit=6,
        scene_limit=3,
        n_negatives=12,
        rgbt_modes=("fused",),
    )
    assert windows.shape == (18, 150, 130) and windows.dtype == np.float32
    assert labels.sum() == 6 and 0 <= windows.min() and windows.max() <= 1


def test_context_negative_boxes_overlap_no_face():
    """Context negatives keep below the IoU limit with every face window, and are window-shaped."""
    faces = np.array([[40.0, 30.0, 100.0, 99.0], [150.0, 60.0, 190.0, 106.0]])
    boxes = vdata.context_negative_boxes((240, 320), faces, 200, np.random.default_rng(3))
    assert len(boxes) == 200
    assert all(vdata._iou_with(b, faces) < vdata.CONTEXT_NEGATIVE_MAX_IOU for b in boxes)
    aspect = (boxes[:, 3] - boxes[:, 1]) / (boxes[:, 2] - boxes[:, 0])
    np.testing.assert_allclose(aspect, 150 / 130)
    # The limit is not vacuous: some random boxes of the same frame do overlap a face more.
    rand = vdata.random_scene_boxes((240, 320), 400, np.random.default_rng(3), min_width=16.0)
    assert max(vdata._iou_with(b, faces) for b in rand) > vdata.CONTEXT_NEGATIVE_MAX_IOU


@pytest.mark.shared_data
def test_lfw_mosaics_place_every_face_in_its_tile(shared_data):
    """A g×g mosaic of LFW photos lists g² face windows, each inside its own tile."""
    files = vdata.lfw_files(shared_data, "train", 4 + 9)
    mosaics = vdata.lfw_mosaics(files, np.random.default_rng(0), grids=(2, 3))
    assert sorted(len(faces) for _, _, faces in mosaics) == [4, 9]
    for image, _name, faces in mosaics:
        g = int(round(np.sqrt(len(faces))))
        side = vdata.MOSAIC_SIDE // g
        assert image.shape == (side * g, side * g) and image.dtype == np.float32
        tiles = {(int(x0 // side), int(y0 // side)) for x0, y0, _, _ in faces}
        assert len(tiles) == g * g  # one face per tile
        assert np.all(faces[:, 2:] - faces[:, :2] > 0.5 * side)  # the face fills its photo


@pytest.mark.shared_data
def test_people_photos_hold_no_validation_subject(shared_data):
    """Photos used for context negatives and mining come from the training split only."""
    val_stems = {f.stem for f in vdata.lfw_files(shared_data, "val")}
    photos = vdata.people_photos(shared_data, lfw_limit=30, thermal_limit=30, mosaic_limit=3)
    names = [name for _, name, _ in photos]
    assert sum(n.startswith("lfw/") for n in names) == 30
    assert sum(n.startswith("mosaic/") for n in names) == 3
    thermal = [n.split("/", 1)[1] for n in names if n.startswith("thermal/")]
    assert len(thermal) == 30 and all(vdata.is_thermal_train_file(s) for s in thermal)
    assert not {n.split("/", 1)[1] for n in names if n.startswith("lfw/")} & val_stems
