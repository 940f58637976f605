"""The face/non-face CNNs: the paper's network exactly, and a deeper fully-convolutional variant.

Both take a grey window of 150 rows × 130 columns in [0, 1] (the paper's window: 130 wide, 150
high) and return two logits (non-face, face); ``face_probability`` applies the softmax.

- ``PaperCNN`` is the paper's seven-layer network: input 1×150×130 → convolution with 20 kernels
  of 5×5 → ReLU → 2×2 max pooling → fully connected to 2 → softmax → threshold.
- ``BoxCNN`` (``refine.py``) has ``DeepCNN``'s layers with a 4-number head: how far the
  face it sees lies from the window's centre and how much bigger or smaller it is.
- ``DeepCNN`` (the default detector) first averages 5×5 blocks (the window becomes 30×26, which is
  what lets the pyramid find 40 px faces without upscaling the frame), then three 3×3
  convolution + ReLU stages with two 2×2 max poolings and a final convolution whose kernel covers
  the whole remaining map (a fully connected layer written as a convolution), so the same module
  runs on a whole frame and returns a score map.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from firebot.config import from_dict, to_dict

WINDOW_ROWS = 150
"""Window height in pixels (paper: 150)."""
WINDOW_COLS = 130
"""Window width in pixels (paper: 130)."""


@dataclass
class PaperCNNConfig:
    """The paper's network (its layer list: input, convolution, ReLU, pooling, FC, softmax, output)."""

    window_rows: int = WINDOW_ROWS
    """Input window height (paper: 150 rows)."""
    window_cols: int = WINDOW_COLS
    """Input window width (paper: 130 columns)."""
    n_kernels: int = 20
    """Convolution kernels (paper: 20)."""
    kernel_size: int = 5
    """Convolution kernel side (paper: 5×5), no padding."""
    pool: int = 2
    """Max-pooling side and stride (paper: 2×2)."""
    threshold: float = 0.5
    """Face when softmax face probability ≥ threshold (paper: a classification threshold)."""

    def pooled_shape(self) -> tuple[int, int]:
        rows = (self.window_rows - self.kernel_size + 1) // self.pool
        cols = (self.window_cols - self.kernel_size + 1) // self.pool
        return rows, cols


@dataclass
class DeepCNNConfig:
    """The stronger, fully-convolutional variant (not in the paper)."""

    window_rows: int = WINDOW_ROWS
    """Input window height (same window as the paper's: 150 rows)."""
    window_cols: int = WINDOW_COLS
    """Input window width (same window as the paper's: 130 columns)."""
    stem_pool: int = 5
    """Average-pool the window by this factor first (150×130 → 30×26)."""
    channels: tuple[int, int, int] = (24, 48, 96)
    """Channels of the three 3×3 convolution stages."""
    dropout: float = 0.2
    """Dropout before the final (fully connected as convolution) layer, training only."""
    threshold: float = 0.5
    """Face when softmax face probability ≥ threshold."""

    def head_kernel(self) -> tuple[int, int]:
        """Spatial size of the last feature map = kernel of the FC-as-convolution layer."""
        rows = self.window_rows // self.stem_pool
        cols = self.window_cols // self.stem_pool
        rows, cols = (rows - 2) // 2, (cols - 2) // 2
        rows, cols = (rows - 2) // 2, (cols - 2) // 2
        return rows - 2, cols - 2

    @property
    def map_stride(self) -> int:
        """Stride of the score map in window pixels (stem × two poolings)."""
        return self.stem_pool * 4


@dataclass
class ProposalCNNConfig:
    """The cascade's cheap first stage (not in the paper): coarse, fully convolutional."""

    window_rows: int = WINDOW_ROWS
    """Input window height (same window as the paper's: 150 rows)."""
    window_cols: int = WINDOW_COLS
    """Input window width (same window as the paper's: 130 columns)."""
    stem_pool: int = 10
    """Average-pool the window by this factor first (150×130 → 15×13)."""
    channels: tuple[int, int] = (16, 32)
    """Channels of the two 3×3 convolution stages."""
    threshold: float = 0.5
    """Face when softmax face probability ≥ threshold (the cascade uses a lower one)."""

    def head_kernel(self) -> tuple[int, int]:
        rows = (self.window_rows // self.stem_pool - 2) // 2 - 2
        cols = (self.window_cols // self.stem_pool - 2) // 2 - 2
        return rows, cols

    @property
    def map_stride(self) -> int:
        """Stride of the score map in window pixels (stem × one pooling)."""
        return self.stem_pool * 2


@dataclass
class BoxCNNConfig:
    """The box refinement network (not in the paper): ``DeepCNN``'s layers, 4 outputs."""

    window_rows: int = WINDOW_ROWS
    """Input window height (the detector's window: 150 rows)."""
    window_cols: int = WINDOW_COLS
    """Input window width (the detector's window: 130 columns)."""
    stem_pool: int = 5
    """Average-pool the window by this factor first (150×130 → 30×26)."""
    channels: tuple[int, int, int] = (24, 48, 96)
    """Channels of the three 3×3 convolution stages."""

    def head_kernel(self) -> tuple[int, int]:
        return DeepCNNConfig(self.window_rows, self.window_cols, self.stem_pool).head_kernel()


def max_pool2(x: torch.Tensor) -> torch.Tensor:
    """2×2 max pooling, stride 2, floor — the same values as ``F.max_pool2d(x, 2)``, written as
    two strided maxima because that is about 10× faster on CPU for these small maps."""
    h2, w2 = x.shape[-2] // 2, x.shape[-1] // 2
    rows = torch.maximum(x[..., 0 : 2 * h2 : 2, :], x[..., 1 : 2 * h2 : 2, :])
    return torch.maximum(rows[..., 0 : 2 * w2 : 2], rows[..., 1 : 2 * w2 : 2])


class PaperCNN(nn.Module):
    """The paper's network; ``forward`` takes (B, 1, 150, 130) and returns logits (B, 2)."""

    arch = "paper"

    def __init__(self, config: PaperCNNConfig | None = None):
        super().__init__()
        self.config = config = config or PaperCNNConfig()
        pr, pc = config.pooled_shape()
        self.conv = nn.Conv2d(1, config.n_kernels, config.kernel_size)
        self.fc = nn.Linear(config.n_kernels * pr * pc, 2)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """Convolution + ReLU (before pooling); works on any frame size."""
        return F.relu(self.conv(x))  # (B, 20, H-4, W-4)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.features(x)  # (B, 20, 146, 126)
        x = F.max_pool2d(x, self.config.pool)  # (B, 20, 73, 63)
        return self.fc(x.flatten(1))  # (B, 2)

    def fc_as_conv_weight(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The FC layer reshaped to a convolution over the pooled map: (2, 20, 73, 63), (2,)."""
        pr, pc = self.config.pooled_shape()
        return self.fc.weight.view(2, self.config.n_kernels, pr, pc), self.fc.bias


class DeepCNN(nn.Module):
    """The deeper variant; ``forward`` takes (B, 1, 150, 130) and returns logits (B, 2).

    ``score_map`` runs the same layers on a frame that is already average-pooled by ``stem_pool``
    and returns logits at every window position on a grid of ``map_stride`` pixels.
    """

    arch = "deep"

    def __init__(self, config: DeepCNNConfig | None = None):
        super().__init__()
        self.config = config = config or DeepCNNConfig()
        c1, c2, c3 = config.channels
        self.conv1 = nn.Conv2d(1, c1, 3)
        self.conv2 = nn.Conv2d(c1, c2, 3)
        self.conv3 = nn.Conv2d(c2, c3, 3)
        self.dropout = nn.Dropout(config.dropout)
        self.head = nn.Conv2d(c3, 2, config.head_kernel())

    def score_map(self, pooled: torch.Tensor) -> torch.Tensor:
        """(B, 1, h, w) stem-pooled frame → logits (B, 2, h', w') on the map grid."""
        x = max_pool2(F.relu(self.conv1(pooled)))  # (B, c1, 14, 12) for a window
        x = max_pool2(F.relu(self.conv2(x)))  # (B, c2, 6, 5)
        x = F.relu(self.conv3(x))  # (B, c3, 4, 3)
        return self.head(self.dropout(x))  # (B, 2, 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.avg_pool2d(x, self.config.stem_pool)  # (B, 1, 30, 26)
        return self.score_map(x).flatten(1)  # (B, 2)


class ProposalCNN(nn.Module):
    """The cascade's first stage; ``forward`` takes (B, 1, 150, 130) and returns logits (B, 2).

    ``score_map`` takes a frame average-pooled by ``stem_pool`` (10) and returns logits on a
    grid of ``map_stride`` (20) window pixels — the same grid as ``DeepCNN``'s.
    """

    arch = "proposal"

    def __init__(self, config: ProposalCNNConfig | None = None):
        super().__init__()
        self.config = config = config or ProposalCNNConfig()
        c1, c2 = config.channels
        self.conv1 = nn.Conv2d(1, c1, 3)
        self.conv2 = nn.Conv2d(c1, c2, 3)
        self.head = nn.Conv2d(c2, 2, config.head_kernel())

    def score_map(self, pooled: torch.Tensor) -> torch.Tensor:
        """(B, 1, h, w) stem-pooled frame → logits (B, 2, h', w')."""
        x = max_pool2(F.relu(self.conv1(pooled)))  # (B, c1, 6, 5) for a window
        x = F.relu(self.conv2(x))  # (B, c2, 4, 3)
        return self.head(x)  # (B, 2, 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.avg_pool2d(x, self.config.stem_pool)  # (B, 1, 15, 13)
        return self.score_map(x).flatten(1)  # (B, 2)


class BoxCNN(nn.Module):
    """Box offsets of a window; ``forward`` takes (B, 1, 150, 130) and returns (B, 4):
    (face centre − window centre) / window size in x and y, and log(face size / window
    size) in x and y (``boxes.apply_offsets`` turns them into a box)."""

    arch = "box"

    def __init__(self, config: BoxCNNConfig | None = None):
        super().__init__()
        self.config = config = config or BoxCNNConfig()
        c1, c2, c3 = config.channels
        self.conv1 = nn.Conv2d(1, c1, 3)
        self.conv2 = nn.Conv2d(c1, c2, 3)
        self.conv3 = nn.Conv2d(c2, c3, 3)
        self.head = nn.Conv2d(c3, 4, config.head_kernel())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.avg_pool2d(x, self.config.stem_pool)  # (B, 1, 30, 26)
        x = max_pool2(F.relu(self.conv1(x)))  # (B, c1, 14, 12)
        x = max_pool2(F.relu(self.conv2(x)))  # (B, c2, 6, 5)
        x = F.relu(self.conv3(x))  # (B, c3, 4, 3)
        return self.head(x).flatten(1)  # (B, 4)


@dataclass
class CentreNetConfig:
    """A single-shot detector of face centres (CenterNet: Zhou, Wang & Krähenbühl, "Objects as
    Points", 2019), sized for the 160×120 thermal camera: faces 5–60 px wide."""

    in_channels: int = 1
    """1: one camera (grey). 2: a registered pair stacked as (visible, thermal)."""
    channels: tuple[int, int, int, int, int] = (16, 24, 32, 48, 64)
    """Widths of the stages at strides 2, 2, 4, 8 and 16."""
    output_stride: int = 4
    """The heat map's cell, in input pixels."""
    threshold: float = 0.3
    """Default score (peak heat) for a reported face. Training replaces it by the best-F1
    threshold on its validation frames (``training.singleshot.validate``)."""
    camera: str = "thermal"
    """What a one-camera model reads: ``thermal`` or ``visible`` (``pair`` for two channels)."""

    @property
    def size_multiple(self) -> int:
        """Input rows and columns are padded to a multiple of this (the deepest stride)."""
        return 16


def _conv_bn(c_in: int, c_out: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride, padding=dilation, dilation=dilation, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )


class CentreNet(nn.Module):
    """Fully convolutional: (B, C, H, W) grey frames in [0, 1] (C = ``in_channels``: one
    camera, or a registered visible/thermal pair), H and W multiples of 16 →
    (B, 5, H/4, W/4): face-centre logit, sub-cell centre offset (x, y) and log face size
    (width, height) in cells. One pass scores every location at every face size in reach;
    ``detection/singleshot.py`` decodes it. Each frame is standardised first (its mean and
    spread, per camera), so that the camera's palette and gain do not matter."""

    arch = "centre"

    def __init__(self, config: CentreNetConfig | None = None):
        super().__init__()
        self.config = config = config or CentreNetConfig()
        c2, c2b, c4, c8, c16 = config.channels
        self.stem = _conv_bn(config.in_channels, c2, stride=2)
        self.stage2 = _conv_bn(c2, c2b)
        self.down4 = _conv_bn(c2b, c4, stride=2)
        self.stage4 = _conv_bn(c4, c4)
        self.down8 = _conv_bn(c4, c8, stride=2)
        self.stage8 = _conv_bn(c8, c8)
        self.down16 = _conv_bn(c8, c16, stride=2)
        self.context16 = _conv_bn(c16, c16, dilation=2)
        self.reduce16 = nn.Conv2d(c16, c8, 1)
        self.merge8 = _conv_bn(c8, c8)
        self.reduce8 = nn.Conv2d(c8, c4, 1)
        self.merge4 = _conv_bn(c4, c4)
        self.head = nn.Sequential(_conv_bn(c4, c4), nn.Conv2d(c4, 5, 1))
        nn.init.constant_(self.head[1].bias[:1], -2.19)  # CenterNet's prior: heat 0.1

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        mean = x.mean(dim=(2, 3), keepdim=True)
        spread = x.std(dim=(2, 3), keepdim=True) + 0.05
        x = (x - mean) / spread
        f4 = self.stage4(self.down4(self.stage2(self.stem(x))))
        f8 = self.stage8(self.down8(f4))
        f16 = self.context16(self.down16(f8))
        p8 = self.merge8(f8 + F.interpolate(self.reduce16(f16), scale_factor=2.0))
        p4 = self.merge4(f4 + F.interpolate(self.reduce8(p8), scale_factor=2.0))
        return self.head(p4)


ARCHITECTURES: dict[str, tuple[type, type]] = {
    "paper": (PaperCNN, PaperCNNConfig),
    "deep": (DeepCNN, DeepCNNConfig),
    "proposal": (ProposalCNN, ProposalCNNConfig),
    "box": (BoxCNN, BoxCNNConfig),
    "centre": (CentreNet, CentreNetConfig),
}


def build_model(arch: str, config: dict | None = None) -> nn.Module:
    """A fresh model of architecture ``arch`` (a key of ``ARCHITECTURES``) from a config dict."""
    if arch not in ARCHITECTURES:
        raise ValueError(f"unknown architecture {arch!r}; choose one of {sorted(ARCHITECTURES)}")
    model_cls, config_cls = ARCHITECTURES[arch]
    return model_cls(from_dict(config_cls, config or {}))


@torch.no_grad()
def face_probability(model: nn.Module, windows: torch.Tensor, batch: int = 256) -> torch.Tensor:
    """Softmax face probability for (N, 1, 150, 130) windows, in batches (eval mode)."""
    model.eval()
    out = [
        F.softmax(model(windows[i : i + batch]), dim=1)[:, 1] for i in range(0, len(windows), batch)
    ]
    return torch.cat(out) if out else torch.zeros(0)


# --- denormals: none in the weights, flushed during inference and training ------------------

FLOAT32_TINY = float(torch.finfo(torch.float32).tiny)
"""Smallest normal float32 (1.18e-38); a nonzero value below it in magnitude is subnormal."""


def count_subnormal(tensors: Mapping[str, torch.Tensor] | nn.Module) -> int:
    """Number of subnormal float32 values (0 < |w| < ``FLOAT32_TINY``) in a state dict or module."""
    if isinstance(tensors, nn.Module):
        tensors = tensors.state_dict()
    total = 0
    for value in tensors.values():
        if value.dtype == torch.float32:
            magnitude = value.detach().abs()
            total += int(((magnitude > 0) & (magnitude < FLOAT32_TINY)).sum())
    return total


def zero_subnormals(tensors: Mapping[str, torch.Tensor]) -> tuple[dict[str, torch.Tensor], int]:
    """A copy of a state dict with every subnormal float32 value set to 0, and how many were.

    Weight decay drives unused weights towards zero, into the subnormal range (22 % of the
    first shipped detector's weights). On many x86 CPUs every multiply with a subnormal takes a
    microcode slow path, and the convolutions ran 14-30× slower (issue 11). A subnormal weight
    contributes less than 1e-38 to any activation, so zeroing it changes no score visibly."""
    out, zeroed = {}, 0
    for name, value in tensors.items():
        if value.dtype == torch.float32:
            magnitude = value.abs()
            subnormal = (magnitude > 0) & (magnitude < FLOAT32_TINY)
            n = int(subnormal.sum())
            if n:
                value = torch.where(subnormal, torch.zeros_like(value), value)
                zeroed += n
        out[name] = value
    return out, zeroed


def denormals_flushed() -> bool:
    """Whether this thread's CPU flushes subnormals to zero (torch has no getter for
    ``torch.set_flush_denormal``, so it is measured: a subnormal input reads as 0)."""
    x = np.array([FLOAT32_TINY / 4], np.float32)
    return bool((x * np.float32(2.0))[0] == 0.0)


@contextlib.contextmanager
def flush_denormals(enabled: bool = True) -> Iterator[bool]:
    """Run the block with subnormal floats flushed to zero (``torch.set_flush_denormal``) and
    restore the calling thread's previous setting afterwards, also on an exception.

    Yields whether flushing is in effect (False on CPUs without the SSE3 FTZ/DAZ flags, where
    ``torch.set_flush_denormal`` refuses). The flag is per thread; threads started inside the
    block inherit it (POSIX threads copy the floating-point environment), and workers of a
    pool started earlier do not, so code that scores on its own threads enters this context
    in each worker too (see ``Detector._score_levels_parallel``)."""
    before = denormals_flushed()
    supported = torch.set_flush_denormal(bool(enabled))
    try:
        yield bool(enabled) if supported else before
    finally:
        torch.set_flush_denormal(before)  # also undoes a change made inside the block


# --- saving and loading: safetensors + a JSON card -------------------------------------------


@dataclass
class ModelCard:
    """The JSON sidecar of a weights file."""

    arch: str
    config: dict
    seed: int | None = None
    data: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    training: dict = field(default_factory=dict)
    weights_sha256: str = ""


def card_path(weights_path: str | Path) -> Path:
    return Path(weights_path).with_suffix(".json")


def save_model(model: nn.Module, path: str | Path, card: ModelCard) -> Path:
    """Write ``path`` (safetensors) atomically and its card ``path.with_suffix('.json')``.

    Subnormal float32 weights are written as 0 (see ``zero_subnormals``); the model itself is
    left as it is."""
    from safetensors.torch import save

    from firebot._io import atomic_write_bytes, write_json

    state = {k: v.detach().contiguous().cpu() for k, v in model.state_dict().items()}
    state, _ = zero_subnormals(state)
    # One metadata entry: safetensors writes several in a random order, and the same weights
    # should give the same bytes (and sha256) on every run.
    model_info = json.dumps({"arch": card.arch, "config": card.config}, sort_keys=True)
    blob = save(state, metadata={"firebot_model": model_info})
    atomic_write_bytes(path, blob)
    card = dataclasses.replace(card, weights_sha256=hashlib.sha256(blob).hexdigest())
    write_json(card_path(path), dataclasses.asdict(card))
    return Path(path)


def load_model(path: str | Path) -> tuple[nn.Module, ModelCard]:
    """Load a weights file and its card; clear errors for missing, corrupt or mismatched files.

    Subnormal float32 weights in the file are loaded as 0 (see ``zero_subnormals``), so
    weights saved by older code or other tools cannot slow inference down."""
    from safetensors import SafetensorError
    from safetensors.torch import load

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"weights file {str(path)!r} does not exist")
    cpath = card_path(path)
    if not cpath.is_file():
        raise FileNotFoundError(
            f"model card {str(cpath)!r} (the JSON beside the weights) does not exist"
        )
    try:
        card_dict = json.loads(cpath.read_text())
        card = from_dict(ModelCard, card_dict)
    except (json.JSONDecodeError, TypeError, ValueError) as error:
        raise ValueError(f"model card {str(cpath)!r} is not a valid card: {error}") from None
    blob = path.read_bytes()
    try:
        state = load(blob)
    except (SafetensorError, ValueError, RuntimeError, OSError) as error:
        raise ValueError(
            f"weights file {str(path)!r} is corrupt or not a safetensors file: {error}"
        ) from None
    model = build_model(card.arch, card.config)
    expected = {k: tuple(v.shape) for k, v in model.state_dict().items()}
    got = {k: tuple(v.shape) for k, v in state.items()}
    if expected != got:
        diff = sorted(
            f"{k}: file {got.get(k)} vs config {expected.get(k)}"
            for k in set(expected) | set(got)
            if expected.get(k) != got.get(k)
        )
        raise ValueError(
            f"weights file {str(path)!r} does not match its {card.arch} configuration "
            f"{card.config}: {'; '.join(diff[:4])}"
        )
    state, _ = zero_subnormals(state)
    model.load_state_dict(state)
    model.eval()
    return model, card


def model_config_dict(model: nn.Module) -> dict:
    return to_dict(model.config)
