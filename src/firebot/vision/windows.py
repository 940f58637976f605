"""Sliding windows: the paper's geometry, a slow crop-every-window reference and a fast path.

The paper slides a 130×150 window (columns × rows) over the frame, 13 columns and 15 rows per
step, and classifies each crop. ``reference_scores`` does exactly that. ``paper_fast_scores``
shares the work between windows:

1. convolution + ReLU over the whole frame once (a valid 5×5 convolution at a window's pixels
   is the same as on the crop);
2. 2×2 max pooling at four phase offsets (0/1 rows, 0/1 columns): the paper's strides 13 and 15
   are odd, so every other window starts on an odd pixel and needs the pooling grid shifted by
   one; a window starting at (r, c) reads the phase (r % 2, c % 2) map from ((r - r%2)/2,
   (c - c%2)/2);
3. the fully connected layer applied as a convolution with a 73×63 kernel (its weights
   reshaped) over each phase map, strided so that it lands only on the windows of that phase.

The deep variant is fully convolutional by construction: ``deep_fast_scores`` runs it on the
stem-pooled frame and returns a score map on a grid of ``map_stride`` (20) pixels.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F

from firebot.vision.cnn import WINDOW_COLS, WINDOW_ROWS, DeepCNN, PaperCNN

PAPER_STRIDE_ROWS = 15
"""Rows per window step (paper: 15)."""
PAPER_STRIDE_COLS = 13
"""Columns per window step (paper: 13)."""


def check_frame(frame: np.ndarray, min_rows: int = WINDOW_ROWS, min_cols: int = WINDOW_COLS):
    """A grey float frame (rows × columns) at least one window big; float32 contiguous."""
    frame = np.asarray(frame)
    if frame.ndim != 2:
        raise ValueError(f"frame must be grey rows × columns, got shape {frame.shape}")
    if not np.issubdtype(frame.dtype, np.floating):
        raise TypeError(f"frame must be float in [0, 1], got dtype {frame.dtype}")
    if frame.shape[0] < min_rows or frame.shape[1] < min_cols:
        raise ValueError(
            f"frame {frame.shape[0]}×{frame.shape[1]} (rows × columns) is smaller than one "
            f"{min_rows}×{min_cols} window"
        )
    return np.ascontiguousarray(frame, dtype=np.float32)


def window_origins(length: int, window: int, stride: int) -> np.ndarray:
    """Start pixels of windows of size ``window`` every ``stride`` pixels along ``length``."""
    if length < window:
        return np.zeros(0, dtype=np.int64)
    return np.arange(0, length - window + 1, stride, dtype=np.int64)


def crop_windows(frame: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Every window at the grid rows × cols, as (len(rows)·len(cols), 150, 130) — a copy."""
    view = np.lib.stride_tricks.sliding_window_view(frame, (WINDOW_ROWS, WINDOW_COLS))
    return np.ascontiguousarray(view[rows][:, cols].reshape(-1, WINDOW_ROWS, WINDOW_COLS))


@torch.no_grad()
def reference_scores(
    model,
    frame: np.ndarray,
    stride_rows: int = PAPER_STRIDE_ROWS,
    stride_cols: int = PAPER_STRIDE_COLS,
    batch: int = 64,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Crop every window and classify it: (face probabilities (nr, nc), row origins, col origins)."""
    frame = check_frame(frame)
    rows = window_origins(frame.shape[0], WINDOW_ROWS, stride_rows)
    cols = window_origins(frame.shape[1], WINDOW_COLS, stride_cols)
    model.eval()
    probs = []
    view = np.lib.stride_tricks.sliding_window_view(frame, (WINDOW_ROWS, WINDOW_COLS))
    for r in rows:
        crops = np.ascontiguousarray(view[r, cols])  # (nc, 150, 130)
        for i in range(0, len(crops), batch):
            x = torch.from_numpy(crops[i : i + batch])[:, None]
            probs.append(F.softmax(model(x), dim=1)[:, 1])
    scores = torch.cat(probs).numpy().reshape(len(rows), len(cols))
    return scores, rows, cols


def _phase_progression(origins: np.ndarray, phase: int) -> tuple[np.ndarray, int, int]:
    """Origins of one parity → (mask of them, first pooled index, pooled step)."""
    mask = origins % 2 == phase
    pooled = (origins[mask] - phase) // 2
    if len(pooled) == 0:
        return mask, 0, 1
    steps = np.diff(pooled)
    step = int(steps[0]) if len(steps) else 1
    if len(steps) and not np.all(steps == step):
        raise ValueError("window origins of one parity must be evenly spaced")
    return mask, int(pooled[0]), max(step, 1)


@torch.no_grad()
def paper_fast_scores(
    model: PaperCNN,
    frame: np.ndarray,
    stride_rows: int = PAPER_STRIDE_ROWS,
    stride_cols: int = PAPER_STRIDE_COLS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The same output as ``reference_scores`` for the paper's network, sharing the convolution."""
    frame = check_frame(frame)
    cfg = model.config
    if cfg.pool != 2:
        raise ValueError("the phase-pooling fast path is written for 2×2 pooling")
    rows = window_origins(frame.shape[0], WINDOW_ROWS, stride_rows)
    cols = window_origins(frame.shape[1], WINDOW_COLS, stride_cols)
    model.eval()
    feats = model.features(torch.from_numpy(frame)[None, None])  # (1, 20, H-4, W-4)
    # 2×2 maximum at every pixel (stride 1); phase (pr, pc) pooled map = every other entry from
    # (pr, pc), identical to max_pool2d(feats[..., pr:, pc:], 2).
    pair_max = torch.maximum(feats[:, :, :-1], feats[:, :, 1:])
    shift_max = torch.maximum(pair_max[..., :-1], pair_max[..., 1:])  # (1, 20, H-5, W-5)
    weight, bias = model.fc_as_conv_weight()  # (2, 20, 73, 63), (2,)
    # Face probability = softmax(l)[1] = sigmoid(l1 - l0): one output channel is enough.
    w_diff = (weight[1] - weight[0])[None].contiguous(memory_format=torch.channels_last)
    b_diff = (bias[1] - bias[0]).reshape(1)
    logit_diff = np.zeros((len(rows), len(cols)), np.float32)
    for pr in (0, 1):
        mask_r, start_r, step_r = _phase_progression(rows, pr)
        if not mask_r.any():
            continue
        for pc in (0, 1):
            mask_c, start_c, step_c = _phase_progression(cols, pc)
            if not mask_c.any():
                continue
            pooled = shift_max[:, :, pr::2, pc::2][:, :, start_r:, start_c:]
            # Channels-last makes the large-kernel convolution read contiguous memory.
            pooled = pooled.contiguous(memory_format=torch.channels_last)
            out = F.conv2d(pooled, w_diff, b_diff, stride=(step_r, step_c))[0, 0]
            n_r, n_c = int(mask_r.sum()), int(mask_c.sum())
            logit_diff[np.ix_(mask_r, mask_c)] = out[:n_r, :n_c].numpy()
    scores = 1.0 / (1.0 + np.exp(-logit_diff.astype(np.float64)))
    return scores.astype(np.float32), rows, cols


@torch.no_grad()
def conv_score_map(model, pooled: np.ndarray) -> np.ndarray:
    """Face probabilities of a fully convolutional net (DeepCNN / ProposalCNN) on stem-pooled
    images (N, h, w) → (N, h', w')."""
    x = torch.from_numpy(np.ascontiguousarray(pooled, dtype=np.float32))[:, None]
    logits = model.score_map(x)  # (N, 2, h', w')
    diff = (logits[:, 1] - logits[:, 0]).double().numpy()
    return (1.0 / (1.0 + np.exp(-diff))).astype(np.float32)  # softmax(l)[1] = sigmoid(l1 - l0)


def deep_fast_scores(model, pooled_frame: np.ndarray) -> np.ndarray:
    """Face probabilities (h', w') of a fully convolutional net on a frame already
    average-pooled by ``stem_pool`` (entry (i, j) is the window whose pooled origin is
    (s·i, s·j), s = map_stride / stem_pool)."""
    cfg = model.config
    hk, wk = cfg.window_rows // cfg.stem_pool, cfg.window_cols // cfg.stem_pool
    pooled_frame = check_frame(pooled_frame, hk, wk)
    return conv_score_map(model, pooled_frame[None])[0]


@torch.no_grad()
def deep_reference_scores(model: DeepCNN, frame: np.ndarray, batch: int = 64):
    """Crop every full-resolution window at the deep net's grid (``map_stride`` pixels) and
    classify it; the reference for ``deep_fast_scores(avg_pool(frame, stem_pool))``."""
    frame = check_frame(frame)
    s = model.config.map_stride
    rows = window_origins(frame.shape[0], WINDOW_ROWS, s)
    cols = window_origins(frame.shape[1], WINDOW_COLS, s)
    crops = crop_windows(frame, rows, cols)
    model.eval()
    probs = [
        F.softmax(model(torch.from_numpy(crops[i : i + batch])[:, None]), dim=1)[:, 1]
        for i in range(0, len(crops), batch)
    ]
    return torch.cat(probs).numpy().reshape(len(rows), len(cols)), rows, cols


def block_mean(frame: np.ndarray, factor: int) -> np.ndarray:
    """Non-overlapping ``factor``×``factor`` means (the deep net's stem), trailing pixels cut."""
    r, c = frame.shape[0] // factor * factor, frame.shape[1] // factor * factor
    return (
        frame[:r, :c]
        .reshape(r // factor, factor, c // factor, factor)
        .mean(axis=(1, 3), dtype=np.float32)
    )
