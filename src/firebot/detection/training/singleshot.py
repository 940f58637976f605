"""Training the single-shot thermal detector (``cnn.CentreNet``) on the thermal scenes' boxes.

Data: every ``thermal_faces_boxes`` frame of the training participants (1–4; 5, 6 and the group
shots are never read here) at the sensor's 160×120, with its YOLO boxes. Each step draws a batch
of random crops, each from a random frame resized by a log-uniform factor, flipped, its grey
levels bent (gamma, contrast, sometimes inverted: the data set's five false-colour palettes map
to grey differently) and sometimes blurred. Targets follow CenterNet (Zhou et al. 2019): a
Gaussian peak at each face centre on the 4-px grid, whose spread grows with the face, the
sub-cell offset and the log size at the centre cell. Loss: the penalty-reduced focal loss on the
heat plus L1 on offset and size.

Every step's batch comes from its own generator, seeded by (seed, step), and the model and
Adam's state are checkpointed atomically every ``checkpoint_every`` steps, so a run that is
stopped and resumed gives the same weights as one that was not.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from firebot.detection.cnn import CentreNet, CentreNetConfig, ModelCard, flush_denormals, save_model
from firebot.seeding import check_seed

TRAIN_PARTICIPANTS = ("1", "2", "3", "4")
"""``splits.THERMAL_TRAIN_PARTICIPANTS`` as file prefixes."""
VALIDATION_PARTICIPANTS = ("5", "6")
"""Used to choose the threshold and report the card's figures (issue 11: develop on 5–6)."""
RECIPES = ("thermal", "pair", "visible")
"""Training data of a run; also the camera its model reads (``CentreNetConfig.camera``)."""
WEIGHT_NAMES = {recipe: f"{recipe}_centre.safetensors" for recipe in RECIPES}


@dataclass
class CentreTrainConfig:
    """Options of ``firebot detector train --arch centre``."""

    steps: int = 3000
    batch: int = 32
    crop_rows: int = 112
    crop_cols: int = 144
    learning_rate: float = 2e-3
    weight_decay: float = 1e-4
    scale_range: tuple[float, float] = (0.6, 1.8)
    """Log-uniform resize of a 160×120 frame before cropping: faces 5–60 px become 3–108 px."""
    invert_probability: float = 0.15
    gamma_range: tuple[float, float] = (0.6, 1.6)
    blur_probability: float = 0.2
    smoke_probability: float = 0.15
    """Pairs only: the visible channel replaced by a flat haze (smoke hides it)."""
    thermal_dropout_probability: float = 0.1
    """Pairs only: the thermal channel flat (glass, a failed sensor), so that the visible
    camera alone still finds faces."""
    checkpoint_every: int = 250
    threads: int = 2
    mosaic_probability: float = 0.5
    """Thermal recipe: the share of samples that are 2×2 mosaics of four frames at half size
    (several smaller people in one view, as in the held-out group shots; YOLOv4's mosaic)."""
    recipe: str = "thermal"
    """thermal: one camera, the thermal scenes. pair: two channels (visible, thermal), the
    composite pairs of ``pair_training_frames`` and the thermal scenes in smoke. visible: one
    camera, real photographs of people in real scenes (``visible_training_frames``)."""
    pair_frames: int = 1200
    """Composite pairs drawn for the pair recipe."""
    thermal_composite_frames: int = 0
    """Thermal recipe: thermal halves of this many composite pairs added to the Lepton frames
    (0: the Lepton frames only)."""
    visible_frames: int = 2400
    """Visible recipe: scenes drawn by ``visible_training_frames``."""
    visible_ellipse_fraction: float = 0.0
    """Visible recipe: share of the photos blended in through an ellipse round the head."""

    def __post_init__(self):
        if self.recipe not in RECIPES:
            raise ValueError(f"recipe must be one of {', '.join(RECIPES)}, got {self.recipe!r}")

    @property
    def in_channels(self) -> int:
        return 2 if self.recipe == "pair" else 1


def training_scenes(root=None, participants=TRAIN_PARTICIPANTS):
    """(grey 160×120 float32 frame, face boxes (K, 4) px) of every frame of ``participants``."""
    from firebot.detection.evaluation.datasets import load_thermal_scenes

    held_out = {str(p) for p in participants} - set(TRAIN_PARTICIPANTS)
    if held_out:
        raise ValueError(f"participants {sorted(held_out)} are held out and never trained on")
    scenes = load_thermal_scenes(root, participants=participants, upscale=1)
    return [(s.thermal, s.boxes) for s in scenes]


def pair_training_frames(root=None, n_frames: int = 1200, seed: int = 0, rows=120, cols=160):
    """Registered (visible, thermal) training pairs with face boxes: (uint8 (2, rows, cols),
    boxes (K, 4) px).

    The training subjects' faces_rgbt pairs are pasted into the training VIFB and TNO pairs
    (never the held-out scenes or subjects) the way the clutter benchmark pastes its own
    (``composites.make_composite_scenes``: 1–4 faces of 28–200 px in a 480×640 frame, the box the
    central 85 % of the crop), then stored at rows × cols (faces 7–50 px, the size the
    detector's network sees), with 0–2 squares of other scenes pasted alike as decoys (so
    that a blended square is not what makes a face). The training participants' thermal scenes
    are added with a flat visible channel: a pair in dense smoke."""
    import cv2

    from firebot.detection.evaluation.clutter import fit_pair
    from firebot.detection.evaluation.composites import (
        CompositeConfig,
        ImagePair,
        _overlaps,
        load_scene_pairs,
        make_composite_scenes,
        paste_face,
        scene_pair_paths,
    )
    from firebot.detection.evaluation.datasets import _load_grey
    from firebot.detection.training.data import rgbt_pairs
    from firebot.splits import TNO_VAL_PARTS, VIFB_VAL_SCENES

    faces = [ImagePair(v.stem, _load_grey(v), _load_grey(t)) for v, t in rgbt_pairs(root, "train")]

    def held_out(name: str) -> bool:
        source, part = name.split("/")[:2]
        return part in (VIFB_VAL_SCENES if source == "vifb" else TNO_VAL_PARTS)

    names = [n for n, _v, _t in scene_pair_paths(root) if not held_out(n)]
    backgrounds = [fit_pair(p, 480, 640) for p in load_scene_pairs(names, root)]
    config = CompositeConfig(
        n_scenes=n_frames, faces_min=1, faces_max=4, paste_size_min=28, paste_size_max=200
    )
    out = []
    rng = np.random.default_rng([seed, 2])
    for scene in make_composite_scenes(faces, backgrounds, config, seed=seed):
        # Pasted squares of another scene, as blended as the faces: a pasted patch is not a face.
        for _ in range(int(rng.integers(0, 3))):
            side = int(rng.integers(28, 200))
            other = backgrounds[int(rng.integers(len(backgrounds)))]
            sy, sx = (int(rng.integers(0, n - side + 1)) for n in (480, 640))
            y0, x0 = (int(rng.integers(0, n - side + 1)) for n in (480, 640))
            box = np.array([x0, y0, x0 + side, y0 + side], np.float64)
            if _overlaps(box, scene.meta["pasted_boxes"]):
                continue
            patch = ImagePair(
                "patch", other.visible[sy : sy + side, sx : sx + side],
                other.thermal[sy : sy + side, sx : sx + side],
            )  # fmt: skip
            scene.visible, scene.thermal = paste_face(
                ImagePair("scene", scene.visible, scene.thermal), patch, x0, y0, side, 0.12
            )
        pair = np.stack(
            [
                cv2.resize(im, (cols, rows), interpolation=cv2.INTER_AREA)
                for im in (scene.visible, scene.thermal)
            ]
        )
        boxes = scene.boxes * [cols / 640, rows / 480, cols / 640, rows / 480]
        out.append((np.round(np.clip(pair, 0, 1) * 255).astype(np.uint8), boxes))
    rng = np.random.default_rng([seed, 1])
    for thermal, boxes in training_scenes(root):
        flat = np.full_like(thermal, rng.uniform(0.3, 0.8))
        pair = np.stack([flat, thermal])
        out.append((np.round(np.clip(pair, 0, 1) * 255).astype(np.uint8), boxes))
    return out


VISIBLE_VALIDATION_FRAMES = 200
VISIBLE_FACE_WIDTH_PX = (12.0, 140.0)
"""Face widths (``lfw_face_box``) pasted into a ``visible_training_frames`` scene, px."""


def visible_training_frames(
    root=None,
    n_frames: int = 2400,
    seed: int = 0,
    split: str = "train",
    rows=240,
    cols=320,
    ellipse_fraction: float = 0.0,
):
    """Real photographs of people at scene scale: (uint8 (rows, cols), face boxes (K, 4) px).

    Each frame is a crop of a face-free scene of ``split`` (``data.scene_images``: VIFB and TNO
    visible, infrared and fused, scikit-image's sample scenes; the held-out scenes for "val")
    with 1–5 faces_lfw photos of ``split`` pasted in, faces 12–140 px wide, their box the
    window detector's ``lfw_face_box`` (forehead to chin, ear to ear: dlib's and Haar's box).
    A pasted LFW photo brings its person's hair, shoulders, clothes and backdrop, the context a
    real photograph puts round a face. ``ellipse_fraction`` of the photos are blended in
    through a soft ellipse round the head (no edge of the photo is left), the rest half
    feathered, half pasted hard; 0–3 crops of other scenes are pasted alike, so that a pasted
    shape is not what makes a face. (0.4 was tried: worse on real photos, RESULTS.md.)"""
    import cv2

    from firebot.detection.evaluation.composites import _overlaps, feather_mask
    from firebot.detection.training.data import _grey, lfw_face_box, lfw_files, scene_images

    photos = lfw_files(root, split)
    scenes = [img for img, _name, exclude in scene_images(root, split) if exclude is None]
    if not photos or not scenes:
        raise FileNotFoundError(
            f"no faces_lfw photos or face-free scenes of split {split!r} under the shared data"
        )
    rng = np.random.default_rng([seed, 3, 0 if split == "train" else 1])
    order = rng.permutation(len(photos))
    used = 0

    def background():
        scene = scenes[int(rng.integers(len(scenes)))]
        k = max(rows / scene.shape[0], cols / scene.shape[1]) * float(rng.uniform(1.0, 2.0))
        big = cv2.resize(scene, None, fx=k, fy=k, interpolation=cv2.INTER_AREA if k < 1 else
                         cv2.INTER_LINEAR)  # fmt: skip
        y0 = int(rng.integers(0, big.shape[0] - rows + 1))
        x0 = int(rng.integers(0, big.shape[1] - cols + 1))
        return np.ascontiguousarray(big[y0 : y0 + rows, x0 : x0 + cols], np.float32)

    yy, xx = np.mgrid[0:1:1j * 64, 0:1:1j * 64]

    def head_mask(side):
        # an ellipse round the face box and the hair (lfw_face_box: 0.61 × 0.66 of the photo,
        # centred a little low), soft at its rim: no rectangle is left to give the face away
        r = np.hypot((xx - 0.5) / 0.42, (yy - 0.47) / 0.5)
        mask = np.clip((1.0 - r) / 0.2, 0.0, 1.0).astype(np.float32)
        return cv2.resize(mask, (side, side), interpolation=cv2.INTER_LINEAR)

    def paste(canvas, tile, x0, y0):
        side = tile.shape[0]
        mode = rng.random()
        if mode < ellipse_fraction:
            alpha = head_mask(side)
        elif mode < ellipse_fraction + (1 - ellipse_fraction) / 2:
            alpha = feather_mask(side, 0.12 * side)
        else:
            alpha = 1.0
        region = canvas[y0 : y0 + side, x0 : x0 + side]
        canvas[y0 : y0 + side, x0 : x0 + side] = alpha * tile + (1 - alpha) * region

    def place(side, taken):
        for _ in range(30):
            x0 = int(rng.integers(0, cols - side + 1))
            y0 = int(rng.integers(0, rows - side + 1))
            box = np.array([x0, y0, x0 + side, y0 + side], np.float64)
            if not _overlaps(box, taken):
                return x0, y0, box
        return None

    out = []
    for _ in range(n_frames):
        canvas = background()
        taken, boxes = [], []
        for _ in range(int(rng.integers(1, 6))):
            face_w = float(np.exp(rng.uniform(*np.log(VISIBLE_FACE_WIDTH_PX))))
            photo = _grey(photos[order[used % len(order)]])
            used += 1
            face = lfw_face_box(photo.shape)
            side = min(rows, int(round(face_w * photo.shape[1] / (face[2] - face[0]))))
            spot = place(side, taken)
            if spot is None:
                continue
            x0, y0, box = spot
            tile = cv2.resize(photo, (side, side), interpolation=cv2.INTER_AREA)
            paste(canvas, tile, x0, y0)
            taken.append(box)
            k = side / photo.shape[1]
            boxes.append([x0 + face[0] * k, y0 + face[1] * k, x0 + face[2] * k, y0 + face[3] * k])
        for _ in range(int(rng.integers(0, 4))):
            side = int(rng.integers(20, rows // 2))
            spot = place(side, taken)
            if spot is None:
                continue
            x0, y0, box = spot
            other = background()
            sy, sx = int(rng.integers(0, rows - side + 1)), int(rng.integers(0, cols - side + 1))
            paste(canvas, other[sy : sy + side, sx : sx + side], x0, y0)
            taken.append(box)
        frame = np.round(np.clip(canvas, 0, 1) * 255).astype(np.uint8)
        out.append((frame, np.array(boxes, np.float64).reshape(-1, 4)))
    return out


def visible_validation_scenes(root=None) -> list:
    """The visible recipe's validation set as ``BoxedScene`` s: ``VISIBLE_VALIDATION_FRAMES``
    scenes of the validation faces_lfw photos in the held-out scenes."""
    from firebot.detection.evaluation.datasets import BoxedScene

    drawn = visible_training_frames(root, VISIBLE_VALIDATION_FRAMES, 0, split="val")
    return [
        BoxedScene(f"val/{i}", boxes, visible=frame.astype(np.float32) / 255)
        for i, (frame, boxes) in enumerate(drawn)
    ]


def heat_targets(boxes: np.ndarray, rows: int, cols: int, stride: int):
    """CenterNet targets on the (rows/stride, cols/stride) grid of one crop:
    heat (h, w) in [0, 1], and for each face (K,): centre cell (i, j), offset (dx, dy), log size
    (w, h) in cells."""
    h, w = rows // stride, cols // stride
    heat = np.zeros((h, w), np.float32)
    if len(boxes) == 0:
        return heat, np.zeros((0, 2), np.int64), np.zeros((0, 4), np.float32)
    centre = (
        np.stack([(boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2], 1) / stride
    )
    size = np.stack([boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]], 1) / stride
    cell = np.floor(centre).astype(np.int64)
    cell[:, 0] = np.clip(cell[:, 0], 0, w - 1)
    cell[:, 1] = np.clip(cell[:, 1], 0, h - 1)
    yy, xx = np.mgrid[0:h, 0:w]
    for (cj, ci), (sw, sh) in zip(cell, size, strict=True):
        sigma = max(0.5, np.sqrt(sw * sh) / 6)
        g = np.exp(-((xx - cj) ** 2 + (yy - ci) ** 2) / (2 * sigma**2))
        np.maximum(heat, g, out=heat)
    heat[cell[:, 1], cell[:, 0]] = 1.0
    regression = np.concatenate([centre - cell, np.log(np.maximum(size, 1e-3))], axis=1)
    return heat, cell[:, ::-1].copy(), regression.astype(np.float32)


def _augment(frame, boxes, rng, cfg: CentreTrainConfig):
    """A random crop (C, crop_rows, crop_cols) of a (rows, columns) or (C, rows, columns)
    frame and its boxes moved with it. The random draws for one channel do not depend on how
    many there are, so a one-camera run is the same whatever pairs code exists beside it."""
    import cv2

    frame = frame[None] if frame.ndim == 2 else frame
    frame = frame.astype(np.float32) / 255 if frame.dtype == np.uint8 else frame
    scale = float(np.exp(rng.uniform(*np.log(cfg.scale_range))))
    rows, cols = frame.shape[1:]
    out_r, out_c = max(8, int(round(rows * scale))), max(8, int(round(cols * scale)))
    interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    image = np.stack([cv2.resize(f, (out_c, out_r), interpolation=interp) for f in frame])
    boxes = boxes * [out_c / cols, out_r / rows, out_c / cols, out_r / rows]
    # A crop of crop_rows × crop_cols at a random place, each camera's median beyond its edge.
    canvas = np.empty((len(image), cfg.crop_rows, cfg.crop_cols), np.float32)
    canvas[:] = np.median(image, axis=(1, 2))[:, None, None]
    y0 = int(rng.integers(min(0, out_r - cfg.crop_rows), max(0, out_r - cfg.crop_rows) + 1))
    x0 = int(rng.integers(min(0, out_c - cfg.crop_cols), max(0, out_c - cfg.crop_cols) + 1))
    sy, sx = max(0, y0), max(0, x0)
    ey, ex = min(out_r, y0 + cfg.crop_rows), min(out_c, x0 + cfg.crop_cols)
    canvas[:, sy - y0 : ey - y0, sx - x0 : ex - x0] = image[:, sy:ey, sx:ex]
    boxes = boxes - [x0, y0, x0, y0]
    centre_x, centre_y = (boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2
    inside = (
        (centre_x >= 0) & (centre_x < cfg.crop_cols) & (centre_y >= 0) & (centre_y < cfg.crop_rows)
    )
    boxes = boxes[inside]
    if rng.random() < 0.5:
        canvas = canvas[:, :, ::-1]
        boxes = np.stack(
            [cfg.crop_cols - boxes[:, 2], boxes[:, 1], cfg.crop_cols - boxes[:, 0], boxes[:, 3]], 1
        )
    out = []
    for channel in canvas:
        channel = np.clip(channel, 0.0, 1.0) ** float(np.exp(rng.uniform(*np.log(cfg.gamma_range))))
        # a photograph's faces are never negatives; a thermal palette may be (black-hot)
        invert = cfg.invert_probability if cfg.recipe != "visible" else 0.0
        if rng.random() < invert:
            channel = 1.0 - channel
        channel = channel * rng.uniform(0.7, 1.3) + rng.uniform(-0.15, 0.15)
        if rng.random() < cfg.blur_probability:
            channel = cv2.GaussianBlur(
                np.ascontiguousarray(channel, np.float32), (0, 0), rng.uniform(0.5, 1.2)
            )
        out.append(np.clip(channel, 0.0, 1.0))
    if len(out) == 2 and rng.random() < cfg.smoke_probability:
        # Smoke: the visible camera sees a flat haze, the thermal one is unchanged.
        haze = rng.uniform(0.75, 1.0)
        out[0] = out[0] * (1 - haze) + haze * rng.uniform(0.4, 0.9)
    elif len(out) == 2 and rng.random() < cfg.thermal_dropout_probability:
        # Glass (opaque to long-wave infrared) or a failed sensor: a flat thermal image.
        out[1] = np.full_like(out[1], rng.uniform(0.2, 0.8))
    return np.ascontiguousarray(np.stack(out), np.float32), boxes


def _mosaic(tiles):
    """Four (rows, columns) frames with their boxes at half size in a 2×2 grid: one frame of
    the same size holding every face."""
    import cv2

    rows, cols = tiles[0][0].shape[-2:]
    half_r, half_c = rows // 2, cols // 2
    canvas = np.zeros((rows, cols), np.float32)
    boxes = []
    for k, (frame, tile_boxes) in enumerate(tiles):
        y0, x0 = (k // 2) * half_r, (k % 2) * half_c
        image = frame.astype(np.float32) / 255 if frame.dtype == np.uint8 else frame
        canvas[y0 : y0 + half_r, x0 : x0 + half_c] = cv2.resize(
            image, (half_c, half_r), interpolation=cv2.INTER_AREA
        )
        kx, ky = half_c / frame.shape[-1], half_r / frame.shape[-2]
        boxes.append(tile_boxes * [kx, ky, kx, ky] + [x0, y0, x0, y0])
    return canvas, np.concatenate(boxes).reshape(-1, 4)


def make_batch(scenes, rng, cfg: CentreTrainConfig, stride: int):
    """One training batch: images (B, 1, rows, cols), heat (B, h, w), and per face the batch
    index, centre cell and regression targets."""
    images, heats, index, cells, targets = [], [], [], [], []
    for b in range(cfg.batch):
        if cfg.recipe == "thermal" and rng.random() < cfg.mosaic_probability:
            frame, boxes = _mosaic([scenes[int(rng.integers(len(scenes)))] for _ in range(4)])
        else:
            frame, boxes = scenes[int(rng.integers(len(scenes)))]
        image, moved = _augment(frame, boxes, rng, cfg)
        heat, cell, regression = heat_targets(moved, cfg.crop_rows, cfg.crop_cols, stride)
        images.append(image)
        heats.append(heat)
        index.append(np.full(len(cell), b))
        cells.append(cell)
        targets.append(regression)
    return (
        torch.from_numpy(np.stack(images)),
        torch.from_numpy(np.stack(heats)),
        torch.from_numpy(np.concatenate(index)),
        torch.from_numpy(np.concatenate(cells)),
        torch.from_numpy(np.concatenate(targets)),
    )


def centre_loss(output, heat, index, cells, targets) -> tuple[torch.Tensor, dict]:
    """Focal loss on the heat (CenterNet's α = 2, β = 4) + L1 on offset and log size."""
    logits = output[:, 0]
    p = torch.sigmoid(logits).clamp(1e-4, 1 - 1e-4)
    positive = heat >= 1.0
    n_pos = max(1, int(positive.sum()))
    pos_loss = -(torch.log(p) * (1 - p) ** 2)[positive].sum()
    neg_loss = -(torch.log(1 - p) * p**2 * (1 - heat) ** 4)[~positive].sum()
    focal = (pos_loss + neg_loss) / n_pos
    if len(index):
        predicted = output[index, 1:, cells[:, 0], cells[:, 1]]
        regression = F.l1_loss(predicted, targets, reduction="sum") / n_pos
    else:
        regression = output.sum() * 0.0
    loss = focal + regression
    return loss, {"focal": float(focal.detach()), "regression": float(regression.detach())}


def _checkpoint(out_dir: Path, model, optimizer, step: int, history: list) -> None:
    from safetensors.torch import save

    from firebot._io import atomic_write_bytes, write_json
    from firebot.detection.training.train import _state_blob

    atomic_write_bytes(out_dir / "checkpoint.safetensors", save(_state_blob(model, optimizer)))
    write_json(out_dir / "checkpoint.json", {"step": step, "history": history})


def _ap_row(predictions, truth, threshold) -> dict:
    from firebot.detection.evaluation.metrics import evaluate_detections, operating_points

    strict = evaluate_detections(predictions, truth, 0.5, threshold)
    loose = evaluate_detections(predictions, truth, 0.3, threshold)
    points = operating_points(predictions, truth, 0.5) if strict.n_detections else {}
    return {
        "frames": len(truth),
        "faces": strict.n_ground_truth,
        "ap_iou_0.5": round(strict.ap, 4),
        "ap_iou_0.3": round(loose.ap, 4),
        "threshold": threshold,
        "precision": round(strict.precision, 4),
        "recall": round(strict.recall, 4),
        "best_f1": points.get("best_f1"),
        "precision_floor_0.9": points.get("precision_floor"),
    }


def _predict(detector, scenes, **overrides):
    out = []
    for scene in scenes:
        found = detector.detect(visible=scene.visible, thermal=scene.thermal, **overrides)
        out.append(
            (np.array([d.box for d in found]).reshape(-1, 4), np.array([d.score for d in found]))
        )
    return out


def choose_threshold(predictions, truth) -> float:
    """The best-F1 score threshold at IoU 0.5 over validation frames, rounded down to 0.01
    (so that the chosen point's detections are all kept)."""
    from firebot.detection.evaluation.metrics import operating_points

    best = operating_points(predictions, truth, 0.5)["best_f1"]["threshold"]
    return float(np.floor(best * 100) / 100)


def validate(model, recipe: str = "thermal", root=None) -> tuple[float, dict]:
    """(threshold, rows): the default threshold chosen on the recipe's validation frames
    (``choose_threshold``, all of them pooled) and ``_ap_row`` of each validation set at it.

    thermal: participants 5 and 6 (upscaled ×4, as ``bench_thermal_heldout.py``; the group
    shots are never read). visible: ``visible_validation_scenes``. pair: the clutter set's
    tuning draw (``clutter.TUNING_SEED``,
    validation subjects in held-out scenes; the benchmark's draw is never read), clean and at
    30 % salt-and-pepper, searched from 24 px as the benchmark does."""
    from firebot.detection.singleshot import SingleShotDetector

    detector = SingleShotDetector(model.eval())
    if recipe == "visible":
        sets = {"lfw_val_in_heldout_scenes": visible_validation_scenes(root)}
        overrides = {"min_face": VISIBLE_FACE_WIDTH_PX[0]}
    elif recipe == "pair":
        from firebot.detection.evaluation.clutter import (
            CLUTTER_MIN_FACE,
            TUNING_SEED,
            ClutterConfig,
            load_clutter_sets,
        )

        drawn = load_clutter_sets(root, ClutterConfig(noise_levels=(0.0, 0.3)), seed=TUNING_SEED)
        sets = {f"tuning_noise_{level:g}": scenes for level, scenes in drawn.items()}
        overrides = {"min_face": CLUTTER_MIN_FACE}
    else:
        from firebot.detection.evaluation.datasets import load_thermal_scenes

        sets = {"participants_5_6": load_thermal_scenes(root, participants=VALIDATION_PARTICIPANTS)}
        overrides = {}
    predictions = {
        k: _predict(detector, v, score_threshold=0.05, **overrides) for k, v in sets.items()
    }
    truth = {k: [s.boxes for s in v] for k, v in sets.items()}
    threshold = choose_threshold(sum(predictions.values(), []), sum(truth.values(), []))
    return threshold, {k: _ap_row(predictions[k], truth[k], threshold) for k in sets}


@flush_denormals()
def train_centre(
    config: CentreTrainConfig | None = None,
    out_dir="runs/thermal_centre",
    seed: int = 0,
    data_root=None,
    net_config: CentreNetConfig | None = None,
    progress: bool = True,
    stop_after: int | None = None,
) -> Path:
    """Train ``CentreNet`` and write ``out_dir/<WEIGHT_NAMES[recipe]>`` with its card.

    Resumes from ``out_dir/checkpoint.*`` when present. ``stop_after`` ends the run after that
    many steps in total without writing the model (a stand-in for a crash, for the tests)."""
    cfg = config or CentreTrainConfig()
    seed = check_seed(seed)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(seed)
    if net_config is None:
        net_config = CentreNetConfig(in_channels=cfg.in_channels)
    if net_config.in_channels != cfg.in_channels:
        raise ValueError(f"the {cfg.recipe} recipe needs in_channels {cfg.in_channels}")
    net_config = dataclasses.replace(net_config, camera=cfg.recipe)
    model = CentreNet(net_config)
    optimizer = torch.optim.AdamW(
        model.parameters(), lr=cfg.learning_rate, weight_decay=cfg.weight_decay
    )
    start, history = 0, []
    ckpt = out_dir / "checkpoint.json"
    if ckpt.exists():
        from safetensors.torch import load_file

        from firebot.detection.training.train import _restore

        state = json.loads(ckpt.read_text())
        _restore(model, optimizer, load_file(out_dir / "checkpoint.safetensors"))
        start, history = int(state["step"]), list(state["history"])
    if cfg.recipe == "pair":
        scenes = pair_training_frames(data_root, cfg.pair_frames, seed)
    elif cfg.recipe == "visible":
        scenes = visible_training_frames(
            data_root, cfg.visible_frames, seed, ellipse_fraction=cfg.visible_ellipse_fraction
        )
    else:
        scenes = training_scenes(data_root)
        if cfg.thermal_composite_frames:
            # Other thermal cameras: the composites' thermal halves (Tufts heads, FLIR Vue Pro,
            # in VIFB / TNO infrared scenes). The Lepton frames alone made a specialist.
            drawn = pair_training_frames(data_root, cfg.thermal_composite_frames, seed)
            scenes += [(pair[1], boxes) for pair, boxes in drawn[: cfg.thermal_composite_frames]]
    stride = model.config.output_stride
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.steps, initial=start, desc="centre net", unit="step")
    began = time.perf_counter()
    model.train()
    running = []
    for step in range(start, cfg.steps):
        if stop_after is not None and step >= stop_after:
            return out_dir
        lr = cfg.learning_rate * (0.02 + 0.98 * 0.5 * (1 + np.cos(np.pi * step / cfg.steps)))
        for group in optimizer.param_groups:
            group["lr"] = lr
        rng = np.random.default_rng([seed, step])
        batch = make_batch(scenes, rng, cfg, stride)
        loss, parts = centre_loss(model(batch[0]), *batch[1:])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        running.append(float(loss.detach()))
        if bar is not None:
            bar.update(1)
            bar.set_postfix(loss=f"{np.mean(running[-50:]):.3f}")
        if (step + 1) % cfg.checkpoint_every == 0 or step + 1 == cfg.steps:
            history.append({"step": step + 1, "loss": round(float(np.mean(running)), 5), **parts})
            running = []
            _checkpoint(out_dir, model, optimizer, step + 1, history)
    if bar is not None:
        bar.close()
    model.eval()
    threshold, rows = validate(model, cfg.recipe, data_root)
    model.config = dataclasses.replace(model.config, threshold=threshold)
    metrics = {"validation": rows, "threshold": "best F1 at IoU 0.5, validation frames pooled"}
    if cfg.recipe == "pair":
        data = {
            "train": f"{cfg.pair_frames} composites of the training faces_rgbt subjects in the "
            "training VIFB / TNO pairs (pair_training_frames), and thermal_faces_boxes "
            f"participants {', '.join(TRAIN_PARTICIPANTS)} with a flat visible channel",
            "validation": "the clutter set's tuning draw (seed 1), clean and 30 % noise",
            "never_read": "the clutter benchmark's draw (seed 0)",
        }
    elif cfg.recipe == "visible":
        data = {
            "train": f"{cfg.visible_frames} scenes: faces_lfw training photos (every photo whose "
            "sorted index % 10 != 0) pasted into the training VIFB / TNO scenes and "
            "scikit-image's face-free samples (visible_training_frames)",
            "validation": f"{VISIBLE_VALIDATION_FRAMES} scenes of the validation faces_lfw "
            "photos in the held-out VIFB / TNO scenes",
            "never_read": "faces_boxes_dlib (the real photographs the bar is measured on)",
        }
    else:
        data = {
            "train": f"thermal_faces_boxes participants {', '.join(TRAIN_PARTICIPANTS)} (160×120)",
            "validation": "participants 5, 6 (upscaled ×4, as bench_thermal_heldout.py)",
            "never_read": "group1 shots",
        }
    name = WEIGHT_NAMES[cfg.recipe]
    card = ModelCard(
        arch=CentreNet.arch,
        config=dataclasses.asdict(model.config),
        seed=seed,
        data=data,
        metrics=metrics,
        training={
            **dataclasses.asdict(cfg),
            "history": history,
            "seconds_this_run": round(time.perf_counter() - began, 1),
        },  # fmt: skip
    )
    return save_model(model, out_dir / name, card)


__all__ = [
    "CentreTrainConfig",
    "centre_loss",
    "choose_threshold",
    "validate",
    "pair_training_frames",
    "visible_training_frames",
    "visible_validation_scenes",
    "heat_targets",
    "make_batch",
    "train_centre",
    "training_scenes",
]
