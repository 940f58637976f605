"""Baseline fusion methods behind the same interface as ``kalman_fuse``.

Each takes (visible, thermal) arrays (RGB or grey; uint8, uint16 or float [0, 1]) and returns
float32 grey rows × columns in [0, 1]:

- ``average_fuse``: (v + t) / 2.
- ``max_fuse``: per-pixel maximum.
- ``laplacian_fuse``: Laplacian pyramid (Burt & Adelson 1983), details by larger magnitude,
  the coarsest level averaged.
- ``dwt_fuse``: discrete wavelet transform (PyWavelets), approximation averaged, details by
  larger magnitude.
- ``gff_fuse``: guided-filter fusion, Li, Kang & Hu, "Image fusion with guided filtering",
  IEEE TIP 22(7), 2013 (two-scale decomposition, Laplacian saliency, guided-filter weights).
- ``kalman_pyramid_fuse``: the paper's Kalman update run on every level of a Laplacian pyramid,
  with R per coefficient from that level's local activity (see its docstring).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from firebot.fusion.kalman import guided_filter, kalman_update, prepare_pair


def _clip01(x: np.ndarray) -> np.ndarray:
    return np.clip(x, 0.0, 1.0, out=x).astype(np.float32, copy=False)


def average_fuse(visible, thermal, *, thermal_range=None) -> np.ndarray:
    """Plain average of the two grey images."""
    v, t = prepare_pair(visible, thermal, thermal_range)
    v += t
    v *= np.float32(0.5)
    return v


def max_fuse(visible, thermal, *, thermal_range=None) -> np.ndarray:
    """Per-pixel maximum."""
    v, t = prepare_pair(visible, thermal, thermal_range)
    return np.maximum(v, t, out=v)


# ---------------------------------------------------------------------------- pyramids

# Burt & Adelson's 5-tap generating kernel (a = 0.4 is close to Gaussian; 1/16 [1 4 6 4 1]).
_BURT = np.array([1, 4, 6, 4, 1], dtype=np.float32) / 16


def _blur(img: np.ndarray) -> np.ndarray:
    out = ndimage.correlate1d(img, _BURT, axis=0, mode="reflect")
    return ndimage.correlate1d(out, _BURT, axis=1, mode="reflect")


def _down(img: np.ndarray) -> np.ndarray:
    return _blur(img)[::2, ::2]


def _up(img: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    up = np.zeros(shape, dtype=np.float32)
    up[::2, ::2] = img[: (shape[0] + 1) // 2, : (shape[1] + 1) // 2]
    return 4 * _blur(up)


def laplacian_pyramid(img: np.ndarray, levels: int) -> list[np.ndarray]:
    """[detail_0 (finest), ..., detail_{L-2}, base]; reconstruct with ``collapse``."""
    pyr = []
    cur = img.astype(np.float32)
    for _ in range(levels - 1):
        if min(cur.shape) < 4:
            break
        low = _down(cur)
        pyr.append(cur - _up(low, cur.shape))
        cur = low
    pyr.append(cur)
    return pyr


def collapse(pyr: list[np.ndarray]) -> np.ndarray:
    cur = pyr[-1]
    for detail in reversed(pyr[:-1]):
        cur = detail + _up(cur, detail.shape)
    return cur


def _levels_for(shape: tuple[int, int], levels: int) -> int:
    return max(1, min(levels, int(np.log2(max(min(shape), 2))) - 2))


def laplacian_fuse(visible, thermal, *, levels: int = 5, thermal_range=None) -> np.ndarray:
    """Laplacian pyramid: each detail coefficient from the camera with larger |coefficient|,
    the base averaged."""
    v, t = prepare_pair(visible, thermal, thermal_range)
    n = _levels_for(v.shape, levels)
    pv, pt = laplacian_pyramid(v, n), laplacian_pyramid(t, n)
    fused = [np.where(np.abs(a) >= np.abs(b), a, b) for a, b in zip(pv[:-1], pt[:-1], strict=True)]
    fused.append(0.5 * (pv[-1] + pt[-1]))
    return _clip01(collapse(fused))


def dwt_fuse(
    visible, thermal, *, wavelet: str = "db2", levels: int = 3, thermal_range=None
) -> np.ndarray:
    """2-D DWT: approximation averaged, each detail coefficient by larger magnitude."""
    import pywt

    v, t = prepare_pair(visible, thermal, thermal_range)
    max_level = pywt.dwt_max_level(min(v.shape), pywt.Wavelet(wavelet).dec_len)
    n = max(1, min(levels, max_level))
    cv = pywt.wavedec2(v, wavelet, level=n, mode="symmetric")
    ct = pywt.wavedec2(t, wavelet, level=n, mode="symmetric")
    fused = [0.5 * (cv[0] + ct[0])]
    for dv, dt in zip(cv[1:], ct[1:], strict=True):
        fused.append(
            tuple(np.where(np.abs(a) >= np.abs(b), a, b) for a, b in zip(dv, dt, strict=True))
        )
    out = pywt.waverec2(fused, wavelet, mode="symmetric")[: v.shape[0], : v.shape[1]]
    return _clip01(out.astype(np.float32))


# ---------------------------------------------------------------------------- GFF


def _box(img: np.ndarray, radius: int) -> np.ndarray:
    return ndimage.uniform_filter(img, size=2 * radius + 1, mode="reflect")


@dataclass
class GFFConfig:
    """Guided-filter fusion; defaults are Li, Kang & Hu 2013, Sec. III."""

    base_window: int = 31
    """Side of the average filter giving the base layer (Eq. 1)."""
    saliency_radius: int = 5
    """r_g of the Gaussian low-pass over |Laplacian| (Eq. 3)."""
    saliency_sigma: float = 5.0
    """σ_g of that Gaussian (Eq. 3)."""
    base_radius: int = 45
    """r₁ of the guided filter for the base weights (Eq. 5)."""
    base_eps: float = 0.3
    """ε₁ for the base weights (Eq. 5)."""
    detail_radius: int = 7
    """r₂ of the guided filter for the detail weights (Eq. 5)."""
    detail_eps: float = 1e-6
    """ε₂ for the detail weights (Eq. 5)."""


def gff_fuse(
    visible, thermal, *, config: GFFConfig | None = None, thermal_range=None
) -> np.ndarray:
    """Guided-filter fusion (Li et al. 2013) of a visible/thermal pair."""
    c = config or GFFConfig()
    v, t = prepare_pair(visible, thermal, thermal_range)
    sources = (v, t)
    bases = [ndimage.uniform_filter(s, size=c.base_window, mode="reflect") for s in sources]
    details = [s - b for s, b in zip(sources, bases, strict=True)]
    lap = np.array([[0, 1, 0], [1, -4, 1], [0, 1, 0]], dtype=np.float32)
    saliency = [
        ndimage.gaussian_filter(
            np.abs(ndimage.correlate(s, lap, mode="reflect")),
            c.saliency_sigma,
            truncate=c.saliency_radius / c.saliency_sigma,
            mode="reflect",
        )
        for s in sources
    ]
    pick_v = (saliency[0] >= saliency[1]).astype(np.float32)
    masks = (pick_v, 1 - pick_v)
    wb = [
        guided_filter(s, m, c.base_radius, c.base_eps) for s, m in zip(sources, masks, strict=True)
    ]
    wd = [
        guided_filter(s, m, c.detail_radius, c.detail_eps)
        for s, m in zip(sources, masks, strict=True)
    ]
    fused = np.zeros_like(v)
    for weights, layers in ((wb, bases), (wd, details)):
        w0, w1 = np.clip(weights[0], 0, None), np.clip(weights[1], 0, None)
        total = w0 + w1
        total[total < 1e-6] = 1.0  # both weights vanish only far from any edge: keep the sum
        fused += (w0 * layers[0] + w1 * layers[1]) / total
    return _clip01(fused)


# ---------------------------------------------------------------------------- Kalman on a pyramid


@dataclass
class KalmanPyramidConfig:
    """Multi-scale Kalman fusion: the paper's update on each Laplacian-pyramid level."""

    levels: int = 5
    """Pyramid levels (the last is the base)."""
    activity_window: int = 5
    """Box window side for the local energy of detail coefficients."""
    detail_exponent: float = 4.0
    """γ for details: R ∝ energy^−γ, so the more active camera dominates each coefficient."""
    base_window: int = 15
    """Box window side for base-level saliency."""
    base_exponent: float = 8.0
    """γ for the base: R ∝ saliency^−γ."""


def _kalman_level(a: np.ndarray, b: np.ndarray, act_a: np.ndarray, act_b: np.ndarray, gamma: float):
    """Fuse one level: diffuse prior, then both measurements with R_s ∝ activity_s^−γ.

    R is formed from the normalised weights w_a = act_a^γ / (act_a^γ + act_b^γ) (computed as a
    logistic of the log ratio, so a large γ cannot overflow): R_a = 1 / w_a, R_b = 1 / w_b.
    """
    # uniform_filter's running sums can dip a hair below 0; a flat patch must not give log(0).
    tiny = np.float32(1e-20)
    log_ratio = np.log(np.maximum(act_a, tiny)) - np.log(np.maximum(act_b, tiny))
    log_ratio *= np.float32(gamma)
    np.clip(log_ratio, -60, 60, out=log_ratio)  # beyond e^±60 the weight is 0 or 1 anyway
    w_a = 1.0 / (1.0 + np.exp(-log_ratio.astype(np.float64)))
    w_b = 1.0 - w_a
    R_a = 1.0 / np.maximum(w_a, 1e-30)
    R_b = 1.0 / np.maximum(w_b, 1e-30)
    x = np.zeros(a.shape, dtype=np.float64)  # x₀; P₀ diffuse: only the measurements count
    P = np.full(a.shape, 1e40, dtype=np.float64)
    x, P = kalman_update(x, P, a.astype(np.float64), R_a)
    x, P = kalman_update(x, P, b.astype(np.float64), R_b)
    return x.astype(np.float32)


def kalman_pyramid_fuse(
    visible, thermal, *, config: KalmanPyramidConfig | None = None, thermal_range=None
) -> np.ndarray:
    """Kalman fusion per Laplacian-pyramid level with activity-based R (see the config)."""
    c = config or KalmanPyramidConfig()
    v, t = prepare_pair(visible, thermal, thermal_range)
    n = _levels_for(v.shape, c.levels)
    pv, pt = laplacian_pyramid(v, n), laplacian_pyramid(t, n)
    fused = []
    for dv, dt in zip(pv[:-1], pt[:-1], strict=True):
        act_v = ndimage.uniform_filter(dv * dv, c.activity_window)
        act_t = ndimage.uniform_filter(dt * dt, c.activity_window)
        fused.append(_kalman_level(dv, dt, act_v, act_t, c.detail_exponent))
    bv, bt = pv[-1], pt[-1]
    sal_v = ndimage.uniform_filter((bv - bv.mean()) ** 2, c.base_window)
    sal_t = ndimage.uniform_filter((bt - bt.mean()) ** 2, c.base_window)
    fused.append(_kalman_level(bv, bt, sal_v, sal_t, c.base_exponent))
    return _clip01(collapse(fused))
