"""The colour fused frame the operator sees: fuse the luminance, keep the visible chroma.

As VIFB's methods do for colour pairs: the visible image goes to YCbCr, its luminance Y is fused
with the (registered) thermal image by any of ``FUSION_METHODS`` — the paper's Kalman filter by
default — and Cb, Cr stay the visible camera's, so skin, fire and smoke keep their colours while
the heat shows as brightness.
"""

from __future__ import annotations

import numpy as np

from firebot.fusion.methods import fuse


def fuse_colour(visible_rgb: np.ndarray, thermal: np.ndarray, method: str = "kalman", **kw) -> np.ndarray:
    """``visible_rgb`` (H, W, 3) uint8 and ``thermal`` (H, W) (or (H, W, 3) grey) → (H, W, 3)
    uint8: Y fused with ``method``, chroma kept."""
    import cv2

    visible_rgb = np.asarray(visible_rgb)
    if visible_rgb.ndim != 3 or visible_rgb.shape[2] != 3 or visible_rgb.dtype != np.uint8:
        raise ValueError(
            f"visible image must be (H, W, 3) uint8 for colour fusion, got {visible_rgb.dtype} "
            f"{visible_rgb.shape}; use grey fusion (firebot fuse --grey) for a grey visible image"
        )
    thermal = np.asarray(thermal)
    if thermal.shape[:2] != visible_rgb.shape[:2]:
        raise ValueError(
            f"thermal image shape {thermal.shape[:2]} does not match the visible image's "
            f"{visible_rgb.shape[:2]}; register the pair first"
        )
    ycrcb = cv2.cvtColor(visible_rgb, cv2.COLOR_RGB2YCrCb)
    luminance = ycrcb[..., 0].astype(np.float32) / 255.0
    fused = fuse(luminance, thermal, method, **kw)  # (H, W) float32 [0, 1]
    ycrcb[..., 0] = np.clip(np.rint(fused * 255.0), 0, 255).astype(np.uint8)
    return cv2.cvtColor(ycrcb, cv2.COLOR_YCrCb2RGB)
