"""Training and validation windows for the face detector, from the real data in ../shared/data.

Every window is grey float32 in [0, 1], 150 rows × 130 columns, and a face window is the face
box (the head, forehead to chin, ear to ear) stretched to the whole window. Positives:

- ``faces_rgbt``: visible + thermal pairs of the Tufts face database, fused with
  ``kalman_fuse`` (the detector runs on fused frames), plus each camera alone (so ``detect``
  works with either image alone). Split by subject (the number before the first '-').
- ``thermal_faces_boxes``: thermal faces cut from the YOLO boxes of participants 1–4.
- ``faces_lfw`` (the middle 110 px of each photo), ``faces_web`` (near-square tight crops),
  scikit-image's ``lfw_subset`` faces.

Negatives: random crops at every scale of scenes without faces — VIFB (visible, infrared, fused),
the TNO fire sequence (visible, thermal, fused), scikit-image's sample images (the astronaut's
face region and the cameraman are left out) and ``lfw_subset``'s non-faces; context negatives
from photos of people whose faces are known (the faces_lfw photos and the training
participants' thermal scenes: shoulders, clothing, hair, parts of faces, windows that overlap
no face by IoU 0.45 or more); and hard negatives mined from false detections on both kinds of
image during training (see ``train.py``).

The split rules below are constants that the evaluation code imports, so a validation subject
or a held-out participant never reaches training.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from firebot.detection.boxes import THERMAL_BOX_CONTEXT
from firebot.detection.cnn import WINDOW_COLS, WINDOW_ROWS
from firebot.detection.windows import crop_to_window
from firebot.splits import (  # noqa: F401  (the split rules training applies)
    LFW_VAL_MODULUS,
    RGBT_VAL_MODULUS,
    THERMAL_HELDOUT_PARTICIPANTS,
    THERMAL_TRAIN_PARTICIPANTS,
    TNO_VAL_PARTS,
    VIFB_SCENES_WITH_FACES,
    VIFB_VAL_SCENES,
    default_data_root,
    is_rgbt_val_subject,
    is_thermal_train_file,
    rgbt_subject,
    thermal_participant,
)
from firebot.splits import data_root as _root

# ----------------------------------------------------------------------------- YOLO boxes

# One YOLO box: class, cx, cy, w, h. The malformed lines of thermal_faces_boxes run the class
# into the next number ("00.162500 ...") or two boxes into one line, so match the numbers
# (each normalised value has a "0." or "1." integer part) instead of splitting on whitespace.
_YOLO_BOX = re.compile(r"(\d+?)\s*([01]\.\d+)\s+([01]\.\d+)\s+([01]\.\d+)\s+([01]\.\d+)")


def parse_yolo_boxes(text: str) -> np.ndarray:
    """YOLO label text → (K, 4) float (cx, cy, w, h) normalised; malformed runs are recovered.

    Raises ValueError when some non-space text is left that is not part of a box.
    """
    boxes = []
    leftover = _YOLO_BOX.sub(lambda m: boxes.append(m.groups()) or " ", text)
    if leftover.strip():
        raise ValueError(f"YOLO label text has unparsed content {leftover.strip()[:60]!r}")
    out = np.array([[float(v) for v in b[1:]] for b in boxes], dtype=np.float64).reshape(-1, 4)
    return out


def yolo_to_pixel_boxes(boxes: np.ndarray, width: int, height: int) -> np.ndarray:
    """(K, 4) normalised cx cy w h → (K, 4) pixel x0 y0 x1 y1."""
    cx, cy, w, h = (boxes[:, i] for i in range(4))
    return np.stack(
        [(cx - w / 2) * width, (cy - h / 2) * height, (cx + w / 2) * width, (cy + h / 2) * height],
        axis=1,
    )


def load_thermal_boxes(root: str | os.PathLike | None = None) -> dict[str, np.ndarray]:
    """Every thermal_faces_boxes label file: stem → (K, 4) normalised (cx, cy, w, h)."""
    folder = _root(root) / "thermal_faces_boxes" / "boxes_yolo"
    return {p.stem: parse_yolo_boxes(p.read_text()) for p in sorted(folder.glob("*.txt"))}


# ----------------------------------------------------------------------------- noise


def salt_and_pepper(img: np.ndarray, density: float, rng=None) -> np.ndarray:
    """Return a copy with a fraction ``density`` of pixels set to 0 or 1 (half each).

    Works on any shape of float image in [0, 1] (a frame, or a stack of windows).
    """
    if not 0.0 <= float(density) <= 1.0:
        raise ValueError(f"salt-and-pepper density must be in [0, 1], got {density}")
    rng = np.random.default_rng(rng)
    img = np.asarray(img)
    out = np.array(
        img, dtype=np.float32 if not np.issubdtype(img.dtype, np.floating) else img.dtype
    )
    u = rng.random(img.shape)
    out[u < density / 2] = 0.0
    out[(u >= density / 2) & (u < density)] = 1.0
    return out


# ----------------------------------------------------------------------------- cropping


def random_scene_boxes(
    shape: tuple[int, int], n: int, rng, min_width: float = 24.0, exclude=None
) -> np.ndarray:
    """``n`` random window-shaped boxes (x0, y0, x1, y1) inside a frame of ``shape``, widths
    log-uniform from ``min_width`` to the largest that fits; none overlapping ``exclude``."""
    rows, cols = shape
    max_w = min(cols, rows * WINDOW_COLS / WINDOW_ROWS)
    if max_w < min_width:
        return np.zeros((0, 4))
    out = []
    tries = 0
    while len(out) < n and tries < n * 20:
        tries += 1
        w = float(np.exp(rng.uniform(np.log(min_width), np.log(max_w))))
        h = w * WINDOW_ROWS / WINDOW_COLS
        x0 = rng.uniform(0, cols - w)
        y0 = rng.uniform(0, rows - h)
        box = (x0, y0, x0 + w, y0 + h)
        if exclude is not None:
            ex0, ey0, ex1, ey1 = exclude
            if box[0] < ex1 and box[2] > ex0 and box[1] < ey1 and box[3] > ey0:
                continue
        out.append(box)
    return np.array(out).reshape(-1, 4)


# ----------------------------------------------------------------------------- sources


def _grey(path: Path) -> np.ndarray:
    from firebot.imageio import load_image, to_grey_float

    return to_grey_float(load_image(path), name=str(path))


def _fuse(visible: np.ndarray, thermal: np.ndarray) -> np.ndarray:
    from firebot.fusion.kalman import kalman_fuse

    return kalman_fuse(visible, thermal)


def rgbt_pairs(
    root=None, split: str = "train", limit: int | None = None
) -> list[tuple[Path, Path]]:
    """(visible, thermal) paths of faces_rgbt pairs whose subject is in ``split``."""
    _check_split(split)
    base = _root(root) / "faces_rgbt"
    pairs = []
    for vis in sorted((base / "visible").glob("*.jpg")):
        th = base / "thermal" / vis.name
        if not th.exists():
            continue
        if is_rgbt_val_subject(rgbt_subject(vis.name)) == (split == "val"):
            pairs.append((vis, th))
    return pairs[:limit] if limit is not None else pairs


def _check_split(split: str) -> None:
    if split not in ("train", "val"):
        raise ValueError(f"split must be 'train' or 'val', got {split!r}")


def rgbt_face_windows(
    root=None, split: str = "train", modes=("fused", "visible", "thermal"), limit: int | None = None
):
    """faces_rgbt windows (whole crop = face box) for ``split``; list of (window, source)."""
    from firebot.imageio import load_image, to_grey_float

    out = []
    for vis_path, th_path in rgbt_pairs(root, split, limit):
        vis, th = load_image(vis_path), load_image(th_path)
        h, w = vis.shape[:2]
        if th.shape[:2] != (h, w):
            continue
        box = (0, 0, w, h)
        if "fused" in modes:
            out.append((crop_to_window(_fuse(vis, th), box), "rgbt_fused"))
        if "visible" in modes:
            out.append((crop_to_window(to_grey_float(vis), box), "rgbt_visible"))
        if "thermal" in modes:
            out.append((crop_to_window(to_grey_float(th), box), "rgbt_thermal"))
    return out


def _thermal_split_faces(root, split: str, min_size: float):
    """(grey scene, YOLO face box in pixels) for every thermal_faces_boxes face of ``split``
    (train: participants 1–4; val: 5–6) at least ``min_size`` px on its shorter side."""
    _check_split(split)
    base = _root(root) / "thermal_faces_boxes"
    for stem, boxes in load_thermal_boxes(root).items():
        part = thermal_participant(stem)
        if split == "train" and not is_thermal_train_file(stem):
            continue
        if split == "val" and (not part.isdigit() or int(part) not in THERMAL_HELDOUT_PARTICIPANTS):
            continue
        img_path = base / "images" / f"{stem}.jpeg"
        if not img_path.exists() or len(boxes) == 0:
            continue
        grey = _grey(img_path)
        for x0, y0, x1, y1 in yolo_to_pixel_boxes(boxes, grey.shape[1], grey.shape[0]):
            if min(x1 - x0, y1 - y0) >= min_size:
                yield grey, (x0, y0, x1, y1)


def thermal_box_face_windows(root=None, split: str = "train", min_size: float = 6.0):
    """Thermal faces cut from thermal_faces_boxes (train: participants 1–4; val: 5–6)."""
    out = []
    for grey, (x0, y0, x1, y1) in _thermal_split_faces(root, split, min_size):
        # The YOLO boxes hug the skin; the window convention is the whole head (as in the
        # faces_rgbt crops), so widen each box by THERMAL_BOX_CONTEXT about its centre.
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        hw, hh = (x1 - x0) / 2 * THERMAL_BOX_CONTEXT, (y1 - y0) / 2 * THERMAL_BOX_CONTEXT
        out.append((crop_to_window(grey, (cx - hw, cy - hh, cx + hw, cy + hh)), "thermal_boxes"))
    return out


def lfw_face_windows(root=None, split: str = "train", limit: int | None = None):
    """faces_lfw: the middle 110 px (the face) of each 180×180 photo."""
    files = lfw_files(root, split, limit)
    return [(crop_to_window(g, lfw_face_box(g.shape)), "lfw") for g in map(_grey, files)]


def lfw_files(root=None, split: str = "train", limit: int | None = None) -> list[Path]:
    """faces_lfw photos of ``split`` (sorted; every LFW_VAL_MODULUS-th is validation)."""
    _check_split(split)
    files = sorted((_root(root) / "faces_lfw").glob("*.jpg"))
    files = [f for i, f in enumerate(files) if (i % LFW_VAL_MODULUS == 0) == (split == "val")]
    return files[:limit] if limit is not None else files


def lfw_face_box(shape: tuple[int, int]) -> tuple[float, float, float, float]:
    """The face window (x0, y0, x1, y1) of a faces_lfw photo: its middle 110 px (of 180),
    a little below the centre, stretched to the window's 130:150 shape."""
    c_r, c_c = shape[0] / 2 + 4, shape[1] / 2
    half = 55 * shape[1] / 180
    return (c_c - half, c_r - half * 1.1, c_c + half, c_r + half * 1.05)


def _iou_with(box, faces: np.ndarray) -> float:
    """Largest IoU of one box (x0, y0, x1, y1) with the rows of ``faces`` (K, 4)."""
    from firebot.detection.boxes import box_iou

    if len(faces) == 0:
        return 0.0
    return float(box_iou(np.asarray(box, np.float64)[None], faces).max())


CONTEXT_NEGATIVE_MAX_IOU = 0.45
"""A window counts as a non-face when its IoU with every face window is below this. 0.45:
a window 1.5× the face about the same centre (IoU 0.44) is a non-face, so the network learns
to frame the face rather than the head and shoulders; augmented positives keep IoU ≥ ~0.75."""


def context_negative_boxes(
    shape: tuple[int, int], faces: np.ndarray, n: int, rng, min_width: float = 16.0
) -> np.ndarray:
    """``n`` random window-shaped boxes of a photo with people whose IoU with every face
    window in ``faces`` (K, 4) is below CONTEXT_NEGATIVE_MAX_IOU: shoulders, clothing, hair,
    parts of a face, background — what a face detector must learn to reject in real photos."""
    out = []
    for box in random_scene_boxes(shape, 4 * n, rng, min_width=min_width):
        if _iou_with(box, faces) < CONTEXT_NEGATIVE_MAX_IOU:
            out.append(box)
            if len(out) == n:
                break
    return np.array(out).reshape(-1, 4)


def thermal_train_scenes(
    root=None, limit: int | None = None
) -> list[tuple[np.ndarray, str, np.ndarray]]:
    """Training participants' thermal scenes: (grey image, name, face windows (K, 4) pixels,
    the YOLO boxes widened by THERMAL_BOX_CONTEXT as for the positives)."""
    base = _root(root) / "thermal_faces_boxes"
    out = []
    for stem, boxes in load_thermal_boxes(root).items():
        img_path = base / "images" / f"{stem}.jpeg"
        if not is_thermal_train_file(stem) or not img_path.exists():
            continue
        if limit is not None and len(out) >= limit:
            break
        grey = _grey(img_path)
        px = yolo_to_pixel_boxes(boxes, grey.shape[1], grey.shape[0])
        centre, half = (px[:, :2] + px[:, 2:]) / 2, (px[:, 2:] - px[:, :2]) / 2
        half = half * THERMAL_BOX_CONTEXT
        faces = np.concatenate([centre - half, centre + half], axis=1)
        out.append((grey, f"thermal/{stem}", faces))
    return out


def people_photos(
    root=None,
    lfw_limit: int | None = None,
    thermal_limit: int | None = None,
    mosaic_limit: int | None = None,
) -> list[tuple[np.ndarray, str, np.ndarray]]:
    """Training photos with people whose faces are known: (grey image, name, face windows).

    The first ``lfw_limit`` faces_lfw training photos (one face each, ``lfw_face_box``), group
    pictures made of all of them in a fixed shuffled order (``lfw_mosaics``, at most
    ``mosaic_limit``) and the training participants' thermal scenes. Their non-face windows
    are the context negatives and the second mining ground of ``train.py``.
    """
    files = lfw_files(root, "train")
    single = files[:lfw_limit] if lfw_limit is not None else files
    out = []
    for f in single:
        g = _grey(f)
        out.append((g, f"lfw/{f.stem}", np.array([lfw_face_box(g.shape)])))
    shuffled = [files[i] for i in np.random.default_rng(len(files)).permutation(len(files))]
    if mosaic_limit is not None:
        shuffled = shuffled[: mosaic_limit * 16]  # enough photos for the biggest grid
    mosaics = lfw_mosaics(shuffled, np.random.default_rng(len(files)))[:mosaic_limit]
    return out + mosaics + thermal_train_scenes(root, thermal_limit)


MOSAIC_SIDE = 360
"""Side in pixels of a ``lfw_mosaics`` picture."""


def lfw_mosaics(
    files: list[Path], rng, grids=(2, 3, 4)
) -> list[tuple[np.ndarray, str, np.ndarray]]:
    """Group pictures made of faces_lfw photos: each a g×g grid (g from ``grids``) of photos
    shrunk to MOSAIC_SIDE / g pixels; (grey image, name, the g² face windows (K, 4)).

    Real group photos put many small faces, with their shoulders and clothing, inside a
    window a detector also scores; a single 180×180 LFW photo has no window much bigger than
    its face, so these pictures are where windows that hold a face too small (or several
    people) become negatives."""
    import cv2

    out = []
    i = 0
    while i < len(files):
        g = int(grids[len(out) % len(grids)])
        tiles = files[i : i + g * g]
        i += g * g
        if len(tiles) < g * g:
            break
        side = MOSAIC_SIDE // g
        canvas = np.zeros((side * g, side * g), np.float32)
        faces = []
        for k, f in enumerate(tiles):
            r, c = divmod(k, g)
            photo = _grey(f)
            small = cv2.resize(photo, (side, side), interpolation=cv2.INTER_AREA)
            canvas[r * side : (r + 1) * side, c * side : (c + 1) * side] = small
            x0, y0, x1, y1 = lfw_face_box(photo.shape)
            k_s = side / photo.shape[1]
            faces.append(
                (c * side + x0 * k_s, r * side + y0 * k_s, c * side + x1 * k_s, r * side + y1 * k_s)
            )
        out.append((canvas, f"mosaic/{tiles[0].stem}", np.array(faces)))
    order = rng.permutation(len(out))
    return [out[j] for j in order]


def context_negative_windows(
    root=None, per_photo: int = 2, rng=None, lfw_limit=None, thermal_limit=None
):
    """``per_photo`` context negatives (see ``context_negative_boxes``) from every photo of
    ``people_photos``; list of (window, source)."""
    rng = np.random.default_rng(rng)
    out = []
    for img, name, faces in people_photos(root, lfw_limit, thermal_limit, thermal_limit):
        # The 160×120 thermal faces are 6–60 px wide: smaller windows than in the photos.
        min_width = 10.0 if name.startswith("thermal/") else 20.0
        for box in context_negative_boxes(img.shape, faces, per_photo, rng, min_width):
            out.append((crop_to_window(img, box), name.split("/")[0] + "_context"))
    return out


def web_face_windows(root=None, limit: int | None = None):
    """faces_web: near-square images only (tight face crops; the full-body ones are tall)."""
    from PIL import Image

    files = sorted((_root(root) / "faces_web").glob("*.jpg"))
    out = []
    for f in files:
        with Image.open(f) as im:
            w, h = im.size
        if not 0.8 <= w / h <= 1.2 or min(w, h) < 48:
            continue
        g = _grey(f)
        out.append((crop_to_window(g, (0, 0, g.shape[1], g.shape[0])), "web"))
        if limit is not None and len(out) >= limit:
            break
    return out


def skimage_lfw_subset():
    """scikit-image's lfw_subset: (faces, non-faces) 25×25 upscaled to windows."""
    from skimage import data as skdata

    arr = skdata.lfw_subset().astype(np.float32)  # (200, 25, 25): 100 faces then 100 non-faces
    wins = [crop_to_window(a, (0, 0, 25, 25)) for a in arr]
    return wins[:100], wins[100:]


# skimage sample images without human faces; the astronaut's face box is cut out.
_SKIMAGE_SCENES = (
    "astronaut",
    "brick",
    "coffee",
    "chelsea",
    "coins",
    "grass",
    "gravel",
    "horse",
    "hubble_deep_field",
    "immunohistochemistry",
    "moon",
    "page",
    "rocket",
    "text",
    "clock",
    "retina",
    "colorwheel",
    "logo",
    "cell",
    "microaneurysms",
    "checkerboard",
)
_ASTRONAUT_FACE = (150, 0, 340, 270)  # x0, y0, x1, y1 of her head (512×512 image)


def scene_images(
    root=None, split: str = "train", limit: int | None = None
) -> list[tuple[np.ndarray, str, tuple | None]]:
    """Face-free scenes (grey float32) for negatives: (image, name, exclusion box or None)."""
    from skimage import data as skdata

    from firebot.imageio import load_image, to_grey_float

    _check_split(split)
    base = _root(root)
    out = []
    for vis in sorted((base / "vifb" / "visible").glob("*.jpg")):
        if (vis.stem in VIFB_VAL_SCENES) != (split == "val") or vis.stem in VIFB_SCENES_WITH_FACES:
            continue
        if limit is not None and len(out) >= limit:
            return out[:limit]
        ir = base / "vifb" / "infrared" / vis.name
        v, t = load_image(vis), load_image(ir)
        out.append((to_grey_float(v), f"vifb/{vis.stem}/visible", None))
        out.append((to_grey_float(t), f"vifb/{vis.stem}/infrared", None))
        if v.shape[:2] == t.shape[:2]:
            out.append((_fuse(v, t), f"vifb/{vis.stem}/fused", None))
    for part in sorted((base / "tno_fire_sequence").glob("part_*")):
        if (part.name in TNO_VAL_PARTS) != (split == "val"):
            continue
        vis_files = sorted((part / "visible").glob("*.png"))
        th_files = sorted((part / "thermal").glob("*.png"))
        # Consecutive frames are near duplicates: every 3rd frame is enough.
        for vf, tf in list(zip(vis_files, th_files, strict=False))[::3]:
            if limit is not None and len(out) >= limit:
                return out[:limit]
            v, t = load_image(vf), load_image(tf)
            out.append((to_grey_float(v), f"tno/{part.name}/{vf.stem}", None))
            out.append((to_grey_float(t), f"tno/{part.name}/{tf.stem}", None))
            if v.shape[:2] == t.shape[:2]:
                out.append((_fuse(v, t), f"tno/{part.name}/{vf.stem}/fused", None))
    if split == "train":
        for name in _SKIMAGE_SCENES:
            if limit is not None and len(out) >= limit:
                return out[:limit]
            try:
                img = getattr(skdata, name)()
            except Exception:  # noqa: BLE001 - an image that needs a download is simply skipped
                continue
            img = np.asarray(img)
            if img.ndim == 3 and img.shape[2] == 4:
                img = img[:, :, :3]
            if img.dtype == np.bool_:
                img = img.astype(np.uint8) * 255
            if np.issubdtype(img.dtype, np.floating):
                img = np.clip(img, 0, 1)
            exclude = _ASTRONAUT_FACE if name == "astronaut" else None
            out.append((to_grey_float(img), f"skimage/{name}", exclude))
    return out


def negative_windows(
    root=None, split: str = "train", n: int = 4000, rng=None, min_width=24.0, scene_limit=None
):
    """``n`` random window crops from the face-free scenes of ``split`` (every scale)."""
    rng = np.random.default_rng(rng)
    scenes = scene_images(root, split, scene_limit)
    per = int(np.ceil(n / max(len(scenes), 1)))
    out = []
    for img, name, exclude in scenes:
        for box in random_scene_boxes(img.shape, per, rng, min_width=min_width, exclude=exclude):
            out.append((crop_to_window(img, box), name.split("/")[0]))
    order = rng.permutation(len(out))[:n]
    return [out[i] for i in order]


# ----------------------------------------------------------------------------- window sets


@dataclass
class WindowSet:
    """Windows (N, 150, 130) uint8 (to keep memory low; /255 gives the float window), labels."""

    windows: np.ndarray
    labels: np.ndarray
    sources: np.ndarray

    def float_windows(self) -> np.ndarray:
        return self.windows.astype(np.float32) / np.float32(255.0)


def _to_u8(w: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(w * 255.0), 0, 255).astype(np.uint8)


def build_window_set(
    split: str = "train",
    root=None,
    n_negatives: int | None = None,
    lfw_limit: int | None = None,
    web_limit: int | None = None,
    seed: int = 0,
    rgbt_modes=("fused", "visible", "thermal"),
    include_extra_faces: bool | None = None,
    rgbt_limit: int | None = None,
    scene_limit: int | None = None,
    context_per_photo: int = 0,
) -> WindowSet:
    """The positives and negatives of ``split`` (see the module doc) as a WindowSet.

    Validation (``split="val"``) positives are the validation subjects' faces_rgbt windows only
    (fused, visible and thermal), negatives the held-out scenes' crops, as many as positives,
    unless ``n_negatives`` is given. ``context_per_photo`` > 0 adds that many context
    negatives per training photo with people (``context_negative_windows``).
    """
    _check_split(split)
    rng = np.random.default_rng(seed)
    extra = (split == "train") if include_extra_faces is None else include_extra_faces
    pos = rgbt_face_windows(root, split, rgbt_modes, limit=rgbt_limit)
    if extra:
        pos += thermal_box_face_windows(root, split)
        pos += lfw_face_windows(root, split, limit=lfw_limit)
        if split == "train":
            pos += web_face_windows(root, limit=web_limit)
            faces, _ = skimage_lfw_subset()
            pos += [(w, "skimage_lfw") for w in faces]
    if n_negatives is None:
        n_negatives = len(pos) if split == "val" else 2 * len(pos)
    neg = negative_windows(root, split, n_negatives, rng, scene_limit=scene_limit)
    if split == "train":
        _, nonfaces = skimage_lfw_subset()
        neg += [(w, "skimage_lfw_nonface") for w in nonfaces]
        if context_per_photo > 0:
            neg += context_negative_windows(
                root, context_per_photo, rng, lfw_limit, thermal_limit=scene_limit
            )
    windows = (
        np.stack([_to_u8(w) for w, _ in pos + neg])
        if pos or neg
        else np.zeros((0, WINDOW_ROWS, WINDOW_COLS), np.uint8)
    )
    labels = np.array([1] * len(pos) + [0] * len(neg), dtype=np.int64)
    sources = np.array([s for _, s in pos + neg])
    return WindowSet(windows, labels, sources)


def load_face_windows(
    split: str = "val",
    root=None,
    n_negatives: int | None = None,
    noise_density: float = 0.0,
    seed: int = 0,
    **kwargs,
) -> tuple[np.ndarray, np.ndarray]:
    """(windows (N, 150, 130) float32 [0, 1], labels (N,) int64: 1 = face) of ``split``.

    ``noise_density`` > 0 adds salt-and-pepper noise (seeded by ``seed``). Other keywords go to
    ``build_window_set`` (e.g. ``lfw_limit``, ``rgbt_modes``).
    """
    ws = build_window_set(split, root, n_negatives=n_negatives, seed=seed, **kwargs)
    windows = ws.float_windows()
    if noise_density > 0:
        windows = salt_and_pepper(windows, noise_density, np.random.default_rng(seed + 1))
    return windows, ws.labels


# ----------------------------------------------------------------------------- augmentation


@dataclass
class AugmentConfig:
    """Training-time augmentation of windows (all seeded by the trainer's rng)."""

    flip: float = 0.5
    """Probability of a left-right flip."""
    max_shift: float = 0.06
    """Largest shift, as a fraction of the window side."""
    scale_range: tuple[float, float] = (0.92, 1.08)
    """Zoom factor range."""
    contrast_range: tuple[float, float] = (0.6, 1.4)
    """Contrast gain range (about the window mean)."""
    brightness: float = 0.15
    """Largest brightness offset."""
    invert: float = 0.1
    """Probability of inverting grey levels (thermal palettes: white-hot / black-hot)."""
    sensor_noise_std: float = 0.04
    """Largest Gaussian sensor noise standard deviation."""
    salt_pepper_prob: float = 0.5
    """Probability that a window gets salt-and-pepper noise."""
    salt_pepper_max: float = 0.45
    """Largest salt-and-pepper density (uniform from 0)."""


def augment_windows(windows_u8: np.ndarray, rng, config: AugmentConfig | None = None) -> np.ndarray:
    """Random flips, shifts, zoom, contrast, brightness, inversion, Gaussian and
    salt-and-pepper noise on a batch of uint8 windows → float32 [0, 1]."""
    import cv2

    cfg = config or AugmentConfig()
    n, rows, cols = windows_u8.shape
    out = np.empty((n, rows, cols), np.float32)
    scale = rng.uniform(*cfg.scale_range, n)
    shift = rng.uniform(-cfg.max_shift, cfg.max_shift, (n, 2)) * (cols, rows)
    flip = rng.random(n) < cfg.flip
    for i in range(n):
        s = scale[i]
        sx = -s if flip[i] else s
        # Zoom about the centre, flip, then shift.
        M = np.array(
            [
                [sx, 0, cols / 2 - sx * cols / 2 + shift[i, 0]],
                [0, s, rows / 2 - s * rows / 2 + shift[i, 1]],
            ]
        )
        out[i] = cv2.warpAffine(
            windows_u8[i], M, (cols, rows), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
    out /= 255.0
    mean = out.mean(axis=(1, 2), keepdims=True)
    gain = rng.uniform(*cfg.contrast_range, (n, 1, 1)).astype(np.float32)
    offset = rng.uniform(-cfg.brightness, cfg.brightness, (n, 1, 1)).astype(np.float32)
    out = (out - mean) * gain + mean + offset
    inv = rng.random(n) < cfg.invert
    out[inv] = 1.0 - out[inv]
    noise_std = rng.uniform(0, cfg.sensor_noise_std, (n, 1, 1)).astype(np.float32)
    out += noise_std * rng.standard_normal(out.shape, dtype=np.float32)
    np.clip(out, 0.0, 1.0, out=out)
    sp = np.flatnonzero(rng.random(n) < cfg.salt_pepper_prob)
    if len(sp):
        dens = rng.uniform(0, cfg.salt_pepper_max, len(sp))
        u = rng.random((len(sp), rows, cols), dtype=np.float32)
        d = dens[:, None, None].astype(np.float32)
        block = out[sp]
        block[u < d / 2] = 0.0
        block[(u >= d / 2) & (u < d)] = 1.0
        out[sp] = block
    return out


# ----------------------------------------------------------------------------- thermal recipe


def _is_thermal_scene(name: str) -> bool:
    """A ``scene_images`` name of a thermal image (VIFB infrared, TNO ``RAD`` frames)."""
    return name.endswith("/infrared") or name.split("/")[-1].startswith("RAD")


def thermal_jittered_face_windows(root=None, split: str = "train", copies: int = 4, rng=None):
    """``copies`` windows per thermal_faces_boxes face of ``split``, each cut from the scene
    with its size × 0.85–1.15 and its centre up to 10 % of it off: real surroundings at the
    edges, where the trainer's own shifts repeat the border."""
    rng = np.random.default_rng(rng)
    out = []
    for grey, (x0, y0, x1, y1) in _thermal_split_faces(root, split, 6.0):
        centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        half = np.array([x1 - x0, y1 - y0]) / 2 * THERMAL_BOX_CONTEXT
        for _ in range(copies):
            c = centre + rng.uniform(-0.1, 0.1, 2) * 2 * half
            h = half * rng.uniform(0.85, 1.15)
            out.append((crop_to_window(grey, (*(c - h), *(c + h))), "thermal_boxes_jitter"))
    return out


def rgbt_thermal_small_windows(root=None, split: str = "train", rng=None):
    """faces_rgbt thermal crops at the thermal scenes' scale: each crop shrunk to a face
    10–28 px wide (the Lepton's 160×120 faces) and stretched back to a window, so the
    classifier sees the blur of a small thermal face."""
    import cv2

    from firebot.imageio import load_image, to_grey_float

    rng = np.random.default_rng(rng)
    out = []
    for _vis_path, th_path in rgbt_pairs(root, split):
        th = to_grey_float(load_image(th_path))
        side = int(rng.integers(10, 29))
        small = cv2.resize(th, (side, side), interpolation=cv2.INTER_AREA)
        out.append((crop_to_window(small, (0, 0, side, side)), "rgbt_thermal_small"))
    return out


def thermal_scene_negative_windows(
    root=None, split: str = "train", n: int = 4000, rng=None, scene_limit=None
):
    """``n`` random window crops of the face-free thermal scenes of ``split`` (VIFB infrared,
    TNO thermal frames), every scale from 16 px."""
    rng = np.random.default_rng(rng)
    scenes = [s for s in scene_images(root, split, scene_limit) if _is_thermal_scene(s[1])]
    per = int(np.ceil(n / max(len(scenes), 1)))
    out = []
    for img, name, _exclude in scenes:
        for box in random_scene_boxes(img.shape, per, rng, min_width=16.0):
            out.append((crop_to_window(img, box), name.split("/")[0] + "_thermal"))
    order = rng.permutation(len(out))[:n]
    return [out[i] for i in order]


def build_thermal_window_set(
    split: str = "train",
    root=None,
    seed: int = 0,
    n_negatives: int = 6000,
    context_per_scene: int = 12,
    jitter_copies: int = 4,
    scene_limit: int | None = None,
) -> WindowSet:
    """Windows of the thermal recipe (``firebot detector train --recipe thermal``).

    Train positives: the thermal_faces_boxes faces of participants 1–4 (as in the default
    recipe, plus ``jitter_copies`` jittered cuts of each), the faces_rgbt thermal crops of the
    training subjects, and the same crops shrunk to the Lepton's face sizes. Train negatives:
    crops of the face-free thermal scenes and ``context_per_scene`` context negatives (IoU
    < 0.45 with every face: radiators, appliances, bodies, parts of faces) from each training
    participant's scene. Validation: the validation subjects' faces_rgbt thermal crops and
    participants 5–6's faces against crops of the held-out thermal scenes, as many.
    """
    _check_split(split)
    rng = np.random.default_rng(seed)
    pos = rgbt_face_windows(root, split, ("thermal",))
    pos += thermal_box_face_windows(root, split)
    if split == "train":
        pos += thermal_jittered_face_windows(root, split, jitter_copies, rng)
        pos += rgbt_thermal_small_windows(root, split, rng)
        neg = thermal_scene_negative_windows(root, split, n_negatives, rng, scene_limit)
        for img, _name, faces in thermal_train_scenes(root, scene_limit):
            for box in context_negative_boxes(img.shape, faces, context_per_scene, rng, 10.0):
                neg.append((crop_to_window(img, box), "thermal_context"))
    else:
        neg = thermal_scene_negative_windows(root, split, len(pos), rng)
    windows = np.stack([_to_u8(w) for w, _ in pos + neg])
    labels = np.array([1] * len(pos) + [0] * len(neg), dtype=np.int64)
    sources = np.array([s for _, s in pos + neg])
    return WindowSet(windows, labels, sources)
