"""Single-shot thermal face detection: one fully convolutional pass per octave, no windows.

The window cascade (``detector.py``) scores a 130×150 window at every place of a 1.2× image
pyramid and moves each hit onto its face with a box refiner trained on visible faces. On the
thermal camera that costs box accuracy: on the participants it never saw, AP@0.5 was 0.44 with
AP@0.3 at 0.73 (``benchmarks/RESULTS.md``). ``CentreNet`` (``cnn.py``) is trained on the thermal
scenes' own boxes instead (``training/singleshot.py``): it predicts, at every 4-pixel cell, how
likely a face centre lies there and how big the face is, so its boxes follow the data's
convention (the YOLO box) and a frame costs one pass.

Scales: the network was trained on faces of about 4–80 px (the Lepton's 5–60 px with a scale
jitter). A frame is resized so that ``min_face`` becomes ``NET_MIN_FACE`` px (never enlarged
past the sensor's own 160×120 rows unless asked: upscaling adds no detail), then searched at
that size and at each halving while the frame is at least ``MIN_LEVEL_SIDE`` px; the coarser
levels keep only faces too big for the finer ones. Boxes are (x0, y0, x1, y1) input pixels.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from firebot.config import with_overrides
from firebot.detection.boxes import nms
from firebot.detection.cnn import CentreNet, flush_denormals, load_model
from firebot.detection.denoise import remove_impulse_noise
from firebot.detection.detector import WEIGHTS_DIR, Detection

THERMAL_CENTRE_WEIGHTS = WEIGHTS_DIR / "thermal_centre.safetensors"
"""The shipped thermal single-shot model (``firebot detector train --arch centre``)."""
PAIR_CENTRE_WEIGHTS = WEIGHTS_DIR / "pair_centre.safetensors"
"""The shipped single-shot model of a registered pair (``--arch centre --recipe pair``)."""
VISIBLE_CENTRE_WEIGHTS = WEIGHTS_DIR / "visible_centre.safetensors"
"""The single-shot model of the visible camera alone (``--arch centre --recipe visible``)."""
NET_MIN_FACE = 8.0
"""Face width (network input px) that ``min_face`` is mapped to: the smallest training faces
the network finds reliably."""
COARSE_MIN_FACE = 40.0
"""A level after the first keeps only faces at least this wide in its own pixels (narrower
ones are the finer level's, where they are twice as big)."""
MIN_LEVEL_SIDE = 48
"""No level is searched whose shorter side is below this (network input px)."""


@dataclass
class SingleShotConfig:
    """Search options of :class:`SingleShotDetector`."""

    min_face: float | None = None
    """Smallest face width searched, input px. None: the frame's rows / 15 (8 px on the 120
    rows of the Lepton, 32 px on a ×4 upscaled frame), but at least ``NET_MIN_FACE``."""
    max_face: float | None = None
    """Largest face width kept, input px; None: no limit."""
    score_threshold: float | None = None
    """Report peaks at least this hot; None: the model's threshold (its card)."""
    nms_iou: float = 0.4
    """Drop a box overlapping a hotter one by more than this IoU (across levels)."""
    nms_containment: float = 0.7
    """Also drop a box lying this much inside a hotter one."""
    max_detections: int = 100
    denoise: bool = True
    """Remove salt-and-pepper impulses first (``denoise.remove_impulse_noise``), as ``detect``."""
    torch_threads: int = 1
    frozen: bool = True
    """Run a traced, frozen copy of the network optimised for inference (batch norm folded
    into the convolutions, oneDNN layouts; ``torch.jit.optimize_for_inference``): 1.5–1.8×
    faster at one thread, outputs equal to 1e-5. False: the module as it is."""


def decode(output: torch.Tensor, stride: int, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """Boxes (N, 4) in network-input px and scores (N,) of one frame's ``CentreNet`` output
    (5, h, w): local maxima of the heat (3×3) at least ``threshold``."""
    heat = torch.sigmoid(output[0])
    peaks = (heat == F.max_pool2d(heat[None, None], 3, 1, 1)[0, 0]) & (heat >= threshold)
    ii, jj = torch.nonzero(peaks, as_tuple=True)
    if len(ii) == 0:
        return np.zeros((0, 4)), np.zeros(0)
    cx = (jj.float() + output[1, ii, jj]) * stride
    cy = (ii.float() + output[2, ii, jj]) * stride
    w = torch.exp(output[3, ii, jj].clamp(-4, 6)) * stride
    h = torch.exp(output[4, ii, jj].clamp(-4, 6)) * stride
    boxes = torch.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], dim=1)
    return boxes.double().numpy(), heat[ii, jj].double().numpy()


def pad_to_multiple(frame: np.ndarray, multiple: int) -> np.ndarray:
    """The frame padded at the bottom and right with edge values to a multiple of ``multiple``."""
    rows, cols = frame.shape
    pad_r, pad_c = (-rows) % multiple, (-cols) % multiple
    if pad_r or pad_c:
        frame = np.pad(frame, ((0, pad_r), (0, pad_c)), mode="edge")
    return np.ascontiguousarray(frame, dtype=np.float32)


class SingleShotDetector:
    """A loaded :class:`CentreNet` with its octave search; ``detect(thermal=...)`` as
    ``Detector.detect`` (visible images are refused: it was trained on thermal scenes)."""

    def __init__(self, model: CentreNet, card=None, config: SingleShotConfig | None = None):
        if not isinstance(model, CentreNet):
            raise TypeError(f"model must be a CentreNet, got {type(model).__name__}")
        self.model = model.eval()
        self.card = card
        self.config = config or SingleShotConfig()
        self._frozen = None  # built on first use (see SingleShotConfig.frozen)

    def _network(self, cfg: SingleShotConfig):
        if not cfg.frozen:
            return self.model
        if self._frozen is None:
            import warnings

            example = torch.zeros(1, self.in_channels, 128, 160)
            with warnings.catch_warnings(), torch.no_grad():
                warnings.simplefilter("ignore")  # the tracer's notes on Python-side shapes
                traced = torch.jit.trace(self.model, example)
                self._frozen = torch.jit.optimize_for_inference(torch.jit.freeze(traced))
        return self._frozen

    @classmethod
    def load(cls, path=None, config: SingleShotConfig | None = None) -> SingleShotDetector:
        """Load weights (None → the shipped thermal model); errors name the bad file."""
        path = THERMAL_CENTRE_WEIGHTS if path is None else Path(path)
        model, card = load_model(path)
        if not isinstance(model, CentreNet):
            raise ValueError(f"{str(path)!r} holds a {type(model).__name__}, not a CentreNet")
        return cls(model, card, config)

    @property
    def threshold(self) -> float:
        return float(self.model.config.threshold)

    def levels(self, shape: tuple[int, int], cfg: SingleShotConfig) -> list[float]:
        """Resize factors (input → network) of the levels searched for a frame of ``shape``."""
        rows, cols = shape
        min_face = cfg.min_face if cfg.min_face is not None else max(NET_MIN_FACE, rows / 15)
        if min_face <= 0:
            raise ValueError(f"min_face must be positive, got {min_face}")
        scale = min(NET_MIN_FACE / min_face, max(1.0, 120.0 / rows))
        out = []
        while min(rows, cols) * scale >= MIN_LEVEL_SIDE or not out:
            out.append(scale)
            scale /= 2
        return out

    @property
    def in_channels(self) -> int:
        return int(self.model.config.in_channels)

    @property
    def camera(self) -> str:
        """``thermal`` or ``visible`` for a one-camera model, ``pair`` for a pair model."""
        return "pair" if self.in_channels == 2 else str(self.model.config.camera)

    def detect_frame(self, frame: np.ndarray, **overrides) -> list[Detection]:
        """Faces in a grey float [0, 1] frame (rows × columns) for a one-camera model, or a
        registered (visible, thermal) stack (2, rows, columns) for a pair model."""
        import cv2

        cfg = with_overrides(self.config, overrides, "single-shot option")
        frame = np.asarray(frame)
        want = "rows × columns" if self.in_channels == 1 else "(2, rows, columns): visible, thermal"
        stack = frame[None] if frame.ndim == 2 else frame
        if (
            stack.ndim != 3
            or len(stack) != self.in_channels
            or not np.issubdtype(frame.dtype, np.floating)
        ):
            raise ValueError(
                f"frame must be grey float {want} in [0, 1], got shape {frame.shape} dtype "
                f"{frame.dtype}; convert images with imageio.to_grey_float"
            )
        stack = stack.astype(np.float32)
        if cfg.denoise:
            stack = np.stack([remove_impulse_noise(f)[0] for f in stack])
        threshold = self.threshold if cfg.score_threshold is None else cfg.score_threshold
        stride = self.model.config.output_stride
        multiple = self.model.config.size_multiple
        rows, cols = stack.shape[1:]
        all_boxes, all_scores = [], []
        before = torch.get_num_threads()
        torch.set_num_threads(cfg.torch_threads)
        try:
            with torch.no_grad(), flush_denormals():
                network = self._network(cfg)
                for k, scale in enumerate(self.levels((rows, cols), cfg)):
                    out_r, out_c = (
                        max(1, int(round(rows * scale))),
                        max(1, int(round(cols * scale))),
                    )
                    interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
                    level = np.stack(
                        [
                            pad_to_multiple(
                                cv2.resize(f, (out_c, out_r), interpolation=interp), multiple
                            )
                            for f in stack
                        ]
                    )
                    boxes, scores = decode(
                        network(torch.from_numpy(level)[None])[0], stride, threshold
                    )
                    if k > 0:
                        big = (boxes[:, 2] - boxes[:, 0]) >= COARSE_MIN_FACE
                        boxes, scores = boxes[big], scores[big]
                    kx, ky = out_c / cols, out_r / rows
                    all_boxes.append(boxes / [kx, ky, kx, ky])
                    all_scores.append(scores)
        finally:
            torch.set_num_threads(before)
        boxes = np.clip(np.concatenate(all_boxes), 0.0, [cols, rows, cols, rows])
        scores = np.concatenate(all_scores)
        if cfg.max_face is not None:
            keep = (boxes[:, 2] - boxes[:, 0]) <= cfg.max_face
            boxes, scores = boxes[keep], scores[keep]
        idx = nms(boxes, scores, cfg.nms_iou, cfg.max_detections, cfg.nms_containment)
        return [Detection(tuple(float(v) for v in boxes[i]), float(scores[i])) for i in idx]

    def detect(self, visible=None, thermal=None, **overrides) -> list[Detection]:
        """Faces in one camera's image (a one-camera model: its ``camera``) or a registered pair
        of equal size (a pair model); any layout ``imageio.to_grey_float`` reads."""
        from firebot.imageio import to_grey_float

        if self.in_channels == 1:
            camera = self.camera
            given, other = (thermal, visible) if camera == "thermal" else (visible, thermal)
            if other is not None:
                raise ValueError(
                    f"this single-shot model reads the {camera} camera only; give {camera}=, "
                    "and use PairedDetector for a pair"
                )
            if given is None:
                raise ValueError(f"give a {camera} image ({camera}=)")
            return self.detect_frame(to_grey_float(given, name=f"{camera} image"), **overrides)
        if visible is None or thermal is None:
            raise ValueError(
                "this single-shot model reads a registered pair: give visible= and thermal="
            )
        v = to_grey_float(visible, name="visible image")
        t = to_grey_float(thermal, name="thermal image")
        if v.shape != t.shape:
            raise ValueError(
                f"thermal image size {t.shape[0]}×{t.shape[1]} (rows × columns) does not match "
                f"visible image size {v.shape[0]}×{v.shape[1]}; register the pair first"
            )
        return self.detect_frame(np.stack([v, t]), **overrides)


__all__ = [
    "PAIR_CENTRE_WEIGHTS",
    "THERMAL_CENTRE_WEIGHTS",
    "SingleShotConfig",
    "SingleShotDetector",
    "decode",
    "pad_to_multiple",
]
