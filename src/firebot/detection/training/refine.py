"""Box refinement: a small CNN that moves a detection window onto the face inside it.

The detector's pyramid only has windows at fixed sizes (a step of 1.2) and positions (a grid
of 20 window pixels), and the face/non-face net scores a window that holds a face with some
margin nearly as high as the window that frames it. In group photos the best-scoring window
is then often 1.3–1.5× the face and shifted onto the hair, which fails an IoU ≥ 0.5 test.
The usual remedy in face detectors (MTCNN, Faster R-CNN) is box regression: a network that,
given a window, predicts where the face in it is.

``BoxCNN`` (``cnn.py``) predicts 4 numbers per window: the face centre minus the window centre,
as fractions of the window's width and height, and log(face width / window width),
log(face height / window height). It is trained on windows cut at random offsets and sizes
around the known face boxes of the training photos of ``data.people_photos``; the targets are
exact because the boxes are known:

- faces_lfw photos and group pictures tiled from them: ``data.lfw_face_box``, the facial region
  (brow to chin, cheek to cheek) that LFW's photos were centred and scaled on — the box most
  face benchmarks (and dlib's photos) draw;
- the training participants' thermal scenes: their YOLO boxes widened by
  ``boxes.THERMAL_BOX_CONTEXT``, the classifier's thermal window (``detect`` turns a thermal
  box back into the YOLO convention, as without the refiner).

The faces_rgbt crops are not used: they frame the whole head, hair and ears included, which
is a different box. Trained on both, the refiner learnt a compromise that left the head-sized
windows of people with big hair or turned heads (dlib's dinner photo) head-sized.

``refine_boxes`` applies it to a detector's scored windows before non-maximum suppression, so
that a window that found a face off-centre or too big lands on it and is merged with the
windows that framed it.

``train_box_refiner(config, out_dir)`` is ``firebot detector train --arch box``: seeded,
checkpointed after every epoch (atomic) and resumable, last epoch shipped.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field

import numpy as np
import torch
from torch.nn import functional as F

from firebot._io import write_json
from firebot.config import to_dict
from firebot.detection.boxes import apply_offsets, box_offsets
from firebot.detection.cnn import (
    WINDOW_COLS,
    WINDOW_ROWS,
    BoxCNN,
    ModelCard,
    build_model,
    flush_denormals,
    save_model,
)
from firebot.detection.refine import crop_region, predict_offsets
from firebot.detection.training import data as vdata

WINDOW_ASPECT = WINDOW_ROWS / WINDOW_COLS
"""Height / width of every detector window."""


# ----------------------------------------------------------------------------- training data


@dataclass
class BoxJitterConfig:
    """How training windows are drawn around a face window."""

    scale_range: tuple[float, float] = (1 / 1.6, 1.6)
    """Window size / face size, log-uniform: the pyramid's best window is within one level
    (1.2) of a face, and the windows that win by score are up to about 1.5× it."""
    max_shift: float = 0.3
    """Largest centre offset in x and y, as a fraction of the face's width and height."""
    flip: float = 0.5
    """Probability of a left-right flip (the x offset flips with it)."""


def jittered_window(face, rng, config: BoxJitterConfig) -> np.ndarray:
    """One window-shaped box (x0, y0, x1, y1) drawn around ``face`` (x0, y0, x1, y1)."""
    fx0, fy0, fx1, fy1 = face
    fw, fh = fx1 - fx0, fy1 - fy0
    # A window of the detector's aspect with the face's area, then scaled and shifted.
    width = np.sqrt(fw * fh / WINDOW_ASPECT) * np.exp(rng.uniform(*np.log(config.scale_range)))
    height = width * WINDOW_ASPECT
    cx = (fx0 + fx1) / 2 + rng.uniform(-config.max_shift, config.max_shift) * fw
    cy = (fy0 + fy1) / 2 + rng.uniform(-config.max_shift, config.max_shift) * fh
    return np.array([cx - width / 2, cy - height / 2, cx + width / 2, cy + height / 2])


def jittered_samples(
    groups: list[list[tuple[np.ndarray, np.ndarray]]],
    n: int,
    rng,
    config: BoxJitterConfig | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` (window uint8 (n, 150, 130), target offsets (n, 4) float32) samples.

    ``groups`` are lists of (grey image, face windows (K, 4)); each sample picks a group
    uniformly (so a small source such as the thermal scenes is not drowned), then a face of
    it uniformly, then a jittered window around it."""
    config = config or BoxJitterConfig()
    faces_of = []
    for group in groups:
        faces_of.append(
            [(i, k) for i, (_img, faces) in enumerate(group) for k in range(len(faces))]
        )
    usable = [g for g in range(len(groups)) if faces_of[g]]
    if not usable:
        raise ValueError("no face windows to draw box-regression samples around")
    windows = np.empty((n, WINDOW_ROWS, WINDOW_COLS), np.uint8)
    targets = np.empty((n, 4), np.float32)
    for s in range(n):
        g = usable[int(rng.integers(len(usable)))]
        i, k = faces_of[g][int(rng.integers(len(faces_of[g])))]
        img, faces = groups[g][i]
        window = jittered_window(faces[k], rng, config)
        crop = crop_region(img, window)
        target = box_offsets(window[None], faces[k][None])[0]
        if rng.random() < config.flip:
            crop = crop[:, ::-1]
            target[0] = -target[0]
        windows[s] = np.round(crop * 255)
        targets[s] = target
    return windows, targets


def training_groups(config: BoxTrainConfig, root=None) -> dict[str, list]:
    """The sample groups of ``jittered_samples`` for training, by source of
    ``data.people_photos``: single faces_lfw photos, group pictures tiled from them, the
    training participants' thermal scenes."""
    photos = vdata.people_photos(root, config.lfw_limit, config.thermal_limit, config.mosaic_limit)
    groups: dict[str, list] = {"lfw": [], "mosaic": [], "thermal": []}
    for img, name, faces in photos:
        groups[name.split("/")[0]].append((img, faces))
    return groups


def validation_groups(root=None, limit: int | None = None):
    """Held-out faces for the refiner's validation figures: faces_lfw validation photos and
    group pictures tiled from them (no evaluation set is used)."""
    files = vdata.lfw_files(root, "val", limit)
    single = []
    for f in files:
        g = vdata._grey(f)
        single.append((g, np.array([vdata.lfw_face_box(g.shape)])))
    mosaics = [
        (img, faces) for img, _n, faces in vdata.lfw_mosaics(files, np.random.default_rng(0))
    ]
    return {"lfw": single, "mosaic": mosaics}


def _paired_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of row i of ``a`` with row i of ``b`` (both (N, 4)): the diagonal of
    ``boxes.box_iou`` without the N × N matrix."""
    width = np.clip(np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0]), 0, None)
    height = np.clip(np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1]), 0, None)
    inter = width * height
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    return inter / (area_a + area_b - inter)


def refinement_metrics(model: BoxCNN, windows_u8: np.ndarray, targets: np.ndarray) -> dict:
    """Mean IoU with the face and fraction at IoU ≥ 0.5 of the jittered windows, before and
    after refinement (the window is the unit box frame: only relative geometry matters)."""
    unit = np.tile([[0.0, 0.0, 1.0, WINDOW_ASPECT]], (len(targets), 1))
    faces = apply_offsets(unit, targets)
    refined = apply_offsets(unit, predict_offsets(model, windows_u8.astype(np.float32) / 255))
    before, after = _paired_iou(unit, faces), _paired_iou(refined, faces)
    return {
        "mean_iou_before": float(before.mean()),
        "mean_iou_after": float(after.mean()),
        "iou_at_least_0.5_before": float((before >= 0.5).mean()),
        "iou_at_least_0.5_after": float((after >= 0.5).mean()),
        "samples": int(len(targets)),
    }


# ----------------------------------------------------------------------------- training


@dataclass
class BoxTrainConfig:
    """Options of ``firebot detector train --arch box``."""

    epochs: int = 8
    """Passes; every epoch draws fresh jittered windows (seeded by seed and epoch)."""
    samples_per_epoch: int = 40_000
    """Jittered windows drawn per epoch."""
    batch_size: int = 256
    """Windows per optimiser step."""
    learning_rate: float = 2e-3
    """Adam's largest step size."""
    lr_schedule: str = "cosine"
    """"cosine": decay to 2 % of ``learning_rate`` over the run (the last epoch ships);
    "constant"."""
    weight_decay: float = 1e-4
    """Adam's L2 penalty."""
    huber_delta: float = 0.05
    """Smooth-L1 transition: offsets beyond it count linearly (robust to a mislabelled face)."""
    lfw_limit: int | None = None
    """faces_lfw training photos used (None = all)."""
    thermal_limit: int | None = None
    """Training participants' thermal scenes used (None = all)."""
    mosaic_limit: int | None = None
    """Group pictures tiled from faces_lfw (None = all)."""
    val_samples: int = 4000
    """Jittered validation windows (faces_lfw validation photos)."""
    val_lfw_limit: int | None = None
    """faces_lfw validation photos used (None = all)."""
    jitter: BoxJitterConfig = field(default_factory=BoxJitterConfig)
    """How training windows are drawn."""
    torch_threads: int = 2
    """CPU threads for training."""
    model: dict = field(default_factory=dict)
    """``BoxCNNConfig`` overrides."""


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


@flush_denormals()  # subnormal activations and weights take a slow path on many CPUs
def train_box_refiner(
    config: BoxTrainConfig,
    out_dir,
    seed: int = 0,
    data_root=None,
    resume: bool = True,
    progress: bool | None = None,
) -> tuple[BoxCNN, ModelCard]:
    """Train (or resume) and write ``out_dir/box.safetensors`` + card; returns both."""
    from safetensors.torch import load_file
    from tqdm import tqdm

    from firebot._io import prepare_out_dir
    from firebot.detection.training.train import _restore, _step_size, save_checkpoint
    from firebot.seeding import set_seed

    if config.epochs < 1 or config.samples_per_epoch < 1 or config.batch_size < 1:
        raise ValueError("epochs, samples_per_epoch and batch_size must be >= 1")
    out_dir = prepare_out_dir(out_dir)
    set_seed(seed)
    torch.set_num_threads(config.torch_threads)
    write_json(out_dir / "config.json", {"train_box": to_dict(config), "seed": seed})
    _log("loading the training photos, group pictures and thermal scenes ...")
    groups = training_groups(config, data_root)
    counts = {name: int(sum(len(f) for _i, f in g)) for name, g in groups.items()}
    val_windows, val_targets = jittered_samples(
        list(validation_groups(data_root, config.val_lfw_limit).values()),
        config.val_samples,
        np.random.default_rng([seed, 10_000]),
        config.jitter,
    )

    torch.manual_seed(seed)
    model = build_model("box", config.model)
    optimizer = torch.optim.Adam(
        model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
    )
    start_epoch, history = 0, []
    ckpt = out_dir / "checkpoint.json"
    if resume and ckpt.exists():
        info = json.loads(ckpt.read_text())
        _restore(model, optimizer, load_file(out_dir / "checkpoint.safetensors"))
        start_epoch, history = int(info["epoch"]), list(info["history"])
        _log(f"resuming from epoch {start_epoch} ({ckpt})")

    photometric = vdata.AugmentConfig(flip=0.0, max_shift=0.0, scale_range=(1.0, 1.0))
    show = sys.stderr.isatty() if progress is None else progress
    for epoch in range(start_epoch, config.epochs):
        rng = np.random.default_rng([seed, epoch])
        torch.manual_seed(seed * 1000 + epoch)
        windows, targets = jittered_samples(
            list(groups.values()), config.samples_per_epoch, rng, config.jitter
        )
        order = rng.permutation(len(targets))
        n_batches = -(-len(order) // config.batch_size)
        model.train()
        total, seen = 0.0, 0
        bar = tqdm(
            range(0, len(order), config.batch_size),
            desc=f"box epoch {epoch + 1}/{config.epochs}",
            disable=not show,
            file=sys.stderr,
            leave=False,
        )
        for batch, start in enumerate(bar):
            for group in optimizer.param_groups:
                group["lr"] = _step_size(config, (epoch + batch / n_batches) / config.epochs)
            idx = np.sort(order[start : start + config.batch_size])
            x = torch.from_numpy(vdata.augment_windows(windows[idx], rng, photometric))[:, None]
            y = torch.from_numpy(targets[idx])
            loss = F.smooth_l1_loss(model(x), y, beta=config.huber_delta)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(idx)
            seen += len(idx)
            bar.set_postfix(loss=f"{total / seen:.5f}")
        bar.close()
        metrics = refinement_metrics(model, val_windows, val_targets)
        history.append({"epoch": epoch + 1, "train_loss": total / max(seen, 1), "val": metrics})
        _log(
            f"box epoch {epoch + 1}: loss {total / max(seen, 1):.5f}, val mean IoU "
            f"{metrics['mean_iou_before']:.3f} -> {metrics['mean_iou_after']:.3f}, IoU >= 0.5 "
            f"{metrics['iou_at_least_0.5_before']:.3f} -> {metrics['iou_at_least_0.5_after']:.3f}"
        )
        save_checkpoint(out_dir, model, optimizer, epoch + 1, history)

    model.eval()
    metrics = history[-1]["val"] if history else refinement_metrics(model, val_windows, val_targets)
    card = ModelCard(
        arch="box",
        config=to_dict(model.config),
        seed=seed,
        data={
            "train_faces": counts,
            "val": "faces_lfw validation photos and group pictures tiled from them",
            "split_rules": {
                "thermal_train_participants": list(vdata.THERMAL_TRAIN_PARTICIPANTS),
                "lfw_val": f"sorted index % {vdata.LFW_VAL_MODULUS} == 0",
            },
        },
        metrics={"val": metrics, "history": history},
        training=to_dict(config),
    )
    save_model(model, out_dir / "box.safetensors", card)
    return model, card
