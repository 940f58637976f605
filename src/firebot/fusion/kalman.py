"""Visible + thermal fusion by a per-pixel Kalman filter (the paper's Eqs. 2–6).

The model, in textbook symbols (each pixel p is its own scalar filter; all pixels run at once as
one flat array):

    x   fused intensity at p, in [0, 1]                     state
    P   variance of x                                       state covariance
    A   state transition (Eq. 2)             = 1            a still scene between steps
    B u control input (Eq. 2)                = 0            the camera has no control input
    Q   process noise (Eq. 3)                               how far the scene may change per step
    H   measurement matrix (Eq. 4)           = 1            both cameras see the intensity x
    z_v, R_v   visible grey value and its noise variance
    z_t, R_t   thermal grey value and its noise variance

    predict   x⁻ = A x + B u                 (Eq. 2)
              P⁻ = A P Aᵀ + Q                (Eq. 3)
    update    K  = P⁻ Hᵀ (H P⁻ Hᵀ + R)⁻¹     (Eq. 4)   once per camera: visible, then thermal
              x  = x⁻ + K (z − H x⁻)         (Eq. 5)
              P  = (1 − K H) P⁻ (1 − K H)ᵀ + K R Kᵀ   (Eq. 6, Joseph form)

**Scan order.** The pixels are flattened in raster (row-major) order to one 1-D array. Each pixel
carries its own state: chaining one state along the raster (x⁻ of pixel k from pixel k−1) would
smear detail along the rows and couple the end of one row to the start of the next, so we do not.
Per pixel the prior comes first, then the visible measurement, then the thermal one. For a
linear-Gaussian model the order of the two updates does not change the result (tested).

**Prior for one image.** x₀ = 0.5 (mid-grey), P₀ = ``prior_variance`` = 10⁶: a diffuse prior,
so the result is the measurements' information-weighted mean and the grey prior has no say.

**R, the noise model — where the work is.**

- ``noise_model="global"`` (the paper taken literally): one variance per camera, estimated from
  the image by Immerkær's fast noise estimator (the mean absolute response to a 3×3 Laplacian
  difference mask). The update is then an inverse-variance weighted average with two global
  weights: it blurs the contrast of both cameras and ranks last on VIFB's Qabf and EN.
- ``noise_model="activity"`` (the default): a camera's R is small where that camera carries
  detail or heat. Per camera an activity map a_s(p): the local mean squared gradient in a 7×7
  box minus the camera's own noise variance (noise is not detail), and for thermal also how far
  its 15×15 local mean stands out from the scene's mean (heat). Weights
  w_s = (a_s + λ)^γ / Σ (a + λ)^γ with γ = 3 and λ the larger noise variance (where neither
  camera clears its noise the weights fall back to ½ — averaging, the best against noise),
  then smoothed along edges by a guided filter guided by each camera's own image (as in GFF),
  so the weights follow outlines rather than a box's square footprint.
  R_s = R_f / w_s, with R_f = Σ w_s² σ_s² the noise variance of the weighted combination, so the
  update returns the weighted mean *and* the right variance R_f for the temporal filter. Where a
  camera is flat its R goes to infinity and it is ignored. All of it is box filters (scipy).

**Video.** ``KalmanFusionStream`` keeps x, P per pixel across frames: A = 1, Q =
``process_noise`` per frame, so static parts average sensor noise over time. A pixel whose
innovation exceeds ``motion_gate`` standard deviations (of P⁻ + R) and ``motion_floor`` has
moved: its P⁻ is raised to the diffuse prior, so it follows the new value at once (no ghost of
a walking person). When the frame's correlation with the predicted state drops below
``scene_cut_correlation`` (or most pixels gate at once) the scene has jumped and the whole
state resets. Per frame the two camera updates are folded into one information-weighted update
(identical for this linear-Gaussian model, tested), on preallocated arrays: constant memory.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from firebot.imageio import check_image, to_grey_float

_NOISE_MODELS = ("global", "activity")


@dataclass
class KalmanFusionConfig:
    """Per-pixel Kalman fusion (paper Eqs. 2–6); defaults are the documented choices."""

    noise_model: str = "activity"
    """How each camera's R is estimated: "global" (one Immerkær estimate per image, the paper
    taken literally) or "activity" (R small where a camera carries detail or heat)."""
    state_transition: float = 1.0
    """A in Eq. 2: the scene is still between two steps."""
    control_input: float = 0.0
    """B·u in Eq. 2: the cameras have no control input."""
    process_noise: float = 0.0
    """Q in Eq. 3 for a single image (no time passes between the two measurements)."""
    prior_mean: float = 0.5
    """x₀: mid-grey."""
    prior_variance: float = 1e6
    """P₀: diffuse, so the measurements alone decide."""
    visible_gain: float = 1.0
    """H for the visible camera (Eq. 4)."""
    thermal_gain: float = 1.0
    """H for the thermal camera (Eq. 4)."""
    min_noise_std: float = 1.0 / 255.0
    """Floor on each camera's noise std: 8-bit quantisation noise (guards R > 0)."""
    activity_window: int = 7
    """Box window side (pixels) over which local gradient energy is summed."""
    activity_exponent: float = 3.0
    """γ: weights ∝ activity^γ; larger γ approaches picking the more active camera."""
    heat_weight: float = 0.05
    """How much thermal saliency (local mean above/below the scene mean) adds to thermal activity."""
    heat_window: int = 15
    """Box window side for the thermal saliency's local mean."""
    noise_floor_factor: float = 1.0
    """Activity below this many noise variances (the larger camera's) counts as flat."""
    precision: str = "float32"
    """Arithmetic of the filter: "float32" (fast) or "float64" (matches the reference loop)."""
    noise_row_step: int = 4
    """Immerkær estimate on every n-th 3-row band only (1 = all rows; larger is faster)."""
    weight_radius: int = 15
    """Radius of the guided filter that smooths the weight map along edges (0 = off)."""
    weight_eps: float = 0.1
    """ε of that guided filter (larger = smoother, less edge-bound)."""
    weight_subsample: int = 2
    """Compute that guided filter's coefficients on every n-th pixel (fast guided filter)."""
    activity_subsample: int = 1
    """Compute the whole weight map on every n-th pixel and repeat it up (the stream uses 2)."""

    def __post_init__(self) -> None:
        if self.noise_model not in _NOISE_MODELS:
            raise ValueError(
                f"noise_model must be one of {_NOISE_MODELS}, got {self.noise_model!r}"
            )
        if self.prior_variance <= 0 or self.min_noise_std <= 0:
            raise ValueError("prior_variance and min_noise_std must be > 0")
        if self.activity_window < 1 or self.heat_window < 1:
            raise ValueError("activity_window and heat_window must be >= 1")
        if self.process_noise < 0:
            raise ValueError(f"process_noise must be >= 0, got {self.process_noise}")
        if self.precision not in ("float32", "float64"):
            raise ValueError(f"precision must be 'float32' or 'float64', got {self.precision!r}")
        if self.activity_subsample < 1 or self.weight_subsample < 1:
            raise ValueError("activity_subsample and weight_subsample must be >= 1")
        if self.noise_row_step < 1:
            raise ValueError(f"noise_row_step must be >= 1, got {self.noise_row_step}")


# ---------------------------------------------------------------------------- inputs


def prepare_pair(
    visible: np.ndarray,
    thermal: np.ndarray,
    thermal_range: tuple[float, float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Validate a visible/thermal pair and return both as float32 grey in [0, 1].

    Sizes must match (register the pair first; the CLI offers ``--register resize``).
    """
    visible = check_image(visible, "visible image")
    thermal = check_image(thermal, "thermal image")
    if visible.shape[:2] != thermal.shape[:2]:
        raise ValueError(
            f"thermal image size {thermal.shape[0]}×{thermal.shape[1]} (rows × columns) does not "
            f"match visible image size {visible.shape[0]}×{visible.shape[1]}; register the pair "
            "first (the CLI's --register resize rescales thermal to the visible size)"
        )
    v = to_grey_float(visible, name="visible image")
    t = to_grey_float(thermal, value_range=thermal_range, name="thermal image")
    return v, t


# ---------------------------------------------------------------------------- noise models


def estimate_noise_std(img: np.ndarray, row_step: int = 1) -> float:
    """Immerkær's fast noise std estimate of a grey float image (CVIU 64(2), 1996).

    σ = √(π/2) / (6 (W−2)(H−2)) · Σ |I ∗ N|, N = [[1,−2,1],[−2,4,−2],[1,−2,1]]. With
    ``row_step`` > 1 only every row_step-th 3-row band is used (the estimate is a mean over
    many pixels; a sample of the rows is plenty and much cheaper for video).
    """
    img = np.asarray(img, dtype=np.float32)
    if img.shape[0] < 3 or img.shape[1] < 3:
        return 0.0
    if row_step > 1:
        top = np.arange(0, img.shape[0] - 2, row_step)
        a, b, c = img[top], img[top + 1], img[top + 2]
    else:
        a, b, c = img[:-2], img[1:-1], img[2:]
    # N = L⊗L with L = [1, -2, 1]: a vertical then a horizontal second difference.
    d = b * np.float32(-2)
    d += a
    d += c
    e = d[:, 1:-1] * np.float32(-2)
    e += d[:, :-2]
    e += d[:, 2:]
    np.abs(e, out=e)
    total = float(np.sum(e, dtype=np.float64))
    return float(np.sqrt(np.pi / 2) * total / (6 * e.size))


def _box_mean(img: np.ndarray, size: int) -> np.ndarray:
    return ndimage.uniform_filter(img, size=size, mode="reflect")


def _gradient_energy(img: np.ndarray, window: int) -> np.ndarray:
    """Local mean of the squared gradient (central differences) over a box window."""
    gy = np.empty_like(img)
    gx = np.empty_like(img)
    gy[1:-1] = 0.5 * (img[2:] - img[:-2])
    gy[0] = img[1] - img[0] if img.shape[0] > 1 else 0
    gy[-1] = img[-1] - img[-2] if img.shape[0] > 1 else 0
    gx[:, 1:-1] = 0.5 * (img[:, 2:] - img[:, :-2])
    gx[:, 0] = img[:, 1] - img[:, 0] if img.shape[1] > 1 else 0
    gx[:, -1] = img[:, -1] - img[:, -2] if img.shape[1] > 1 else 0
    np.multiply(gx, gx, out=gx)
    np.multiply(gy, gy, out=gy)
    gx += gy
    return _box_mean(gx, window)


def activity_weights(
    v: np.ndarray,
    t: np.ndarray,
    config: KalmanFusionConfig,
    noise_var: tuple[float, float] = (0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel weights (w_v, w_t), summing to 1, from each camera's local activity.

    ``noise_var`` (σ_v², σ_t²) is subtracted from each camera's gradient energy: white noise of
    variance σ² adds σ² to the mean squared central-difference gradient (σ²/2 per axis), and
    sensor noise is not detail — without this a noisy flat camera would win the weights.
    """
    a_v = _gradient_energy(v, config.activity_window)
    a_t = _gradient_energy(t, config.activity_window)
    if noise_var[0] > 0:
        a_v = np.maximum(a_v - np.float32(noise_var[0]), 0, out=a_v)
    if noise_var[1] > 0:
        a_t = np.maximum(a_t - np.float32(noise_var[1]), 0, out=a_t)
    if config.heat_weight > 0:
        # Heat: how far the thermal local mean stands out from the scene's mean, scaled to the
        # visible camera's mean gradient energy so heat_weight is a unit-free trade-off.
        local = _box_mean(t, config.heat_window)
        local -= np.float32(t.mean())
        heat = local * local
        a_t = a_t + heat * np.float32(
            config.heat_weight * float(a_v.mean()) / max(float(heat.mean()), 1e-12)
        )
    # Scale-free: each activity relative to the scene's mean activity of both cameras.
    scale = np.float32(max(float(a_v.mean() + a_t.mean()) / 2, 1e-12))
    # Detail counts only above the noise: where neither camera's activity clears the larger
    # noise variance the weights fall back towards 1/2 (averaging, best against noise) instead
    # of following the noise's own fluctuations.
    floor = config.noise_floor_factor * max(noise_var[0], noise_var[1], config.min_noise_std**2)
    offset = np.float32(max(floor / float(scale), 1e-6))
    e_v = _power(a_v / scale + offset, config.activity_exponent)
    e_t = _power(a_t / scale + offset, config.activity_exponent)
    total = e_v + e_t
    w_v = e_v / total
    if config.weight_radius > 0:
        # Edge-aware smoothing of the weight map (guided by each camera's own image, as in
        # Li et al.'s GFF): the weights follow object outlines instead of the box window's square
        # footprint, so no blocky halos where the two cameras' grey levels differ.
        r, eps, sub = config.weight_radius, config.weight_eps, config.weight_subsample
        g_v = guided_filter(v, w_v, r, eps, sub)
        g_t = guided_filter(t, 1 - w_v, r, eps, sub)
        np.clip(g_v, 0, None, out=g_v)
        np.clip(g_t, 0, None, out=g_t)
        total = g_v + g_t
        vanished = total < 1e-6  # both vanish only far from any structure: keep the raw split
        total[vanished] = 1.0
        g_v /= total
        w_v = np.where(vanished, w_v, g_v).astype(np.float32, copy=False)
    return w_v, 1 - w_v


def _power(x: np.ndarray, exponent: float) -> np.ndarray:
    """x ** exponent, by repeated multiplication when the exponent is a small integer (faster)."""
    if float(exponent).is_integer() and 1 <= exponent <= 8:
        out = x.copy()
        for _ in range(int(exponent) - 1):
            out *= x
        return out
    return np.power(x, np.float32(exponent))


def guided_filter(
    guide: np.ndarray, src: np.ndarray, radius: int, eps: float, subsample: int = 1
) -> np.ndarray:
    """He, Sun & Tang's guided filter (ECCV 2010), grey guide, box windows of side 2r+1.

    ``subsample`` > 1 is He & Sun's fast guided filter (arXiv:1505.00996): the linear
    coefficients a, b are computed on every s-th pixel with radius r/s and repeated back up;
    the output still uses the full-resolution guide, so edges stay sharp.
    """
    full_guide = guide
    if subsample > 1:
        guide, src = guide[::subsample, ::subsample], src[::subsample, ::subsample]
        radius = max(1, round(radius / subsample))
    size = 2 * radius + 1
    mean_i = _box_mean(guide, size)
    mean_p = _box_mean(src, size)
    cov_ip = _box_mean(guide * src, size) - mean_i * mean_p
    var_i = _box_mean(guide * guide, size) - mean_i * mean_i
    a = cov_ip / (var_i + np.float32(eps))
    b = mean_p - a * mean_i
    mean_a, mean_b = _box_mean(a, size), _box_mean(b, size)
    if subsample > 1:
        rows, cols = full_guide.shape
        mean_a = np.repeat(np.repeat(mean_a, subsample, 0), subsample, 1)[:rows, :cols]
        mean_b = np.repeat(np.repeat(mean_b, subsample, 0), subsample, 1)[:rows, :cols]
    out = mean_a * full_guide
    out += mean_b
    return out


def measurement_noise(
    v: np.ndarray, t: np.ndarray, config: KalmanFusionConfig
) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Each camera's measurement variance R (scalar for "global", per-pixel for "activity")."""
    floor = config.min_noise_std**2
    step = config.noise_row_step
    est_v, est_t = estimate_noise_std(v, step) ** 2, estimate_noise_std(t, step) ** 2
    var_v, var_t = max(est_v, floor), max(est_t, floor)
    if config.noise_model == "global":
        return var_v, var_t
    sub = config.activity_subsample
    if sub > 1:
        # Weights from every sub-th pixel (windows then span sub× more), repeated back up: the
        # weights are smooth by construction, and this is sub² times cheaper (video).
        w_lo, _ = activity_weights(v[::sub, ::sub], t[::sub, ::sub], config, (est_v, est_t))
        w_v = np.repeat(np.repeat(w_lo, sub, 0), sub, 1)[: v.shape[0], : v.shape[1]]
        w_t = 1 - w_v
    else:
        w_v, w_t = activity_weights(v, t, config, (est_v, est_t))
    # R_f: noise variance of the weighted combination; R_s = R_f / w_s returns exactly it.
    r_f = w_v * w_v * np.float32(var_v) + w_t * w_t * np.float32(var_t)
    tiny = np.float32(1e-12)  # a weight of 0 means "ignore this camera": R very large
    return r_f / np.maximum(w_v, tiny), r_f / np.maximum(w_t, tiny)


# ---------------------------------------------------------------------------- the filter


def kalman_update(x, P, z, R, H=1.0):
    """One measurement update (Eqs. 4–6, Joseph form) on arrays or scalars; returns (x, P).

    Scalar P and R (the global noise model with a uniform prior) keep P and K scalar, so the
    whole image update is one multiply-add over x.
    """
    S = H * P * H + R  # innovation variance
    K = P * H / S  # Eq. 4: Kalman gain
    x = x + K * (z - H * x)  # Eq. 5
    one_minus_KH = 1.0 - K * H
    P = one_minus_KH * P * one_minus_KH + K * R * K  # Eq. 6, Joseph form
    return x, P


def _kalman_update_inplace(x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray, H: float):
    """``kalman_update`` for H×W arrays, overwriting x and P (no full-size temporaries kept)."""
    S = np.multiply(P, H * H)
    S += R  # S = H P Hᵀ + R
    K = np.divide(P, S, out=S)
    K *= H  # Eq. 4
    innovation = np.multiply(x, -H)
    innovation += z
    innovation *= K
    x += innovation  # Eq. 5
    one_minus_KH = np.multiply(K, -H, out=innovation)
    one_minus_KH += 1
    np.multiply(one_minus_KH, one_minus_KH, out=one_minus_KH)
    np.multiply(K, K, out=K)
    K *= R
    P *= one_minus_KH
    P += K  # Eq. 6, Joseph form: (1−KH) P (1−KH)ᵀ + K R Kᵀ
    return x, P


def kalman_fuse(
    visible: np.ndarray,
    thermal: np.ndarray,
    config: KalmanFusionConfig | None = None,
    *,
    thermal_range: tuple[float, float] | None = None,
    return_variance: bool = False,
):
    """Fuse a visible (RGB or grey) and a thermal image; float32 rows × columns in [0, 1].

    With ``return_variance`` also returns the posterior variance P per pixel.
    """
    config = config or KalmanFusionConfig()
    v, t = prepare_pair(visible, thermal, thermal_range)
    R_v, R_t = measurement_noise(v, t, config)
    x, P = _filter_pixels(v, t, R_v, R_t, config)
    fused = np.clip(x, 0.0, 1.0, out=x).astype(np.float32, copy=False)
    if return_variance:
        return fused, np.broadcast_to(np.asarray(P, np.float32), v.shape).copy()
    return fused


def _filter_pixels(v, t, R_v, R_t, config: KalmanFusionConfig):
    """Eqs. 2–6 for all pixels at once; x, P in ``config.precision``. Overwrites ``t``."""
    dtype = np.dtype(config.precision)
    A = dtype.type(config.state_transition)
    # Eq. 2–3 on the uniform prior: scalars until a per-pixel R makes them per-pixel.
    x = A * dtype.type(config.prior_mean) + dtype.type(config.control_input)
    P = A * dtype.type(config.prior_variance) * A + dtype.type(config.process_noise)
    z_v, z_t = v.astype(dtype, copy=False), t.astype(dtype, copy=False)
    if np.ndim(R_v) == 0 and np.ndim(R_t) == 0:
        # Global noise model: P and K are the same for every pixel, so Eqs. 4–6 run on scalars
        # and the image needs only x = (1−K_t H_t)[(1−K_v H_v) x⁻ + K_v z_v] + K_t z_t.
        h_v, h_t = dtype.type(config.visible_gain), dtype.type(config.thermal_gain)
        P_v = P
        _, P = kalman_update(dtype.type(0), P, dtype.type(0), dtype.type(R_v), h_v)
        K_v = P_v * h_v / (h_v * P_v * h_v + dtype.type(R_v))  # Eq. 4, visible
        P_t = P
        _, P = kalman_update(dtype.type(0), P, dtype.type(0), dtype.type(R_t), h_t)
        K_t = P_t * h_t / (h_t * P_t * h_t + dtype.type(R_t))  # Eq. 4, thermal
        keep_t = dtype.type(1) - K_t * h_t
        out = np.multiply(z_v, keep_t * K_v, dtype=dtype)  # Eq. 5, both updates folded
        out += keep_t * (dtype.type(1) - K_v * h_v) * x
        out += np.multiply(z_t, K_t, out=z_t)
        return out, P
    R_v = np.broadcast_to(np.asarray(R_v, dtype), v.shape)
    R_t = np.broadcast_to(np.asarray(R_t, dtype), v.shape)
    x = np.full(v.shape, x, dtype=dtype)
    P = np.full(v.shape, P, dtype=dtype)
    x, P = _kalman_update_inplace(x, P, z_v, R_v, float(config.visible_gain))
    x, P = _kalman_update_inplace(x, P, z_t, R_t, float(config.thermal_gain))
    return x, P


def kalman_fuse_reference(
    visible: np.ndarray,
    thermal: np.ndarray,
    config: KalmanFusionConfig | None = None,
    *,
    thermal_range: tuple[float, float] | None = None,
) -> np.ndarray:
    """The same filter as a plain Python loop over the pixels in raster order (for tests).

    Returns the unclipped float64 state x (rows × columns).
    """
    config = config or KalmanFusionConfig()
    v, t = prepare_pair(visible, thermal, thermal_range)
    R_v, R_t = measurement_noise(v, t, config)
    R_v = np.broadcast_to(np.asarray(R_v, np.float64), v.shape).ravel()
    R_t = np.broadcast_to(np.asarray(R_t, np.float64), v.shape).ravel()
    zs_v, zs_t = v.ravel().astype(np.float64), t.ravel().astype(np.float64)
    A, Bu, Q = config.state_transition, config.control_input, config.process_noise
    out = np.empty(v.size, dtype=np.float64)
    for k in range(v.size):
        x, P = config.prior_mean, config.prior_variance
        x = A * x + Bu  # Eq. 2
        P = A * P * A + Q  # Eq. 3
        for z, R, H in (
            (zs_v[k], R_v[k], config.visible_gain),
            (zs_t[k], R_t[k], config.thermal_gain),
        ):
            K = P * H / (H * P * H + R)  # Eq. 4
            x = x + K * (z - H * x)  # Eq. 5
            P = (1 - K * H) * P * (1 - K * H) + K * R * K  # Eq. 6 (Joseph)
            out[k] = x
    return out.reshape(v.shape)


# ---------------------------------------------------------------------------- video


@dataclass
class KalmanStreamConfig:
    """Per-pixel temporal Kalman filter over a visible + thermal video."""

    fusion: KalmanFusionConfig | None = None
    """The per-frame noise model (R of each camera); None = KalmanFusionConfig with
    activity_subsample=2 (weights on a half-resolution grid, for frame rate)."""
    process_noise: float = (1.0 / 255.0) ** 2
    """Q per frame (Eq. 3): the variance of a static pixel's true change between frames."""
    motion_gate: float = 4.0
    """Innovation beyond this many standard deviations means the pixel moved: P⁻ → P₀."""
    adaptive_process_noise: bool = False
    """Raise P⁻ to (innovation² − R) where the scene changed more than Q explains."""
    motion_floor: float = 4.0 / 255.0
    """...and beyond this absolute grey change, so a camera's gain flicker is not motion."""
    scene_cut_correlation: float = 0.5
    """Scene jump when the frame's correlation with the predicted state drops below this."""
    scene_cut_fraction: float = 0.9
    """...or when more than this fraction of pixels gate at once: full reset."""
    thermal_range: tuple[float, float] | None = None
    """Fixed (lo, hi) counts for 16-bit thermal video, so the scale does not flicker."""

    def __post_init__(self) -> None:
        if self.process_noise < 0:
            raise ValueError(f"process_noise must be >= 0, got {self.process_noise}")
        if self.motion_gate <= 0:
            raise ValueError(f"motion_gate must be > 0, got {self.motion_gate}")
        if self.motion_floor < 0 or not -1 <= self.scene_cut_correlation <= 1:
            raise ValueError("motion_floor must be >= 0 and scene_cut_correlation in [-1, 1]")
        if not 0 < self.scene_cut_fraction <= 1:
            raise ValueError(f"scene_cut_fraction must be in (0, 1], got {self.scene_cut_fraction}")


def _correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of two images (1.0 when either is flat: nothing to compare)."""
    fa, fb = a.ravel(), b.ravel()
    n = fa.size
    ma, mb = float(fa.mean(dtype=np.float64)), float(fb.mean(dtype=np.float64))
    cov = float(np.dot(fa, fb)) / n - ma * mb
    var_a = float(np.dot(fa, fa)) / n - ma * ma
    var_b = float(np.dot(fb, fb)) / n - mb * mb
    if var_a <= 1e-12 or var_b <= 1e-12:
        return 1.0
    return cov / np.sqrt(var_a * var_b)


class KalmanFusionStream:
    """Fuse a video frame by frame, carrying each pixel's (x, P) across frames.

    ``update(visible, thermal)`` returns the fused frame (float32 rows × columns in [0, 1]);
    ``reset()`` forgets the state. ``last_scene_cut`` and ``last_moving_fraction`` report the
    most recent frame's gating.
    """

    def __init__(self, config: KalmanStreamConfig | None = None) -> None:
        self.config = config or KalmanStreamConfig()
        self.fusion_config = self.config.fusion or KalmanFusionConfig(activity_subsample=2)
        self.x: np.ndarray | None = None  # fused intensity per pixel
        self.P: np.ndarray | None = None  # its variance
        self.frames = 0
        self.last_scene_cut = False
        self.last_moving_fraction = 0.0
        self.last_correlation = 1.0
        self._buf_a = self._buf_b = self._buf_c = self._mask = None  # work arrays, reused

    def reset(self) -> None:
        self.x = None
        self.P = None
        self.frames = 0

    def update(self, visible: np.ndarray, thermal: np.ndarray) -> np.ndarray:
        """Fuse the next frame pair; returns a new float32 rows × columns array in [0, 1]."""
        cfg, fcfg = self.config, self.fusion_config
        v, t = prepare_pair(visible, thermal, cfg.thermal_range)
        R_v, R_t = measurement_noise(v, t, fcfg)
        # The two sequential updates (visible, then thermal) with H = 1 equal one update with
        # their information-weighted mean z_f and variance R_f (exact for a linear-Gaussian
        # model; tested against kalman_update). One update per frame halves the array passes.
        h_v, h_t = np.float32(fcfg.visible_gain), np.float32(fcfg.thermal_gain)
        info = h_v * h_v / R_v + h_t * h_t / R_t
        R_f = np.float32(1.0) / np.asarray(info, np.float32)  # scalar for the global model
        z_f = v
        z_f *= R_f * h_v / np.asarray(R_v, np.float32)
        t *= R_f * h_t / np.asarray(R_t, np.float32)
        z_f += t  # (float32, rows × columns), v's buffer reused
        self.last_scene_cut = False
        if self.x is None or self.x.shape != z_f.shape:
            return self._start(z_f, R_f, first=True)
        x, P = self.x, self.P
        A = np.float32(fcfg.state_transition)
        if A != 1:
            x *= A  # Eq. 2 (B u = 0 unless configured)
            P *= A * A
        if fcfg.control_input:
            x += np.float32(fcfg.control_input)
        P += np.float32(cfg.process_noise)  # Eq. 3
        innovation = np.subtract(z_f, x, out=self._buf_a)
        self.last_correlation = _correlation(z_f, x)
        # Gate: |ν| > motion_gate · √(P⁻ + R) and |ν| > motion_floor  → the pixel moved.
        S = np.add(P, R_f, out=self._buf_b)
        ratio = np.multiply(innovation, innovation, out=self._buf_c)
        floor_ok = ratio > np.float32(cfg.motion_floor**2)
        ratio /= S
        moving = np.greater(ratio, np.float32(cfg.motion_gate**2), out=self._mask)
        moving &= floor_ok
        self.last_moving_fraction = float(np.count_nonzero(moving)) / moving.size
        if (
            self.last_correlation < cfg.scene_cut_correlation
            or self.last_moving_fraction > cfg.scene_cut_fraction
        ):
            self.last_scene_cut = True
            return self._start(z_f, R_f, first=False)
        if cfg.adaptive_process_noise:
            # Innovation-matched Q: where the change exceeds what P⁻ + R explain, P⁻ → ν² − R.
            np.maximum(P, innovation * innovation - R_f, out=P)
        # A moved pixel forgets its history: diffuse prior, so it follows this frame at once.
        np.putmask(P, moving, np.float32(fcfg.prior_variance))
        S = np.add(P, R_f, out=self._buf_b)
        K = np.divide(P, S, out=S)  # Eq. 4 (H = 1)
        x += np.multiply(K, innovation, out=innovation)  # Eq. 5
        one_minus_K = np.subtract(np.float32(1), K, out=self._buf_c)
        one_minus_K *= one_minus_K
        P *= one_minus_K
        K *= K
        K *= R_f
        P += K  # Eq. 6, Joseph form
        self.frames += 1
        return np.clip(x, 0.0, 1.0)

    def _start(self, z_f: np.ndarray, R_f, first: bool) -> np.ndarray:
        """(Re)start the state from one frame: x = z_f, P = R_f."""
        self.x = z_f
        self.P = np.empty_like(z_f)
        self.P[...] = R_f
        if first or self._buf_a is None or self._buf_a.shape != z_f.shape:
            self._buf_a = np.empty_like(z_f)
            self._buf_b = np.empty_like(z_f)
            self._buf_c = np.empty_like(z_f)
            self._mask = np.empty(z_f.shape, dtype=bool)
        self.frames = 1
        self.last_moving_fraction = 1.0
        return np.clip(self.x, 0.0, 1.0)
