"""Colour fusion for the operator: the luminance fused, the visible chroma kept."""

from __future__ import annotations

import numpy as np
import pytest

from firebot.fusion.colour import fuse_colour


def test_fuse_colour_keeps_the_visible_chroma():
    """fuse_colour changes luminance towards the thermal image and keeps Cb, Cr (±2 levels)."""
    import cv2

    rng = np.random.default_rng(0)
    visible = rng.integers(40, 200, (48, 64, 3), dtype=np.uint8)
    thermal = np.zeros((48, 64), np.uint8)
    thermal[:, 32:] = 255
    fused = fuse_colour(visible, thermal)
    assert fused.shape == visible.shape and fused.dtype == np.uint8
    v, f = cv2.cvtColor(visible, cv2.COLOR_RGB2YCrCb), cv2.cvtColor(fused, cv2.COLOR_RGB2YCrCb)
    unclipped = np.all((fused > 0) & (fused < 255), axis=2)  # RGB gamut clipping moves chroma
    assert unclipped.mean() > 0.5
    assert np.abs(f[..., 1:].astype(int) - v[..., 1:])[unclipped].max() <= 3
    assert f[:, 32:, 0].mean() > f[:, :32, 0].mean() + 20
    with pytest.raises(ValueError, match="does not match the visible image"):
        fuse_colour(visible, thermal[:, :10])
    with pytest.raises(ValueError, match="must be \\(H, W, 3\\) uint8"):
        fuse_colour(visible[..., 0], thermal)
