"""Box refinement at run time: a small CNN moves each detection window onto the face inside it.

The detector's pyramid has windows only at fixed sizes (a step of 1.2) and grid positions, and
the face/non-face net scores a window that holds a face with some margin nearly as high as the
one that frames it. ``BoxCNN`` (``cnn.py``) predicts, per window, the face centre minus the
window centre as fractions of the window's size and the log size ratios (``boxes.box_offsets``);
``refine_boxes`` applies it to the windows over the threshold, before non-maximum suppression.
Its training (``firebot detector train --arch box``) is ``detection.training.refine``.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F

from firebot.detection import windows as fast
from firebot.detection.boxes import apply_offsets, as_positive_boxes
from firebot.detection.cnn import BoxCNN
from firebot.detection.windows import crop_to_window


def crop_region(grey: np.ndarray, box) -> np.ndarray:
    """``windows.crop_to_window`` of one box, reading only the part of the image around it
    (a small box of a big frame is then as cheap as in a small photo)."""
    rows, cols = grey.shape
    x0, y0, x1, y1 = (float(v) for v in box)
    c0, r0 = max(int(np.floor(x0)) - 2, 0), max(int(np.floor(y0)) - 2, 0)
    c1, r1 = min(int(np.ceil(x1)) + 2, cols), min(int(np.ceil(y1)) + 2, rows)
    if c1 <= c0 or r1 <= r0:  # wholly outside: the nearest edge pixels, replicated
        c0, r0 = min(max(c0, 0), cols - 1), min(max(r0, 0), rows - 1)
        c1, r1 = c0 + 1, r0 + 1
    return crop_to_window(grey[r0:r1, c0:c1], (x0 - c0, y0 - r0, x1 - c0, y1 - r0))


@torch.inference_mode()
def predict_offsets(model: BoxCNN, windows: np.ndarray, batch: int = 256) -> np.ndarray:
    """(N, 4) offsets for grey float windows (N, 150, 130).

    Runs the layers through oneDNN when ``windows.USE_MKLDNN``, as the detector's nets do
    (measured 15 % faster for 24 windows; the same offsets as the plain module, tested)."""
    model.eval()
    x = torch.from_numpy(np.ascontiguousarray(windows, dtype=np.float32))[:, None]
    layers = fast._mkldnn_layers(model) if fast.USE_MKLDNN else None
    out = []
    for i in range(0, len(x), batch):
        if layers is None:
            out.append(model(x[i : i + batch]))
        else:
            pooled = F.avg_pool2d(x[i : i + batch], model.config.stem_pool)
            out.append(fast._mkldnn_logits(layers, pooled).flatten(1))
    return torch.cat(out).double().numpy() if out else np.zeros((0, 4))


def refine_boxes(model: BoxCNN, frame: np.ndarray, boxes) -> np.ndarray:
    """Each box (N, 4) moved onto the face the refiner sees in it (frame: grey float)."""
    boxes = as_positive_boxes(boxes)
    if len(boxes) == 0:
        return boxes.copy()
    windows = np.stack([crop_region(frame, b) for b in boxes])
    return apply_offsets(boxes, predict_offsets(model, windows))
