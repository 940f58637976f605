"""Training the face/non-face CNN: cached window sets, augmentation, hard negatives, checkpoints.

``train_detector(config, out_dir)`` is what ``firebot detector train`` runs:

1. builds (or loads from ``out_dir/windows_{train,val}.npz``) the window sets of ``data.py``;
2. trains with Adam on class-weighted cross-entropy; every batch is freshly augmented (flips,
   shifts, zoom, contrast, brightness, sensor and salt-and-pepper noise);
3. after epoch ``mine_after_epoch`` (and every ``mine_every`` epochs after it) runs the
   detector on the face-free training scenes and on the training photos of people whose faces
   are known (faces_lfw, the training participants' thermal scenes), and adds its
   highest-scoring false detections on each as hard negatives;
4. checkpoints atomically after every epoch (``checkpoint.safetensors`` + ``checkpoint.json``)
   and resumes from it; each epoch's randomness is seeded from (seed, epoch), so an interrupted
   and resumed run gives the same weights as an uninterrupted one;
5. writes ``detector.safetensors`` + ``detector.json`` (config, data used, seed, metrics).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from firebot._io import save_npz, write_json
from firebot.config import to_dict
from firebot.detection.cnn import (
    ModelCard,
    build_model,
    face_probability,
    flush_denormals,
    save_model,
)
from firebot.detection.training import data as vdata
from firebot.detection.windows import crop_to_window


@dataclass
class TrainConfig:
    """Options of ``firebot detector train``."""

    arch: str = "deep"
    """Network: "deep" (the default detector) or "paper" (the paper's network exactly)."""
    recipe: str = "default"
    """Windows: "default" (every camera, see ``data.build_window_set``) or "thermal" (the
    thermal camera's model, ``data.build_thermal_window_set``; mining on thermal images only)."""
    epochs: int = 10
    """Passes over the training windows."""
    batch_size: int = 64
    """Windows per optimisation step."""
    learning_rate: float = 1e-3
    """Adam step size."""
    weight_decay: float = 1e-4
    """L2 penalty (Adam's weight_decay)."""
    n_negatives: int = 12000
    """Random scene crops used as negatives."""
    lfw_limit: int | None = None
    """faces_lfw training photos used (None = all, about 4600)."""
    web_limit: int | None = None
    """faces_web tight crops used (None = all near-square ones, about 1060)."""
    rgbt_limit: int | None = None
    """faces_rgbt training pairs used (None = all); small values are for smoke tests."""
    scene_limit: int | None = None
    """Negative scenes used (None = all); small values are for smoke tests."""
    windows_per_epoch: int | None = None
    """Train on a random subset of this many windows per epoch (None = all)."""
    context_per_photo: int = 2
    """Context negatives per training photo of people (``data.context_negative_windows``)."""
    mine_after_epoch: int = 2
    """Mine hard negatives after this epoch (1-based; 0 = never)."""
    mine_every: int = 1
    """Mine again every this many epochs after the first round (0 = one round only)."""
    hard_negatives: int = 5000
    """Most hard negatives added per round (at most half from face-free scenes, the rest
    from photos of people)."""
    mine_min_face: float = 40.0
    """Smallest face width searched when mining the scenes (the paper net is slow on small
    faces); the 180×180 LFW photos and 160×120 thermal scenes are searched from
    ``mine_min_face / 2`` and ``mine_min_face / 4``."""
    mine_scale_step: float = 1.4
    """Pyramid step when mining (detection uses 1.2): half the levels, and the false
    detections it misses in one round are near those it finds."""
    mine_people_every: int = 2
    """Each mining round searches every this-many-th photo of people (rotating)."""
    lr_schedule: str = "cosine"
    """"cosine": the step size decays per batch to 2 % of ``learning_rate`` over the run, so
    the last epoch's weights are the settled ones (they are what ships; no epoch is picked
    on the validation set). "constant": no decay."""
    val_noise_density: float = 0.3
    """Salt-and-pepper density of the noisy validation accuracy (issue: 30%)."""
    torch_threads: int = 2
    """CPU threads for torch (the machine is shared)."""
    model: dict = dataclasses.field(default_factory=dict)
    """Overrides of the network's config (PaperCNNConfig / DeepCNNConfig fields)."""


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _data_meta(config: TrainConfig, split: str, seed: int) -> dict:
    return {
        "split": split,
        "seed": seed,
        "n_negatives": config.n_negatives if split == "train" else None,
        "lfw_limit": config.lfw_limit,
        "web_limit": config.web_limit,
        "rgbt_limit": config.rgbt_limit,
        "scene_limit": config.scene_limit,
        "context_per_photo": config.context_per_photo if split == "train" else None,
        "version": 6,
        **({"recipe": config.recipe} if config.recipe != "default" else {}),
    }


def load_or_build_windows(
    config: TrainConfig, out_dir: Path, split: str, seed: int, data_root=None
) -> vdata.WindowSet:
    """The cached window set of ``split`` under ``out_dir`` (rebuilt when its options differ)."""
    path = out_dir / f"windows_{split}.npz"
    meta = _data_meta(config, split, seed)
    if path.exists():
        with np.load(path) as z:
            if json.loads(str(z["meta"])) == meta:
                return vdata.WindowSet(z["windows"], z["labels"], z["sources"])
    t0 = time.perf_counter()
    if config.recipe not in ("default", "thermal"):
        raise ValueError(f"recipe must be 'default' or 'thermal', got {config.recipe!r}")
    if config.recipe == "thermal":
        ws = vdata.build_thermal_window_set(
            split,
            data_root,
            seed=seed if split == "train" else seed + 10_000,
            n_negatives=config.n_negatives // 2,
            scene_limit=config.scene_limit,
        )
    elif split == "train":
        ws = vdata.build_window_set(
            "train",
            data_root,
            n_negatives=config.n_negatives,
            lfw_limit=config.lfw_limit,
            web_limit=config.web_limit,
            seed=seed,
            rgbt_limit=config.rgbt_limit,
            scene_limit=config.scene_limit,
            context_per_photo=config.context_per_photo,
        )
    else:
        ws = vdata.build_window_set("val", data_root, seed=seed + 10_000)
    save_npz(
        path,
        windows=ws.windows,
        labels=ws.labels,
        sources=ws.sources,
        meta=np.array(json.dumps(meta)),
    )
    _log(
        f"built {split} windows: {len(ws.labels)} ({int(ws.labels.sum())} faces) in "
        f"{time.perf_counter() - t0:.0f} s -> {path}"
    )
    return ws


def window_accuracy(model, windows: np.ndarray, labels: np.ndarray, threshold: float) -> dict:
    """Accuracy, true-positive and true-negative rates of ``model`` on float windows."""
    probs = face_probability(model, torch.from_numpy(windows)[:, None]).numpy()
    pred = probs >= threshold
    pos = labels == 1
    return {
        "accuracy": float(np.mean(pred == pos)),
        "true_positive_rate": float(np.mean(pred[pos])) if pos.any() else float("nan"),
        "true_negative_rate": float(np.mean(~pred[~pos])) if (~pos).any() else float("nan"),
        "n": int(len(labels)),
    }


def evaluate_model(model, val: vdata.WindowSet, noise_density: float, seed: int) -> dict:
    """Clean and salt-and-pepper validation accuracy."""
    thr = float(model.config.threshold)
    clean = val.float_windows()
    noisy = vdata.salt_and_pepper(clean, noise_density, np.random.default_rng(seed + 7))
    out = {
        "clean": window_accuracy(model, clean, val.labels, thr),
        f"salt_pepper_{noise_density:g}": window_accuracy(model, noisy, val.labels, thr),
    }
    fused = val.sources == "rgbt_fused"
    if fused.any():
        neg = val.labels == 0
        sel = fused | neg
        out["clean_fused_faces_vs_scenes"] = window_accuracy(
            model, clean[sel], val.labels[sel], thr
        )
    return out


def mine_hard_negatives(
    model, config: TrainConfig, data_root, seed: int, round_index: int = 0
) -> np.ndarray:
    """False detections as uint8 windows: the best (at most ``hard_negatives / 2``) on the
    face-free training scenes, the rest of ``hard_negatives`` from the training photos of people
    (a detection there is false when its IoU with every known face window is below
    ``CONTEXT_NEGATIVE_MAX_IOU``). Round ``round_index`` searches every
    ``mine_people_every``-th photo of people, starting at ``round_index % mine_people_every``,
    so consecutive rounds see different photos."""
    from firebot.detection.detector import DetectConfig, Detector

    def detector(min_face: float) -> Detector:
        return Detector(
            model,
            config=DetectConfig(
                min_face=min_face,
                nms_iou=0.5,
                score_threshold=0.3,
                max_detections=60,
                scale_step=config.mine_scale_step,
                torch_threads=config.torch_threads,
            ),
        )

    def best(found: list, n: int) -> list:
        found.sort(key=lambda t: -t[0])
        return found[:n]

    thermal_only = config.recipe == "thermal"
    scene_detector = detector(config.mine_min_face)
    on_scenes = []
    for img, name, exclude in vdata.scene_images(data_root, "train", config.scene_limit):
        if thermal_only and not vdata._is_thermal_scene(name):
            continue
        if img.shape[0] < config.mine_min_face * 1.16 or img.shape[1] < config.mine_min_face:
            continue
        for d in scene_detector.detect_frame(img):
            if exclude is not None:
                ex0, ey0, ex1, ey1 = exclude
                x0, y0, x1, y1 = d.box
                if x0 < ex1 and x1 > ex0 and y0 < ey1 and y1 > ey0:
                    continue
            on_scenes.append((d.score, vdata._to_u8(crop_to_window(img, d.box))))
    photo_detector = detector(config.mine_min_face / 2)
    thermal_detector = detector(config.mine_min_face / 4)
    on_people = []
    every = max(config.mine_people_every, 1)
    if thermal_only:
        people = vdata.thermal_train_scenes(data_root, config.scene_limit)
    else:
        people = vdata.people_photos(
            data_root, config.lfw_limit, config.scene_limit, config.scene_limit
        )
    people = people[round_index % every :: every]
    by_shape: dict[tuple, list] = {}
    for photo in people:
        by_shape.setdefault((photo[1].split("/")[0], photo[0].shape), []).append(photo)
    for (kind, _shape), photos in by_shape.items():
        # Equal-size photos (LFW, mosaics, thermal frames) are scored in batches.
        found = (thermal_detector if kind == "thermal" else photo_detector).detect_frames(
            np.stack([img for img, _, _ in photos])
        )
        for (img, _name, faces), detections in zip(photos, found, strict=True):
            for d in detections:
                if vdata._iou_with(d.box, faces) < vdata.CONTEXT_NEGATIVE_MAX_IOU:
                    on_people.append((d.score, vdata._to_u8(crop_to_window(img, d.box))))
    from_scenes = best(on_scenes, config.hard_negatives // 2)
    found = from_scenes + best(on_people, config.hard_negatives - len(from_scenes))
    _log(
        f"mined {len(found)} hard negatives ({len(on_scenes)} false detections on scenes, "
        f"{len(on_people)} on photos of people)"
    )
    if not found:
        return np.zeros((0, vdata.WINDOW_ROWS, vdata.WINDOW_COLS), np.uint8)
    return np.stack([w for _, w in found])


def _mines_after(config: TrainConfig, epoch: int) -> bool:
    """Whether hard negatives are mined after (1-based) ``epoch``."""
    first = config.mine_after_epoch
    if not first or epoch < first or epoch >= config.epochs:
        return False  # nothing would train on negatives mined after the last epoch
    if epoch == first:
        return True
    return bool(config.mine_every) and (epoch - first) % config.mine_every == 0


def _step_size(config: TrainConfig, progress: float) -> float:
    """Adam's step size at ``progress`` (0 → 1) through the run."""
    if config.lr_schedule == "constant":
        return config.learning_rate
    if config.lr_schedule != "cosine":
        raise ValueError(f"lr_schedule must be 'cosine' or 'constant', got {config.lr_schedule!r}")
    floor = 0.02 * config.learning_rate
    return floor + (config.learning_rate - floor) * 0.5 * (1 + np.cos(np.pi * progress))


def _state_blob(model, optimizer) -> dict[str, torch.Tensor]:
    state = {f"model.{k}": v.detach().clone().contiguous() for k, v in model.state_dict().items()}
    for pid, pstate in optimizer.state_dict()["state"].items():
        for k, v in pstate.items():
            t = v if torch.is_tensor(v) else torch.tensor(v)
            state[f"optim.{pid}.{k}"] = t.detach().clone().contiguous().reshape(t.shape)
    return state


def _restore(model, optimizer, state: dict[str, torch.Tensor]) -> None:
    model.load_state_dict({k[6:]: v for k, v in state.items() if k.startswith("model.")})
    opt_state = optimizer.state_dict()
    per: dict[int, dict] = {}
    for k, v in state.items():
        if k.startswith("optim."):
            _, pid, name = k.split(".", 2)
            per.setdefault(int(pid), {})[name] = v
    opt_state["state"] = per
    optimizer.load_state_dict(opt_state)


def save_checkpoint(out_dir: Path, model, optimizer, epoch: int, history: list, hard=None) -> None:
    """Model and optimiser tensors, the hard negatives (when given), then the JSON naming the
    epoch: each file atomic, so a crash leaves the previous epoch's checkpoint whole."""
    from safetensors.torch import save

    from firebot._io import atomic_write_bytes

    atomic_write_bytes(out_dir / "checkpoint.safetensors", save(_state_blob(model, optimizer)))
    if hard is not None:
        save_npz(out_dir / "checkpoint_hard_negatives.npz", windows=hard)
    # The JSON is written last: it names the epoch the tensors above belong to.
    write_json(out_dir / "checkpoint.json", {"epoch": epoch, "history": history})


@flush_denormals()  # subnormal activations and weights take a slow path on many CPUs
def train_detector(
    config: TrainConfig,
    out_dir,
    seed: int = 0,
    data_root=None,
    resume: bool = True,
    progress: bool | None = None,
) -> tuple[torch.nn.Module, ModelCard]:
    """Train (or resume) and write ``out_dir/detector.safetensors`` + card; returns both."""
    from safetensors.torch import load_file
    from tqdm import tqdm

    from firebot._io import prepare_out_dir
    from firebot.seeding import set_seed

    out_dir = prepare_out_dir(out_dir)
    set_seed(seed)
    torch.set_num_threads(config.torch_threads)
    write_json(out_dir / "config.json", {"train": to_dict(config), "seed": seed})
    train = load_or_build_windows(config, out_dir, "train", seed, data_root)
    val = load_or_build_windows(config, out_dir, "val", seed, data_root)

    torch.manual_seed(seed)
    model = build_model(config.arch, config.model)
    optimizer = torch.optim.Adam(
        model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
    )
    start_epoch, history = 0, []
    hard = np.zeros((0, vdata.WINDOW_ROWS, vdata.WINDOW_COLS), np.uint8)
    ckpt = out_dir / "checkpoint.json"
    if resume and ckpt.exists():
        info = json.loads(ckpt.read_text())
        _restore(model, optimizer, load_file(out_dir / "checkpoint.safetensors"))
        with np.load(out_dir / "checkpoint_hard_negatives.npz") as z:
            hard = z["windows"]
        start_epoch, history = int(info["epoch"]), list(info["history"])
        _log(f"resuming from epoch {start_epoch} ({ckpt})")

    aug = vdata.AugmentConfig()
    show = sys.stderr.isatty() if progress is None else progress
    for epoch in range(start_epoch, config.epochs):
        rng = np.random.default_rng([seed, epoch])
        torch.manual_seed(seed * 1000 + epoch)
        windows = np.concatenate([train.windows, hard]) if len(hard) else train.windows
        labels = np.concatenate([train.labels, np.zeros(len(hard), np.int64)])
        n_pos = int(labels.sum())
        # Class weights so faces and non-faces count equally.
        class_weight = torch.tensor(
            [len(labels) / (2 * (len(labels) - n_pos)), len(labels) / (2 * n_pos)],
            dtype=torch.float32,
        )
        order = rng.permutation(len(labels))[: config.windows_per_epoch]
        batches_per_epoch = -(-len(order) // config.batch_size)
        model.train()
        total, correct, seen = 0.0, 0, 0
        bar = tqdm(
            range(0, len(order), config.batch_size),
            desc=f"epoch {epoch + 1}/{config.epochs}",
            disable=not show,
            file=sys.stderr,
            leave=False,
        )
        for batch, start in enumerate(bar):
            # Progress through the run in epochs: hard negatives make later epochs longer,
            # and a resumed run must see the same step sizes.
            progress = (epoch + batch / batches_per_epoch) / config.epochs
            for group in optimizer.param_groups:
                group["lr"] = _step_size(config, progress)
            idx = np.sort(order[start : start + config.batch_size])
            x = torch.from_numpy(vdata.augment_windows(windows[idx], rng, aug))[:, None]
            y = torch.from_numpy(labels[idx])
            logits = model(x)
            loss = F.cross_entropy(logits, y, weight=class_weight)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(idx)
            correct += int((logits.argmax(1) == y).sum())
            seen += len(idx)
            bar.set_postfix(loss=f"{total / seen:.4f}", acc=f"{correct / seen:.3f}")
        bar.close()
        if _mines_after(config, epoch + 1):
            model.eval()
            round_index = sum(_mines_after(config, e) for e in range(1, epoch + 1))
            mined = mine_hard_negatives(model, config, data_root, seed, round_index)
            hard = np.concatenate([hard, mined]) if len(hard) else mined
        metrics = evaluate_model(model, val, config.val_noise_density, seed)
        history.append(
            {
                "epoch": epoch + 1,
                "train_loss": total / max(seen, 1),
                "train_accuracy": correct / max(seen, 1),
                "val": metrics,
                "hard_negatives": int(len(hard)),
            }
        )
        _log(
            f"epoch {epoch + 1}: loss {total / max(seen, 1):.4f}, val clean "
            f"{metrics['clean']['accuracy']:.4f}, val s&p {config.val_noise_density:g} "
            f"{metrics[f'salt_pepper_{config.val_noise_density:g}']['accuracy']:.4f}"
        )
        save_checkpoint(out_dir, model, optimizer, epoch + 1, history, hard)

    model.eval()
    metrics = (
        history[-1]["val"]
        if history
        else evaluate_model(model, val, config.val_noise_density, seed)
    )
    sources, counts = np.unique(train.sources, return_counts=True)
    card = ModelCard(
        arch=config.arch,
        config=to_dict(model.config),
        seed=seed,
        data={
            "train_windows": {str(s): int(c) for s, c in zip(sources, counts, strict=True)},
            "hard_negatives": int(len(hard)),
            "val_windows": int(len(val.labels)),
            "split_rules": {
                "faces_rgbt_val_subjects": f"subject % {vdata.RGBT_VAL_MODULUS} == 0",
                "thermal_train_participants": list(vdata.THERMAL_TRAIN_PARTICIPANTS),
                "thermal_heldout": list(vdata.THERMAL_HELDOUT_PARTICIPANTS) + ["group1"],
                "vifb_val_scenes": list(vdata.VIFB_VAL_SCENES),
                "tno_val_parts": list(vdata.TNO_VAL_PARTS),
                "lfw_val": f"sorted index % {vdata.LFW_VAL_MODULUS} == 0",
            },
        },
        metrics={"val": metrics, "history": history},
        training=to_dict(config),
    )
    save_model(model, out_dir / "detector.safetensors", card)
    return model, card
