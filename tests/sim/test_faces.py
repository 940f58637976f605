"""firebot.sim.faces: face folders, the default validation faces, the packaged fallback."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from firebot.sim.faces import (
    choose_faces,
    packaged_face_catalog,
    scan_face_folder,
    synthesize_thermal_face,
)
from firebot.splits import is_rgbt_val_subject


def test_default_faces_are_frontal_validation_subjects(shared_data):
    """From faces_rgbt: only validation subjects, one per survivor, frontal pose-set images first."""
    catalog = scan_face_folder(shared_data / "faces_rgbt", validation_only=True)
    assert all(is_rgbt_val_subject(int(s)) for s in catalog.subjects)
    names = choose_faces(catalog, 5, np.random.default_rng(0))
    assert len({n.split("-")[0] for n in names}) == 5
    assert all(n.endswith(("-TD-A-4", "-TD-A-3", "-TD-A-5")) for n in names)
    pair = catalog.load(names[0])
    assert pair.visible.shape == (128, 128, 3) and pair.thermal.shape == (128, 128)
    assert pair.thermal.dtype == np.float32 and 0 <= pair.thermal.min() < pair.thermal.max() <= 1


def test_folder_errors_name_the_problem(tmp_path):
    """Unreadable image → ValueError naming the file; too few subjects → ValueError."""
    for band in ("visible", "thermal"):
        (tmp_path / band).mkdir()
        Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(tmp_path / band / "bob.jpg")
    (tmp_path / "visible" / "eve.jpg").write_bytes(b"not a jpeg")
    (tmp_path / "thermal" / "eve.jpg").write_bytes(b"not a jpeg")
    catalog = scan_face_folder(tmp_path)
    assert catalog.names == ("bob", "eve")
    assert catalog.load("bob").visible.shape == (8, 8, 3)
    with pytest.raises(ValueError, match="cannot read face image .*eve.jpg"):
        catalog.load("eve")
    with pytest.raises(ValueError, match="2 subject"):
        choose_faces(catalog, 3, np.random.default_rng(0))


def test_packaged_faces_and_synthetic_thermal():
    """The fallback has astronaut + 100 LFW faces; the synthetic thermal face is warm inside, cool outside."""
    catalog = packaged_face_catalog()
    assert catalog.source == "packaged" and len(catalog.names) == 101
    pair = catalog.load("astronaut")
    assert pair.visible.shape == (128, 128, 3)
    thermal = synthesize_thermal_face(np.full((128, 128), 0.7, np.float32))
    assert thermal[64, 64] > 0.6 and thermal[2, 2] < 0.05
