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

import weakref

import numpy as np
import torch
from torch.nn import functional as F

from firebot.detection.cnn import WINDOW_COLS, WINDOW_ROWS, DeepCNN, PaperCNN, max_pool2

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


USE_MKLDNN = torch.backends.mkldnn.is_available()
"""Run ``conv_score_map`` on oneDNN (MKL-DNN) tensors: the same convolution kernels as the
plain path without its per-layer layout conversions (measured 1.4× faster on a 312×416
level, scores equal). Set False to run ``model.score_map`` itself (the tests compare both)."""

_MKLDNN_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _weights_key(model) -> tuple:
    # A parameter's _version counts its in-place changes (optimiser steps, load_state_dict),
    # so a cached copy is rebuilt whenever the model's weights change. Read straight from
    # the convolutions (model.parameters() costs ~0.3 ms a call, twice per pyramid level).
    layers = [model.conv1, model.conv2, model.head]
    if hasattr(model, "conv3"):
        layers.append(model.conv3)
    return tuple((t.data_ptr(), t._version) for m in layers for t in (m.weight, m.bias))


class _OneDnnConv:
    """A Conv2d's weights reordered once for oneDNN; called on oneDNN tensors (what
    ``torch.utils.mkldnn.MkldnnConv2d`` does, without its deprecated TorchScript)."""

    def __init__(self, layer: torch.nn.Conv2d):
        self.args = (list(layer.padding), list(layer.stride), list(layer.dilation), layer.groups)
        weight = layer.weight.detach().to_mkldnn()
        self.weight = torch._C._nn.mkldnn_reorder_conv2d_weight(weight, *self.args)
        self.bias = layer.bias.detach().to_mkldnn()

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return torch.mkldnn_convolution(x, self.weight, self.bias, *self.args)


def _mkldnn_layers(model):
    """The layers of ``model.score_map`` (or of ``BoxCNN`` after its stem) as oneDNN modules,
    in order, or None when the model is not one of the fully convolutional nets (then the
    plain path runs)."""
    from firebot.detection.cnn import BoxCNN, ProposalCNN

    if not isinstance(model, (DeepCNN, ProposalCNN, BoxCNN)) or model.training:
        return None
    key = _weights_key(model)
    cached = _MKLDNN_CACHE.get(model)
    if cached is not None and cached[0] == key:
        return cached[1]

    def conv(layer):
        return _OneDnnConv(layer)

    # ReLU after the 2×2 max pooling instead of before: equal values (ReLU is monotone),
    # a quarter of the work.
    if isinstance(model, (DeepCNN, BoxCNN)):
        plan = [(conv(model.conv1), True), (conv(model.conv2), True), (conv(model.conv3), False)]
    else:
        plan = [(conv(model.conv1), True), (conv(model.conv2), False)]
    layers = (plan, conv(model.head))
    _MKLDNN_CACHE[model] = (key, layers)
    return layers


def head_logit_diff(head: torch.nn.Conv2d, x: torch.Tensor) -> torch.Tensor:
    """The two-class head's (face − non-face) logit on dense maps (N, C, h, w) → (N, h', w').

    Only the difference of the two logits matters (softmax(l)[1] = sigmoid(l1 − l0)), so the
    head is one output channel: one matrix product (taps × C) @ (C × h·w) and a sum of the
    taps' shifted maps. oneDNN's convolution with 2 output channels runs at a fifth of its
    usual rate; this is 4-5× faster on the proposal net's largest level (equal to 1e-5)."""
    kr, kc = head.kernel_size
    n, c, h, w = x.shape
    weight = head.weight[1] - head.weight[0]  # (C, kr, kc)
    taps = weight.permute(1, 2, 0).reshape(kr * kc, c)  # (kr·kc, C)
    per_tap = torch.matmul(taps, x.reshape(n, c, h * w)).reshape(n, kr, kc, h, w)
    out_r, out_c = h - kr + 1, w - kc + 1
    out = per_tap[:, 0, 0, :out_r, :out_c] + (head.bias[1] - head.bias[0])
    for i in range(kr):
        for j in range(kc):
            if i or j:
                out += per_tap[:, i, j, i : i + out_r, j : j + out_c]
    return out  # (N, h', w')


def _mkldnn_features(plan, x: torch.Tensor) -> torch.Tensor:
    """The layers before the head, on oneDNN tensors (in and out)."""
    y = x.to_mkldnn()
    for layer, pool in plan:
        y = layer(y)
        if pool:
            y = F.max_pool2d(y, 2)  # floor, like cnn.max_pool2
        y = F.relu(y)
    return y


def _mkldnn_logits(layers, x: torch.Tensor) -> torch.Tensor:
    plan, head = layers
    return head(_mkldnn_features(plan, x)).to_dense()


def _mkldnn_logit_diff(model, layers, x: torch.Tensor) -> torch.Tensor:
    return head_logit_diff(model.head, _mkldnn_features(layers[0], x).to_dense())


@torch.inference_mode()
def conv_score_map(model, pooled: np.ndarray) -> np.ndarray:
    """Face probabilities of a fully convolutional net (DeepCNN / ProposalCNN) on stem-pooled
    images (N, h, w) → (N, h', w')."""
    x = torch.from_numpy(np.ascontiguousarray(pooled, dtype=np.float32))[:, None]
    layers = _mkldnn_layers(model) if USE_MKLDNN else None
    if layers is None:
        logits = model.score_map(x)  # (N, 2, h', w')
        diff = logits[:, 1] - logits[:, 0]
    else:
        diff = _mkldnn_logit_diff(model, layers, x)  # (N, h', w')
    diff = diff.double().numpy()
    return (1.0 / (1.0 + np.exp(-diff))).astype(np.float32)  # softmax(l)[1] = sigmoid(l1 - l0)


def _dense_layer(model: DeepCNN, index: int, x: torch.Tensor) -> torch.Tensor:
    """Layer ``index`` (0: conv1, 1: conv2, 2: conv3) of a DeepCNN with its pooling and ReLU,
    dense over (1, c, h, w) → (1, c', h', w') (ReLU after the pooling: the same values)."""
    layer = (model.conv1, model.conv2, model.conv3)[index]
    pool = index < 2
    layers = _mkldnn_layers(model) if USE_MKLDNN else None
    if layers is None:
        y = layer(x)
        return F.relu(max_pool2(y) if pool else y)
    y = layers[0][index][0](x.to_mkldnn())
    return F.relu(F.max_pool2d(y, 2) if pool else y).to_dense()


def _channels_last_table(x: torch.Tensor) -> torch.Tensor:
    """(1, c, h, w) → (h·w, c): one row of channels per map entry."""
    return x[0].permute(1, 2, 0).reshape(-1, x.shape[1]).contiguous()


DENSE_FRACTION = 0.7
"""In ``deep_scores_at``, a layer runs densely (oneDNN convolution) instead of as a gathered
matrix product when the asked windows read more than this fraction of its output map
(measured: a gathered product costs about 1.3× a dense convolution per output entry)."""


def _offsets(rows: int, cols: int, width: int) -> np.ndarray:
    """Flat offsets of a rows × cols block's entries in a map ``width`` entries wide."""
    return (np.arange(rows)[:, None] * width + np.arange(cols)[None]).ravel()


def _spread(flat: np.ndarray, width: int, rows: int, cols: int, new_width: int, stride: int = 1):
    """Sorted unique flat indices (in a map ``new_width`` wide) of the rows × cols blocks at
    ``stride``·(r, c) for every entry (r, c) of ``flat`` (a map ``width`` wide)."""
    r, c = np.divmod(flat, width)
    base = stride * r * new_width + stride * c
    mask = np.zeros(int(base.max()) + (rows - 1) * new_width + cols, bool)
    for offset in _offsets(rows, cols, new_width):
        mask[base + offset] = True
    return np.flatnonzero(mask)


def _slots(flat: np.ndarray, size: int) -> np.ndarray:
    slot = np.full(size, -1, dtype=np.int64)
    slot[flat] = np.arange(len(flat))
    return slot


def _sparse_conv(table, slot, out_flat, out_width, in_width, layer) -> torch.Tensor:
    """A valid convolution (plus bias) evaluated only at the output entries ``out_flat`` as one
    matrix product; the input is the rows of ``table`` (entries, channels) found through
    ``slot`` (input flat index → row)."""
    kr, kc = layer.kernel_size
    r, c = np.divmod(out_flat, out_width)
    taps = (r * in_width + c)[:, None] + _offsets(kr, kc, in_width)
    taps = torch.from_numpy(taps.ravel() if slot is None else slot[taps.ravel()])
    # (K, taps · channels), taps row-major
    patches = torch.index_select(table, 0, taps).reshape(len(out_flat), -1)
    weight = layer.weight.permute(0, 2, 3, 1).reshape(layer.out_channels, -1)
    return torch.addmm(layer.bias, patches, weight.t())


SPARSE_FIRST_LAYER_FRACTION = 0.6
"""``deep_scores_at`` runs the first convolution on the separate rectangles that groups of
asked windows cover, instead of on the one rectangle around them all, when those cover less
than this fraction of it (the layer is memory-bound: 24 channels at the level's resolution)."""


def _groups(index: np.ndarray, gap: int) -> list[np.ndarray]:
    """Positions of ``index`` split where consecutive sorted values differ by more than gap."""
    order = np.argsort(index, kind="stable")
    breaks = np.flatnonzero(np.diff(index[order]) > gap) + 1
    return np.split(order, breaks)


def _first_layer_at(model: DeepCNN, sub: np.ndarray, ii, jj, step: int, hk: int, wk: int):
    """conv1 + 2×2 max pooling + ReLU of ``sub`` (1, c1, h1, w1), computed only on the
    rectangles the windows at map entries (ii, jj) read (zero elsewhere, never read).

    Windows whose rows (then columns) are more than a window apart form separate groups;
    each group's rectangle starts at a multiple of the map step, so the pooling grid and
    every value equal the dense layer's."""
    x = torch.from_numpy(np.ascontiguousarray(sub))[None, None]
    rects = []
    for rows in _groups(ii, (hk - 1) // step):
        for cols in _groups(jj[rows], (wk - 1) // step):
            members = rows[cols]
            i0, i1 = int(ii[members].min()), int(ii[members].max())
            j0, j1 = int(jj[members].min()), int(jj[members].max())
            rects.append((step * i0, step * i1 + hk, step * j0, step * j1 + wk))
    area = sum((b - a) * (d - c) for a, b, c, d in rects)
    if len(rects) == 1 or area >= SPARSE_FIRST_LAYER_FRACTION * sub.size:
        return _dense_layer(model, 0, x)
    h1, w1 = (sub.shape[0] - 2) // 2, (sub.shape[1] - 2) // 2
    out = torch.zeros((1, model.conv1.out_channels, h1, w1))
    for a, b, c, d in rects:
        block = _dense_layer(model, 0, x[:, :, a:b, c:d])  # a, c even: the same grid
        out[:, :, a // 2 : a // 2 + block.shape[2], c // 2 : c // 2 + block.shape[3]] = block
    return out


@torch.inference_mode()
def deep_scores_at(model: DeepCNN, pooled_frame: np.ndarray, ii, jj) -> np.ndarray:
    """``deep_fast_scores(model, pooled_frame)[ii, jj]`` computing only what those entries read.

    The cascade asks for the deep score of a few percent of a level's windows, spread over the
    whole level. The first convolution runs densely on the rectangle around them (cut at
    multiples of the map stride: the same pooling grid, the same values); conv2, conv3 and the
    head, written as matrix products over gathered taps, run only at the entries the asked
    windows read (about a third to two thirds of each map on textured scenes) unless that is
    most of the map (``DENSE_FRACTION``). Equal to the dense map up to float rounding
    (≤ 1e-6)."""
    if not isinstance(model, DeepCNN):
        raise TypeError(f"deep_scores_at needs a DeepCNN, got {type(model).__name__}")
    ii, jj = np.asarray(ii, dtype=np.int64), np.asarray(jj, dtype=np.int64)
    if len(ii) == 0:
        return np.zeros(0, np.float32)
    cfg = model.config
    step = cfg.map_stride // cfg.stem_pool
    hk, wk = cfg.window_rows // cfg.stem_pool, cfg.window_cols // cfg.stem_pool
    pooled_frame = check_frame(pooled_frame, hk, wk)
    r0, c0, r1, c1 = int(ii.min()), int(jj.min()), int(ii.max()), int(jj.max())
    if step * r1 + hk > pooled_frame.shape[0] or step * c1 + wk > pooled_frame.shape[1]:
        raise ValueError("asked for a window that does not fit in the frame")
    sub = pooled_frame[step * r0 : step * r1 + hk, step * c0 : step * c1 + wk]
    ii, jj = ii - r0, jj - c0
    pool1 = _first_layer_at(model, sub, ii, jj, step, hk, wk)  # (1, c1, h1, w1)
    h1, w1 = pool1.shape[2:]
    conv2, conv3, head = model.conv2, model.conv3, model.head
    # Map sizes: conv2 output, pool2 output (= conv3 input), conv3 output (= head input).
    h2, w2 = h1 - conv2.kernel_size[0] + 1, w1 - conv2.kernel_size[1] + 1
    hp, wp = h2 // 2, w2 // 2
    h3, w3 = hp - conv3.kernel_size[0] + 1, wp - conv3.kernel_size[1] + 1
    # Backwards: which entries of each map the asked windows read.
    need3 = _spread(ii * w3 + jj, w3, *head.kernel_size, w3)
    needp = _spread(need3, w3, *conv3.kernel_size, wp)
    need2 = _spread(needp, wp, 2, 2, w2, stride=2)
    # Forwards: each layer dense or at the needed entries only (the head always sparse).
    if len(need2) > DENSE_FRACTION * h2 * w2:
        pool2 = _dense_layer(model, 1, pool1)  # (1, c2, hp, wp)
        if len(need3) > DENSE_FRACTION * h3 * w3:
            out3, slot3 = _channels_last_table(_dense_layer(model, 2, pool2)), None
        else:
            table = _channels_last_table(pool2)
            out3 = torch.relu_(_sparse_conv(table, None, need3, w3, wp, conv3))
            slot3 = _slots(need3, h3 * w3)
    else:
        out2 = _sparse_conv(_channels_last_table(pool1), None, need2, w2, w1, conv2)
        slot2 = _slots(need2, h2 * w2)
        r, c = np.divmod(needp, wp)
        quads = slot2[((2 * r * w2 + 2 * c)[:, None] + _offsets(2, 2, w2)).ravel()]
        quads = torch.index_select(out2, 0, torch.from_numpy(quads))
        pool2 = torch.relu_(quads.reshape(len(needp), 4, -1).amax(dim=1))  # 2×2 max, ReLU
        out3 = torch.relu_(_sparse_conv(pool2, _slots(needp, hp * wp), need3, w3, wp, conv3))
        slot3 = _slots(need3, h3 * w3)
    logits = _sparse_conv(out3, slot3, ii * w3 + jj, w3, w3, head)  # (P, 2)
    diff = (logits[:, 1] - logits[:, 0]).double().numpy()
    return (1.0 / (1.0 + np.exp(-diff))).astype(np.float32)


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
    if factor == 2 and frame.dtype == np.float32:
        # The cascade's hot case: four strided slices, summed pairwise like numpy's mean
        # below (bit-identical), without its slow reduction over non-adjacent axes.
        top = frame[0:r:2, 0:c:2] + frame[0:r:2, 1:c:2]
        bottom = frame[1:r:2, 0:c:2] + frame[1:r:2, 1:c:2]
        return (top + bottom) / np.float32(4)
    return (
        frame[:r, :c]
        .reshape(r // factor, factor, c // factor, factor)
        .mean(axis=(1, 3), dtype=np.float32)
    )


def crop_to_window(grey: np.ndarray, box, out_shape=(WINDOW_ROWS, WINDOW_COLS)) -> np.ndarray:
    """Crop box (x0, y0, x1, y1) pixels (may run past the edges: replicated) and resize to
    ``out_shape`` (rows × columns) with area/linear interpolation; float32 [0, 1]."""
    import cv2

    x0, y0, x1, y1 = (float(v) for v in box)
    rows, cols = out_shape
    # An affine map box → window keeps sub-pixel placement and handles borders in one call.
    sx, sy = cols / max(x1 - x0, 1e-6), rows / max(y1 - y0, 1e-6)
    M = np.array([[sx, 0, -x0 * sx], [0, sy, -y0 * sy]], dtype=np.float64)
    shrink = sx < 1 and sy < 1
    src = np.asarray(grey, np.float32)
    if shrink and min(sx, sy) < 0.7:
        # Pre-blur by area resize so downsampling does not alias (warpAffine has no INTER_AREA).
        f = min(sx, sy) * 1.25
        small = cv2.resize(src, None, fx=f, fy=f, interpolation=cv2.INTER_AREA)
        M[:, :2] /= f
        src = small
    out = cv2.warpAffine(
        src, M, (cols, rows), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
    return np.clip(out, 0.0, 1.0)
