"""Data-split rules and where the shared data lives: project-wide facts, one place.

Detection training, its evaluation, the building's default faces and the mission's evaluation
all need to agree on which subjects are held out; they import the rules from here.
"""

from __future__ import annotations

import os
from pathlib import Path

RGBT_VAL_MODULUS = 5
"""faces_rgbt subjects with ``subject % RGBT_VAL_MODULUS == 0`` are validation subjects."""
THERMAL_TRAIN_PARTICIPANTS = (1, 2, 3, 4)
"""thermal_faces_boxes participants used for training."""
THERMAL_HELDOUT_PARTICIPANTS = (5, 6)
"""thermal_faces_boxes participants held out (with every ``group1_*`` shot) for evaluation."""
VIFB_VAL_SCENES = ("fight", "labMan", "manCall", "snow", "walking")
"""VIFB scene pairs held out from training (validation negatives, composite backgrounds)."""
VIFB_SCENES_WITH_FACES = ("labMan",)
"""VIFB scenes showing a real, unlabelled face big enough to detect (the man in labMan, about
50 px): composites pasted into them have one face more than their boxes say."""
TNO_VAL_PARTS = ("part_2",)
"""TNO fire sequence parts held out from training."""
LFW_VAL_MODULUS = 10
"""faces_lfw photos whose sorted index % LFW_VAL_MODULUS == 0 are held out."""


def rgbt_subject(name: str) -> int:
    """Subject id of a faces_rgbt file name (the number before the first '-')."""
    stem = Path(name).name
    head = stem.split("-", 1)[0]
    if not head.isdigit():
        raise ValueError(f"faces_rgbt file name {name!r} does not start with '<subject>-'")
    return int(head)


def is_rgbt_val_subject(subject: int) -> bool:
    return subject % RGBT_VAL_MODULUS == 0


def thermal_participant(name: str) -> str:
    """'1'..'6' or 'group1' from a thermal_faces_boxes file name ``P_N``."""
    return Path(name).stem.rsplit("_", 1)[0]


def is_thermal_train_file(name: str) -> bool:
    part = thermal_participant(name)
    return part.isdigit() and int(part) in THERMAL_TRAIN_PARTICIPANTS


def default_data_root() -> Path:
    """../shared/data beside the project root, or $FIREBOT_SHARED_DATA."""
    env = os.environ.get("FIREBOT_SHARED_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2].parent / "shared" / "data"


def data_root(root: str | os.PathLike | None = None) -> Path:
    """``root`` (or the default) as a Path; a clear error when the folder is missing."""
    root = Path(root) if root is not None else default_data_root()
    if not root.is_dir():
        raise FileNotFoundError(
            f"shared data folder {str(root)!r} not found; pass its path or set FIREBOT_SHARED_DATA"
        )
    return root
