"""Dataset (c): composite scenes with known face boxes, visible and thermal registered.

Registered visible/thermal face pairs of the detector's *validation* subjects (Tufts
``faces_rgbt``, 128×128 crops) are pasted into registered scene pairs (VIFB and the TNO fire
sequence) that data.py keeps out of training (``VIFB_VAL_SCENES``, ``TNO_VAL_PARTS``): the visible crop into the visible scene, the thermal crop into the thermal scene, at
the same random place and size, so the pair stays registered. Edges are blended with a linear
alpha ramp, so a detector cannot find faces by their rectangular seams. Everything random comes
from one ``numpy.random.Generator`` seeded by ``seed``: same seed, same scenes.

Ground truth. A Tufts crop holds the head with hair and a margin; the face proper fills about
its central 85 % (``CompositeConfig.gt_box_fraction``). The ground-truth box is that central
square. The choice matters at IoU 0.5 because conventions differ: the CNN is trained with the
whole crop as its face window (its box is crop-wide and 150/130 as tall: IoU 0.63 with this
box when perfectly placed), OpenCV's Haar box is tighter (median side 0.77 of the crop on the
validation crops: IoU 0.82). Both count as hits when well placed; neither is favoured much.
The evaluation also reports AP at IoU 0.3, which is insensitive to the convention.

The scenes' own people stay in the scenes: most are far below the 40 px the detectors search,
but a face a detector finds there counts against it, the same for every method. The one
background with a face big enough to find (VIFB labMan) is not used.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from firebot.detection.evaluation.datasets import BoxedScene, _load_grey, shared_data_root
from firebot.detection.training.data import (
    TNO_VAL_PARTS,
    VIFB_SCENES_WITH_FACES,
    VIFB_VAL_SCENES,
    rgbt_pairs,
)


@dataclass
class CompositeConfig:
    """How composite scenes are drawn."""

    n_scenes: int = 60
    """Number of composite scenes (each background pair used at most once while enough)."""
    faces_min: int = 1
    """Fewest faces pasted into one scene."""
    faces_max: int = 3
    """Most faces pasted into one scene."""
    paste_size_min: int = 50
    """Smallest side of a pasted face crop in pixels (face box 40 px: the CNN's smallest)."""
    paste_size_max: int = 200
    """Largest side of a pasted face crop in pixels."""
    gt_box_fraction: float = 0.85
    """Side of the ground-truth face box as a fraction of the pasted crop (centred)."""
    feather_fraction: float = 0.12
    """Width of the blended border as a fraction of the pasted side."""
    max_placement_tries: int = 100
    """Random placements tried per face before the scene gets fewer faces."""

    def __post_init__(self):
        if not 1 <= self.faces_min <= self.faces_max:
            raise ValueError(
                f"need 1 <= faces_min <= faces_max, got {self.faces_min}, {self.faces_max}"
            )
        if not 8 <= self.paste_size_min <= self.paste_size_max:
            raise ValueError(
                f"need 8 <= paste_size_min <= paste_size_max, got {self.paste_size_min}, "
                f"{self.paste_size_max}"
            )
        if not 0 < self.gt_box_fraction <= 1:
            raise ValueError(f"gt_box_fraction must be in (0, 1], got {self.gt_box_fraction}")
        if not 0 <= self.feather_fraction < 0.5:
            raise ValueError(f"feather_fraction must be in [0, 0.5), got {self.feather_fraction}")
        if self.n_scenes < 1:
            raise ValueError(f"n_scenes must be >= 1, got {self.n_scenes}")


@dataclass
class ImagePair:
    """A registered grey visible/thermal pair (float32 [0, 1], same shape)."""

    name: str
    visible: np.ndarray
    thermal: np.ndarray

    def __post_init__(self):
        if self.visible.shape != self.thermal.shape or self.visible.ndim != 2:
            raise ValueError(
                f"pair {self.name!r}: visible {self.visible.shape} and thermal "
                f"{self.thermal.shape} must be the same (H, W)"
            )


def load_face_pairs(
    root: str | os.PathLike | None = None, limit: int | None = None
) -> list[ImagePair]:
    """The faces_rgbt visible/thermal crop pairs of the validation subjects (data.py's split)."""
    pairs = rgbt_pairs(root, "val")
    if limit is not None:
        pairs = pairs[:limit]
    if not pairs:
        raise ValueError("no faces_rgbt validation pairs found")
    return [ImagePair(v.stem, _load_grey(v), _load_grey(t)) for v, t in pairs]


def heldout_scene_names(root: str | os.PathLike | None = None) -> list[str]:
    """Scene pairs kept out of the detector's training negatives (data.py's constants).

    Scenes with a real, unlabelled face (``VIFB_SCENES_WITH_FACES``: labMan) are left out: a
    detector finding that face would be counted wrong.
    """
    names = []
    for name, _v, _t in scene_pair_paths(root):
        source, *rest = name.split("/")
        if source == "vifb" and rest[0] in VIFB_SCENES_WITH_FACES:
            continue
        if (source == "vifb" and rest[0] in VIFB_VAL_SCENES) or (
            source == "tno" and rest[0] in TNO_VAL_PARTS
        ):
            names.append(name)
    return names


def scene_pair_paths(root: str | os.PathLike | None = None) -> list[tuple[str, Path, Path]]:
    """(name, visible path, thermal path) of every VIFB and TNO fire-sequence pair."""
    data = shared_data_root(root)
    found = []
    vifb = data / "vifb"
    for visible in sorted((vifb / "visible").glob("*.jpg")):
        found.append((f"vifb/{visible.stem}", visible, vifb / "infrared" / visible.name))
    for part in sorted((data / "tno_fire_sequence").glob("part_*")):
        for visible in sorted((part / "visible").glob("DHV*.png")):
            thermal = part / "thermal" / visible.name.replace("DHV", "RAD", 1)
            found.append((f"tno/{part.name}/{visible.stem[3:]}", visible, thermal))
    for name, _visible, thermal in found:
        if not thermal.is_file():
            raise FileNotFoundError(f"scene {name}: thermal image {str(thermal)!r} missing")
    return found


def load_scene_pairs(
    names: Sequence[str] | None = None, root: str | os.PathLike | None = None
) -> list[ImagePair]:
    """Scene pairs by name (see :func:`scene_pair_paths`); the held-out ones when None."""
    paths = scene_pair_paths(root)
    names = heldout_scene_names(root) if names is None else names
    by_name = {name: (v, t) for name, v, t in paths}
    missing = [n for n in names if n not in by_name]
    if missing:
        raise ValueError(f"unknown scene pair(s) {missing[:5]}; see scene_pair_paths()")
    paths = [(n, *by_name[n]) for n in names]
    return [ImagePair(name, _load_grey(v), _load_grey(t)) for name, v, t in paths]


def _resize(image: np.ndarray, side: int) -> np.ndarray:
    from skimage.transform import resize

    return resize(image, (side, side), order=1, anti_aliasing=side < image.shape[0]).astype(
        np.float32
    )


def feather_mask(side: int, feather: float) -> np.ndarray:
    """(side, side) alpha: 1 inside, falling linearly to 0 over ``feather`` px at the edges."""
    centres = np.arange(side, dtype=np.float32) + 0.5
    to_edge = np.minimum(centres, side - centres)  # distance of each pixel centre to the border
    if feather <= 0:
        return np.ones((side, side), np.float32)
    ramp = np.clip(to_edge / feather, 0.0, 1.0)
    return np.minimum(ramp[:, None], ramp[None, :]).astype(np.float32)


def paste_face(
    scene: ImagePair, face: ImagePair, x0: int, y0: int, side: int, feather_fraction: float
) -> tuple[np.ndarray, np.ndarray]:
    """Blend ``face`` (resized to side × side) into both images of ``scene`` at (x0, y0)."""
    alpha = feather_mask(side, feather_fraction * side)
    visible, thermal = scene.visible.copy(), scene.thermal.copy()
    rows, cols = slice(y0, y0 + side), slice(x0, x0 + side)
    for target, source in ((visible, face.visible), (thermal, face.thermal)):
        target[rows, cols] = alpha * _resize(source, side) + (1 - alpha) * target[rows, cols]
    return visible, thermal


def _overlaps(box: np.ndarray, others: list[np.ndarray]) -> bool:
    return any(box[0] < o[2] and o[0] < box[2] and box[1] < o[3] and o[1] < box[3] for o in others)


def make_composite_scenes(
    faces: Sequence[ImagePair],
    scenes: Sequence[ImagePair],
    config: CompositeConfig | None = None,
    seed: int = 0,
) -> list[BoxedScene]:
    """Draw ``config.n_scenes`` composite scenes; deterministic for a given ``seed``."""
    config = config or CompositeConfig()
    if not faces:
        raise ValueError("no face pairs to paste")
    if not scenes:
        raise ValueError("no scene pairs to paste into")
    rng = np.random.default_rng(seed)
    # Every background once before any repeats (a random order per pass).
    order = np.concatenate(
        [rng.permutation(len(scenes)) for _ in range(-(-config.n_scenes // len(scenes)))]
    )[: config.n_scenes]
    out = []
    for index, scene_index in enumerate(order):
        scene = scenes[int(scene_index)]
        height, width = scene.visible.shape
        max_side = min(config.paste_size_max, height, width)
        if max_side < config.paste_size_min:
            raise ValueError(
                f"scene {scene.name!r} ({height}×{width}) is smaller than a "
                f"{config.paste_size_min} px face"
            )
        visible, thermal = scene.visible, scene.thermal
        pasted: list[np.ndarray] = []
        face_names = []
        gt = []
        for _ in range(int(rng.integers(config.faces_min, config.faces_max + 1))):
            face = faces[int(rng.integers(len(faces)))]
            for _try in range(config.max_placement_tries):
                side = int(rng.integers(config.paste_size_min, max_side + 1))
                x0 = int(rng.integers(0, width - side + 1))
                y0 = int(rng.integers(0, height - side + 1))
                box = np.array([x0, y0, x0 + side, y0 + side], np.float64)
                if not _overlaps(box, pasted):
                    break
            else:
                continue  # no free place left for this face
            visible, thermal = paste_face(
                ImagePair(scene.name, visible, thermal),
                face,
                x0,
                y0,
                side,
                config.feather_fraction,
            )
            pasted.append(box)
            face_names.append(face.name)
            margin = side * (1 - config.gt_box_fraction) / 2
            gt.append([x0 + margin, y0 + margin, x0 + side - margin, y0 + side - margin])
        out.append(
            BoxedScene(
                f"composite_{index:03d}_{scene.name.replace('/', '_')}",
                np.array(gt).reshape(-1, 4),
                visible=np.clip(visible, 0, 1).astype(np.float32),
                thermal=np.clip(thermal, 0, 1).astype(np.float32),
                meta={
                    "background": scene.name,
                    "faces": face_names,
                    "pasted_boxes": [b.tolist() for b in pasted],
                },
            )
        )
    return out
