"""Composite scenes (c): deterministic, registered, faces where the boxes say."""

from __future__ import annotations

import numpy as np
import pytest

from firebot.detection.evaluation.composites import (
    CompositeConfig,
    ImagePair,
    feather_mask,
    make_composite_scenes,
)

pytestmark = pytest.mark.shared_data


@pytest.fixture(scope="module")
def faces(shared_data):
    from firebot.detection.evaluation.composites import load_face_pairs

    return load_face_pairs(shared_data, limit=6)


@pytest.fixture(scope="module")
def scenes(shared_data):
    from firebot.detection.evaluation.composites import load_scene_pairs

    return load_scene_pairs(["vifb/fight", "tno/part_2/heli3"], shared_data)


def test_faces_are_validation_subjects_and_scenes_held_out(shared_data, faces):
    """Pasted faces come from validation subjects; default backgrounds are held-out scenes."""
    from firebot.detection.evaluation.composites import heldout_scene_names
    from firebot.detection.training.data import (
        TNO_VAL_PARTS,
        VIFB_VAL_SCENES,
        is_rgbt_val_subject,
        rgbt_subject,
    )

    assert all(is_rgbt_val_subject(rgbt_subject(f.name)) for f in faces)
    names = heldout_scene_names(shared_data)
    assert "vifb/labMan" not in names  # it shows a real, unlabelled face
    assert names and all(
        n.split("/")[1] in VIFB_VAL_SCENES or n.split("/")[1] in TNO_VAL_PARTS for n in names
    )


def test_same_seed_same_scenes_other_seed_other_scenes(faces, scenes):
    """Composites are a pure function of the seed."""
    config = CompositeConfig(n_scenes=3)
    one = make_composite_scenes(faces, scenes, config, seed=7)
    two = make_composite_scenes(faces, scenes, config, seed=7)
    other = make_composite_scenes(faces, scenes, config, seed=8)
    for a, b in zip(one, two, strict=True):
        np.testing.assert_array_equal(a.visible, b.visible)
        np.testing.assert_array_equal(a.thermal, b.thermal)
        np.testing.assert_array_equal(a.boxes, b.boxes)
    assert any(not np.array_equal(a.boxes, c.boxes) for a, c in zip(one, other, strict=True))


def test_boxes_sizes_and_pasted_pixels(faces, scenes):
    """Boxes lie inside, sizes are in range, faces do not overlap, and the box interior holds
    the resized face in both images while pixels away from every paste are the background's."""
    from skimage.transform import resize

    config = CompositeConfig(n_scenes=4, paste_size_min=50, paste_size_max=160)
    made = make_composite_scenes(faces, scenes, config, seed=3)
    by_name = {f.name: f for f in faces}
    backgrounds = {s.name: s for s in scenes}
    for scene in made:
        rows, cols = scene.shape
        pasted = np.array(scene.meta["pasted_boxes"])
        sides = pasted[:, 2] - pasted[:, 0]
        assert 1 <= len(pasted) <= 3 and len(scene.boxes) == len(pasted)
        assert np.all((sides >= 50) & (sides <= 160))
        assert np.all(pasted[:, 2] <= cols) and np.all(pasted[:, 3] <= rows)
        np.testing.assert_allclose(scene.boxes[:, 2] - scene.boxes[:, 0], 0.85 * sides)
        untouched = np.ones((rows, cols), bool)
        for (x0, y0, x1, y1), face_name in zip(
            pasted.astype(int), scene.meta["faces"], strict=True
        ):
            untouched[y0:y1, x0:x1] = False
            side = x1 - x0
            face = by_name[face_name]
            core = slice(side // 4, 3 * side // 4)  # well inside the feathered border
            for image, source in ((scene.visible, face.visible), (scene.thermal, face.thermal)):
                expected = resize(source, (side, side), order=1, anti_aliasing=side < 128)
                got = image[y0:y1, x0:x1]
                np.testing.assert_allclose(got[core, core], expected[core, core], atol=1e-5)
        background = backgrounds[scene.meta["background"]]
        np.testing.assert_array_equal(scene.visible[untouched], background.visible[untouched])
        np.testing.assert_array_equal(scene.thermal[untouched], background.thermal[untouched])
        for i in range(len(pasted)):
            for j in range(i + 1, len(pasted)):
                a, b = pasted[i], pasted[j]
                assert a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1]


def test_feather_mask_ramps_from_edge_to_one():
    """The alpha mask is ~0 at the border, 1 in the middle, and never decreases inward."""
    mask = feather_mask(40, 8)
    assert mask[0, 0] < 0.1 and mask[20, 20] == 1.0
    assert np.all(np.diff(mask[20, :20]) >= 0)
    np.testing.assert_array_equal(mask, mask.T)


def test_config_and_input_errors():
    """Impossible settings and a scene too small for one face are named errors."""
    with pytest.raises(ValueError, match="faces_min"):
        CompositeConfig(faces_min=3, faces_max=2)
    with pytest.raises(ValueError, match="gt_box_fraction"):
        CompositeConfig(gt_box_fraction=1.5)
    small = ImagePair("tiny", np.zeros((30, 30), np.float32), np.zeros((30, 30), np.float32))
    face = ImagePair("f", np.ones((128, 128), np.float32), np.ones((128, 128), np.float32))
    with pytest.raises(ValueError, match="smaller than a 50 px face"):
        make_composite_scenes([face], [small], CompositeConfig(n_scenes=1))
    with pytest.raises(ValueError, match="same"):
        ImagePair("bad", np.zeros((4, 4)), np.zeros((4, 5)))
