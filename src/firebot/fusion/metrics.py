"""Image-fusion quality metrics with VIFB's definitions (Zhang, Ye & Xiao, CVPRW 2020).

All metrics follow the conventions of VIFB's MATLAB evaluation code, so our numbers agree with
its ``published_metrics.csv`` (tested on the published fused images):

| metric | meaning | better |
|---|---|---|
| EN   | Shannon entropy (log₂) of the fused image's 256-bin histogram | higher |
| MI   | MI(visible, fused) + MI(infrared, fused); natural log, 256 bins after min–max scaling | higher |
| SD   | standard deviation of the fused image (population, "Variance" in VIFB's code) | higher |
| SF   | spatial frequency √(RF² + CF²) of row and column differences | higher |
| AG   | average gradient √((∂x² + ∂y²)/2), central differences, / ((M−1)(N−1)) | higher |
| EI   | edge intensity: mean Sobel magnitude, replicate border | higher |
| SSIM | SSIM(visible, fused) + SSIM(infrared, fused); 11×11 Gaussian σ 1.5, L = 255 | higher |
| Qabf | Xydeas & Petrovic edge-preservation, Sobel, zero border | higher |
| CE   | mean of the cross entropies of visible and infrared histograms against the fused one | lower |
| PSNR | 20 log₁₀(255 / √((e(VI,F) + e(IR,F)) / 2)), e(S,F) = √Σ(S−F)² / (M·N) | higher |
| RMSE | (e(VI,F) + e(IR,F)) / 2 with the same e | lower |

**Colour.** As VIFB: a grey fused image is compared with grey sources (MATLAB ``rgb2gray``
weights; uint8 sources are rounded as MATLAB does). A colour fused image is scored channel by
channel — visible channel k, infrared channel k (or the single infrared channel when it has
one), fused channel k — and the three values averaged. SF is the exception, exactly as VIFB's
code: it treats a colour image as its three channels side by side.

**Input scale.** Sources and fused images are 8-bit (uint8, or float already in 0..255). A float
fused image in [0, 1] (what our fusion returns) is first rounded to uint8, as saving it would.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from firebot.imageio import LUMA_WEIGHTS, check_image

METRIC_NAMES: tuple[str, ...] = (
    "EN", "MI", "SD", "SF", "AG", "EI", "SSIM", "Qabf", "CE", "PSNR", "RMSE",
)  # fmt: skip
LOWER_IS_BETTER = frozenset({"CE", "RMSE", "Qcv"})


def _rgb2gray(img: np.ndarray, was_uint8: bool) -> np.ndarray:
    grey = np.tensordot(img.astype(np.float64), LUMA_WEIGHTS, axes=([2], [0]))
    # MATLAB's rgb2gray returns uint8 (rounded) for uint8 input, unrounded for double input.
    return np.floor(grey + 0.5) if was_uint8 else grey


def _grey(img: np.ndarray, was_uint8: bool) -> np.ndarray:
    return _rgb2gray(img, was_uint8) if img.ndim == 3 else img.astype(np.float64)


# ---------------------------------------------------------------------------- single-channel cores


def _hist256(img: np.ndarray) -> np.ndarray:
    idx = np.clip(np.floor(img), 0, 255).astype(np.int64).ravel()
    return np.bincount(idx, minlength=256).astype(np.float64)


def _entropy_bits(counts: np.ndarray) -> float:
    p = counts[counts > 0] / counts.sum()
    return float(-(p * np.log2(p)).sum())


def entropy(fused: np.ndarray) -> float:
    """EN of one grey channel (values 0..255)."""
    return _entropy_bits(_hist256(fused))


def _mi_scale(img: np.ndarray) -> np.ndarray:
    lo, hi = img.min(), img.max()
    if hi == lo:
        return np.zeros(img.shape, np.int64)
    # MATLAB int16() rounds half away from zero; the values here are >= 0.
    return np.floor((img - lo) / (hi - lo) * 255 + 0.5).astype(np.int64)


def _entropy_nats(counts: np.ndarray, n: float) -> float:
    p = counts[counts > 0] / n
    return float(-(p * np.log(p)).sum())


def _mi_from_scaled(ia: np.ndarray, h_a: float, ib: np.ndarray, h_b: float) -> float:
    joint = np.bincount(ia * 256 + ib, minlength=256 * 256)
    return h_a + h_b - _entropy_nats(joint, ia.size)


def mutual_information(a: np.ndarray, b: np.ndarray) -> float:
    """MI (nats) between two grey channels, each min–max scaled to 256 levels."""
    ia, ib = _mi_scale(a).ravel(), _mi_scale(b).ravel()
    h_a = _entropy_nats(np.bincount(ia, minlength=256), ia.size)
    h_b = _entropy_nats(np.bincount(ib, minlength=256), ib.size)
    return _mi_from_scaled(ia, h_a, ib, h_b)


def std_dev(fused: np.ndarray) -> float:
    """SD: population standard deviation."""
    return float(np.sqrt(np.mean((fused - fused.mean()) ** 2)))


def spatial_frequency(fused: np.ndarray) -> float:
    """SF of a 2-D array (a colour image is passed as its channels side by side)."""
    m, n = fused.shape
    rf = np.sum(np.diff(fused, axis=1) ** 2) / (m * n)
    cf = np.sum(np.diff(fused, axis=0) ** 2) / (m * n)
    return float(np.sqrt(rf + cf))


def average_gradient(fused: np.ndarray) -> float:
    """AG of one channel: central differences inside, one-sided at the border (MATLAB gradient)."""
    r, c = fused.shape
    gy, gx = np.gradient(fused)
    return float(np.sqrt((gx * gx + gy * gy) / 2).sum() / ((r - 1) * (c - 1)))


_SOBEL = np.array([[1, 2, 1], [0, 0, 0], [-1, -2, -1]], dtype=np.float64)


def edge_intensity(fused: np.ndarray) -> float:
    """EI of one channel: mean Sobel magnitude, replicate border (MATLAB imfilter)."""
    gx = ndimage.correlate(fused, _SOBEL, mode="nearest")
    gy = ndimage.correlate(fused, _SOBEL.T, mode="nearest")
    return float(np.mean(np.sqrt(gx * gx + gy * gy)))


def _gauss_window(size: int = 11, sigma: float = 1.5) -> np.ndarray:
    x = np.arange(size) - (size - 1) / 2
    g = np.exp(-(x * x) / (2 * sigma * sigma))
    return g / g.sum()


_SSIM_WINDOW = _gauss_window()


def _filter_valid(img: np.ndarray) -> np.ndarray:
    # float32 is ample here: C2 = (0.03·255)² ≫ the float32 rounding of E[x²] − μ².
    out = ndimage.correlate1d(img, _SSIM_WINDOW, axis=0, mode="constant")
    out = ndimage.correlate1d(out, _SSIM_WINDOW, axis=1, mode="constant")
    h = len(_SSIM_WINDOW) // 2
    return out[h:-h, h:-h]


class _SsimStats:
    """Windowed mean and mean square of one image, shared by both SSIM terms."""

    def __init__(self, img: np.ndarray) -> None:
        self.img = img.astype(np.float32)
        self.mu = _filter_valid(self.img)
        self.var = _filter_valid(self.img * self.img) - self.mu * self.mu


def _ssim_stats(a: _SsimStats, b: _SsimStats) -> float:
    c1, c2 = np.float32((0.01 * 255) ** 2), np.float32((0.03 * 255) ** 2)
    ab = a.mu * b.mu
    cov = _filter_valid(a.img * b.img) - ab
    num = (2 * ab + c1) * (2 * cov + c2)
    den = (a.mu * a.mu + b.mu * b.mu + c1) * (a.var + b.var + c2)
    return float(np.mean(num / den, dtype=np.float64))


def ssim(a: np.ndarray, b: np.ndarray) -> float:
    """Mean SSIM (Wang et al. 2004) over 'valid' 11×11 Gaussian windows, L = 255."""
    return _ssim_stats(_SsimStats(a), _SsimStats(b))


def _sobel_strength_angle(img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sobel strength and angle as VIFB's conv2(·, 'same') with zero border.

    conv2 with h3 = [-1 0 1; -2 0 2; -1 0 1] is minus scipy's separable sobel along columns;
    conv2 with h1 = [1 2 1; 0 0 0; -1 -2 -1] is scipy's sobel along rows.
    """
    img = img.astype(np.float32)  # float32 is ample for a 1 % agreement and twice as fast
    sx = ndimage.sobel(img, axis=1, mode="constant")
    np.negative(sx, out=sx)
    sy = ndimage.sobel(img, axis=0, mode="constant")
    g = np.sqrt(sx * sx + sy * sy)
    zero = sx == 0
    sx[zero] = 1.0
    angle = np.arctan(np.divide(sy, sx, out=sy))
    angle[zero] = np.float32(np.pi / 2)
    return g, angle


def _edge_preservation(g_s, a_s, g_f, a_f) -> np.ndarray:
    tg, kg, dg = 0.9994, -15.0, 0.5
    ta, ka, da = 0.9879, -22.0, 0.8
    hi = np.maximum(g_s, g_f)
    equal = g_s == g_f
    hi[equal] = 1.0  # also guards 0/0
    ratio = np.minimum(g_s, g_f)
    ratio /= hi
    # VIFB's code keeps g_F itself (not 1) where the two strengths are equal.
    ratio[equal] = g_f[equal]
    orient = np.abs(a_s - a_f)
    orient *= np.float32(-2 / np.pi)
    orient += 1
    # Q_g = Tg / (1 + e^{kg (G − Dg)}), Q_a = Ta / (1 + e^{ka (A − Da)}), in place
    ratio -= np.float32(dg)
    ratio *= np.float32(kg)
    np.exp(ratio, out=ratio)
    ratio += 1
    orient -= np.float32(da)
    orient *= np.float32(ka)
    np.exp(orient, out=orient)
    orient += 1
    ratio *= orient
    return np.float32(tg * ta) / ratio


def qabf(a: np.ndarray, b: np.ndarray, fused: np.ndarray) -> float:
    """Xydeas–Petrovic Q^{AB/F} of grey channels (values 0..255, scaled by 255 as VIFB's code)."""
    return _qabf_edges(_sobel_strength_angle(255.0 * a), _sobel_strength_angle(255.0 * b), fused)


def _qabf_edges(edges_a, edges_b, fused: np.ndarray) -> float:
    (ga, aa), (gb, ab) = edges_a, edges_b
    gf, af = _sobel_strength_angle(255.0 * fused)
    num = float(np.sum(_edge_preservation(ga, aa, gf, af) * ga, dtype=np.float64))
    num += float(np.sum(_edge_preservation(gb, ab, gf, af) * gb, dtype=np.float64))
    return num / (float(np.sum(ga, dtype=np.float64)) + float(np.sum(gb, dtype=np.float64)))


def cross_entropy(src: np.ndarray, fused: np.ndarray) -> float:
    """Cross entropy (bits) of the source histogram against the fused one."""
    p1, p2 = _hist256(src), _hist256(fused)
    p1, p2 = p1 / src.size, p2 / src.size
    ok = (p1 > 0) & (p2 > 0)
    return float(np.sum(p1[ok] * np.log2(p1[ok] / p2[ok])))


def _vifb_error(src: np.ndarray, fused: np.ndarray) -> float:
    """VIFB's e(S, F) = √Σ(S−F)² / (M·N) (its code calls it mse)."""
    return float(np.sqrt(np.sum((src - fused) ** 2)) / src.size)


# ---------------------------------------------------------------------------- per-image driver


def _as_fused_255(fused: np.ndarray) -> tuple[np.ndarray, bool]:
    fused = check_image(fused, "fused image")
    if np.issubdtype(fused.dtype, np.floating) and fused.max() <= 1.0 + 1e-9:
        fused = np.clip(np.rint(fused * 255.0), 0, 255)  # as saved to an 8-bit file
        return fused.astype(np.float64), True
    if fused.dtype == np.uint16:
        raise ValueError("fused image is uint16; VIFB's metrics are defined on 8-bit images")
    return fused.astype(np.float64), fused.dtype == np.uint8


class _Source:
    """One grey source channel with everything the metrics need from it, computed once."""

    def __init__(self, img: np.ndarray) -> None:
        self.img = img
        self.edges = _sobel_strength_angle(255.0 * img)
        self.ssim = _SsimStats(img)
        self.mi_levels = _mi_scale(img).ravel()
        self.mi_entropy = _entropy_nats(np.bincount(self.mi_levels, minlength=256), img.size)
        self.hist = _hist256(img) / img.size


class MetricEvaluator:
    """VIFB metrics of many fused images of one visible/infrared pair (source work cached)."""

    def __init__(self, visible: np.ndarray, infrared: np.ndarray) -> None:
        self.visible = check_image(visible, "visible image")
        self.infrared = check_image(infrared, "infrared image")
        if self.visible.shape[:2] != self.infrared.shape[:2]:
            raise ValueError(
                f"infrared image size {self.infrared.shape[:2]} does not match visible image "
                f"size {self.visible.shape[:2]}"
            )
        self._cache: dict[tuple[str, int], _Source] = {}

    def _source(self, which: str, channel: int) -> _Source:
        """channel -1 = grey (for a grey fused image), else that channel (VIFB's colour rule)."""
        img = self.visible if which == "visible" else self.infrared
        if img.ndim == 2:
            channel = -1
        key = (which, channel)
        if key not in self._cache:
            if channel < 0:
                data = _grey(img, img.dtype == np.uint8)
            else:
                data = img[:, :, channel].astype(np.float64)
            self._cache[key] = _Source(data)
        return self._cache[key]

    def evaluate(self, fused: np.ndarray, metrics=METRIC_NAMES) -> dict[str, float]:
        """The requested metrics of one fused image (uint8, or float in [0, 1])."""
        fused, _ = _as_fused_255(fused)
        unknown = sorted(set(metrics) - set(METRIC_NAMES))
        if unknown:
            raise ValueError(f"unknown metric(s) {unknown}; known: {list(METRIC_NAMES)}")
        if self.visible.shape[:2] != fused.shape[:2]:
            raise ValueError(
                f"fused image size {fused.shape[:2]} does not match the sources' size "
                f"{self.visible.shape[:2]}"
            )
        channels = [-1] if fused.ndim == 2 else [0, 1, 2]
        per_channel: dict[str, list[float]] = {m: [] for m in metrics}
        for k in channels:
            v, i = self._source("visible", k), self._source("infrared", k)
            f = fused if k < 0 else fused[:, :, k]
            for m in metrics:
                per_channel[m].append(self._one(m, v, i, f))
        out = {m: float(np.mean(vals)) for m, vals in per_channel.items() if m != "SF"}
        if "SF" in metrics:
            # VIFB's code indexes a colour image as rows × (3·columns): channels side by side.
            flat = (
                fused if fused.ndim == 2 else np.concatenate([fused[:, :, k] for k in range(3)], 1)
            )
            out["SF"] = spatial_frequency(flat)
        return {m: out[m] for m in metrics}

    @staticmethod
    def _one(m: str, v: _Source, i: _Source, f: np.ndarray) -> float:
        if m == "EN":
            return entropy(f)
        if m == "MI":
            f_levels = _mi_scale(f).ravel()
            h_f = _entropy_nats(np.bincount(f_levels, minlength=256), f.size)
            return _mi_from_scaled(v.mi_levels, v.mi_entropy, f_levels, h_f) + _mi_from_scaled(
                i.mi_levels, i.mi_entropy, f_levels, h_f
            )
        if m == "SD":
            return std_dev(f)
        if m == "AG":
            return average_gradient(f)
        if m == "EI":
            return edge_intensity(f)
        if m == "SSIM":
            sf = _SsimStats(f)
            return _ssim_stats(v.ssim, sf) + _ssim_stats(i.ssim, sf)
        if m == "Qabf":
            return _qabf_edges(v.edges, i.edges, f)
        if m == "CE":
            p_f = _hist256(f) / f.size

            def ce(p_s):
                ok = (p_s > 0) & (p_f > 0)
                return float(np.sum(p_s[ok] * np.log2(p_s[ok] / p_f[ok])))

            return (ce(v.hist) + ce(i.hist)) / 2
        if m in ("PSNR", "RMSE"):
            e = (_vifb_error(v.img, f) + _vifb_error(i.img, f)) / 2
            return float(20 * np.log10(255.0 / np.sqrt(e))) if m == "PSNR" else e
        return float("nan")  # SF is computed on the whole image by evaluate()


def compute_metrics(
    visible: np.ndarray,
    infrared: np.ndarray,
    fused: np.ndarray,
    metrics: tuple[str, ...] | list[str] = METRIC_NAMES,
) -> dict[str, float]:
    """All requested VIFB metrics for one image triple; see the module doc for conventions."""
    return MetricEvaluator(visible, infrared).evaluate(fused, metrics)
