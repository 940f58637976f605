"""The boxed evaluation sets (a) and (b), read from ``../shared/data``.

(a) ``faces_boxes_dlib/``: four PASCAL VOC photos with every face boxed in dlib's imglab XML
    (``<box top left width height>``), 18 faces, 37–90 px. Visible only.
(b) ``thermal_faces_boxes/``: FLIR Lepton thermal scenes (160×120, false-colour palettes) of
    the participants held out from the detector's training, YOLO boxes (class, normalised
    cx cy w h). Faces there are 5–60 px wide; every method sees the frames upscaled by the same
    factor (default ×4 → 640×480, bicubic) so that the 40 px lower end of the CNN pyramid and
    the 24 px cascades have something to find. IoU is scale invariant, so scores are unchanged
    by reporting boxes in upscaled pixels.

A scene is a :class:`BoxedScene`: grey float32 [0, 1] visible and/or thermal images of the same
size and its ground-truth boxes (x0, y0, x1, y1, x = column, pixels).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from firebot.detection.boxes import as_boxes
from firebot.detection.training.data import (
    THERMAL_HELDOUT_PARTICIPANTS,
    default_data_root,
    parse_yolo_boxes,
    yolo_to_pixel_boxes,
)

HELDOUT_THERMAL_SCENES = (*(str(p) for p in THERMAL_HELDOUT_PARTICIPANTS), "group1")
"""thermal_faces_boxes prefixes kept out of training (data.py: participants 5, 6 and groups)."""


def shared_data_root(root: str | os.PathLike | None = None) -> Path:
    """``root``, else $FIREBOT_SHARED_DATA, else ``../shared/data`` next to the project."""
    path = Path(root) if root is not None else default_data_root()
    if not path.is_dir():
        raise FileNotFoundError(
            f"shared data folder {str(path)!r} not found; pass --data or set FIREBOT_SHARED_DATA"
        )
    return path


@dataclass
class BoxedScene:
    """One evaluation image (or registered visible/thermal pair) with its face boxes."""

    name: str
    boxes: np.ndarray
    """Ground-truth faces (K, 4) as x0, y0, x1, y1 in pixels, x = column."""
    visible: np.ndarray | None = None
    """Grey float32 (H, W) in [0, 1], or None for a thermal-only scene."""
    thermal: np.ndarray | None = None
    """Grey float32 (H, W) in [0, 1], registered to ``visible``, or None."""
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.boxes = as_boxes(self.boxes, f"{self.name} boxes")
        if self.visible is None and self.thermal is None:
            raise ValueError(f"scene {self.name!r} has neither a visible nor a thermal image")
        if (
            self.visible is not None
            and self.thermal is not None
            and self.visible.shape != self.thermal.shape
        ):
            raise ValueError(
                f"scene {self.name!r}: thermal shape {self.thermal.shape} does not match "
                f"visible shape {self.visible.shape}"
            )

    @property
    def shape(self) -> tuple[int, int]:
        image = self.visible if self.visible is not None else self.thermal
        return image.shape[:2]

    def grey(self) -> np.ndarray:
        """The image a single-channel detector sees: visible when present, else thermal."""
        return self.visible if self.visible is not None else self.thermal


def _load_grey(path: Path, upscale: int = 1) -> np.ndarray:
    from firebot.imageio import load_image, to_grey_float

    image = load_image(path)
    if upscale != 1:
        from PIL import Image

        height, width = image.shape[:2]
        image = np.asarray(
            Image.fromarray(image).resize((width * upscale, height * upscale), Image.BICUBIC)
        )
    return to_grey_float(image, name=str(path))


def load_dlib_scenes(root: str | os.PathLike | None = None) -> list[BoxedScene]:
    """Dataset (a): the boxed photos of ``faces_boxes_dlib/training.xml``."""
    folder = shared_data_root(root) / "faces_boxes_dlib"
    xml_path = folder / "training.xml"
    if not xml_path.is_file():
        raise FileNotFoundError(f"dlib box file {str(xml_path)!r} not found")
    scenes = []
    for image_el in ET.parse(xml_path).getroot().iter("image"):
        boxes = []
        for box in image_el.iter("box"):
            left, top = float(box.get("left")), float(box.get("top"))
            width, height = float(box.get("width")), float(box.get("height"))
            boxes.append([left, top, left + width, top + height])
        if not boxes:
            continue  # imglab lists unboxed example photos too; they are not annotated
        name = image_el.get("file")
        scenes.append(BoxedScene(name, np.array(boxes), visible=_load_grey(folder / name)))
    return scenes


def thermal_scene_names(
    root: str | os.PathLike | None = None, participants: Sequence[str] = HELDOUT_THERMAL_SCENES
) -> list[str]:
    """Image stems of thermal_faces_boxes whose prefix (before ``_N``) is in ``participants``."""
    folder = shared_data_root(root) / "thermal_faces_boxes" / "images"
    wanted = {str(p) for p in participants}

    def index(stem: str) -> tuple[str, int]:
        prefix, _, number = stem.rpartition("_")
        return prefix, int(number) if number.isdigit() else -1

    stems = [p.stem for p in folder.iterdir() if p.suffix.lower() in (".jpeg", ".jpg", ".png")]
    return sorted((s for s in stems if index(s)[0] in wanted), key=index)


def load_thermal_scenes(
    root: str | os.PathLike | None = None,
    participants: Sequence[str] = HELDOUT_THERMAL_SCENES,
    upscale: int = 4,
    limit: int | None = None,
    every: int = 1,
    names: Sequence[str] | None = None,
) -> list[BoxedScene]:
    """Dataset (b): boxed thermal scenes of ``participants``, upscaled by ``upscale``.

    ``every`` keeps every k-th scene (in name order), ``limit`` at most that many after it;
    ``names`` picks scenes by stem instead.
    """
    if not isinstance(upscale, int) or upscale < 1:
        raise ValueError(f"upscale must be a positive integer, got {upscale!r}")
    folder = shared_data_root(root) / "thermal_faces_boxes"
    if not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be a positive integer, got {every!r}")
    if names is None:
        names = thermal_scene_names(root, participants)[::every]
    if limit is not None:
        names = names[:limit]
    scenes = []
    for stem in names:
        image_path = next((folder / "images").glob(f"{stem}.*"))
        box_path = folder / "boxes_yolo" / f"{stem}.txt"
        if not box_path.is_file():
            raise FileNotFoundError(f"no YOLO box file {str(box_path)!r} for {image_path.name}")
        thermal = _load_grey(image_path, upscale)
        height, width = thermal.shape
        try:
            normalised = parse_yolo_boxes(box_path.read_text())
        except ValueError as error:
            raise ValueError(f"{box_path}: {error}") from None
        boxes = np.clip(
            yolo_to_pixel_boxes(normalised, width, height), 0, [width, height, width, height]
        )
        # A box under one sensor pixel wide or high is an annotation slip (group1_7 has a
        # 0 × 1 px box), not a face: no detector could match it. Kept out, but on record.
        sizes = (boxes[:, 2:] - boxes[:, :2]) / upscale
        degenerate = np.any(sizes < 1.0, axis=1)
        meta = {"degenerate_boxes": boxes[degenerate].tolist()} if degenerate.any() else {}
        scenes.append(BoxedScene(stem, boxes[~degenerate], thermal=thermal, meta=meta))
    return scenes
