"""Every fusion method by name: the paper's Kalman filter and the baselines it is compared with."""

from __future__ import annotations

import numpy as np

from firebot.fusion import baselines
from firebot.fusion.kalman import KalmanFusionConfig, kalman_fuse

FUSION_METHODS: tuple[str, ...] = (
    "kalman",
    "kalman_global",
    "kalman_pyramid",
    "average",
    "max",
    "laplacian",
    "dwt",
    "gff",
)


def fuse(visible: np.ndarray, thermal: np.ndarray, method: str = "kalman", **kw) -> np.ndarray:
    """Fuse with any of ``FUSION_METHODS``; keyword options go to that method."""
    if method == "kalman":
        return kalman_fuse(visible, thermal, kw.pop("config", None), **kw)
    if method == "kalman_global":
        config = kw.pop("config", None) or KalmanFusionConfig(noise_model="global")
        return kalman_fuse(visible, thermal, config, **kw)
    table = {
        "kalman_pyramid": baselines.kalman_pyramid_fuse,
        "average": baselines.average_fuse,
        "max": baselines.max_fuse,
        "laplacian": baselines.laplacian_fuse,
        "dwt": baselines.dwt_fuse,
        "gff": baselines.gff_fuse,
    }
    if method not in table:
        raise ValueError(f"unknown fusion method {method!r}; choose one of {list(FUSION_METHODS)}")
    return table[method](visible, thermal, **kw)
