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
  detail or heat. Per camera an activity map a_s(p) (local gradient energy in a box window, and
  for thermal also how far the local mean stands out from the scene's — heat), turned into
  weights w_s = a_s^γ / Σ a^γ. R_s = R_f / w_s, with R_f = Σ w_s² σ_s² the noise variance of the
  weighted combination, so the update returns the weighted mean *and* the right variance R_f
  for the temporal filter. Where a camera is flat its R goes to infinity and it is ignored.

**Video.** ``KalmanFusionStream`` keeps x, P per pixel across frames: A = 1, Q =
``process_noise`` per frame, so static parts average sensor noise over time. A pixel whose
measurement disagrees with its prediction by more than ``motion_gate`` standard deviations has
moved: its P⁻ is raised to the diffuse prior, so it follows the new value at once (no ghost of
a walking person). When more than ``scene_cut_fraction`` of the pixels gate at once the scene has
jumped and the whole state resets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from firebot.vision.imageio import check_image, to_grey_float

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
    activity_exponent: float = 2.0
    """γ: weights ∝ activity^γ; larger γ approaches picking the more active camera."""
    heat_weight: float = 0.1
    """How much thermal saliency (local mean above/below the scene mean) adds to thermal activity."""
    heat_window: int = 15
    """Box window side for the thermal saliency's local mean."""
    weight_radius: int = 15
    """Radius of the guided filter that smooths the weight map along edges (0 = off)."""
    weight_eps: float = 0.1
    """ε of that guided filter (larger = smoother, less edge-bound)."""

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


def estimate_noise_std(img: np.ndarray) -> float:
    """Immerkær's fast noise std estimate of a grey float image (CVIU 64(2), 1996).

    σ = √(π/2) / (6 (W−2)(H−2)) · Σ |I ∗ N|, N = [[1,−2,1],[−2,4,−2],[1,−2,1]].
    """
    img = np.asarray(img, dtype=np.float32)
    if img.shape[0] < 3 or img.shape[1] < 3:
        return 0.0
    # N = L⊗L with L = [1, -2, 1], so the 3×3 mask is two 1-D second differences.
    d = img[:, :-2] - 2 * img[:, 1:-1] + img[:, 2:]
    d = d[:-2] - 2 * d[1:-1] + d[2:]
    rows, cols = img.shape
    return float(
        np.sqrt(np.pi / 2) * np.abs(d, dtype=np.float64).sum() / (6 * (cols - 2) * (rows - 2))
    )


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
    v: np.ndarray, t: np.ndarray, config: KalmanFusionConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel weights (w_v, w_t), summing to 1, from each camera's local activity."""
    a_v = _gradient_energy(v, config.activity_window)
    a_t = _gradient_energy(t, config.activity_window)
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
    g = np.float32(config.activity_exponent)
    e_v = (a_v / scale + np.float32(1e-6)) ** g
    e_t = (a_t / scale + np.float32(1e-6)) ** g
    total = e_v + e_t
    w_v = e_v / total
    if config.weight_radius > 0:
        # Edge-aware smoothing of the weight map (guided by each camera's own image, as in
        # Li et al.'s GFF): the weights follow object outlines instead of the box window's square
        # footprint, so no blocky halos where the two cameras' grey levels differ.
        g_v = guided_filter(v, w_v, config.weight_radius, config.weight_eps)
        g_t = guided_filter(t, 1 - w_v, config.weight_radius, config.weight_eps)
        np.clip(g_v, 0, None, out=g_v)
        np.clip(g_t, 0, None, out=g_t)
        total = g_v + g_t
        total[total < 1e-6] = 1.0  # both vanish only far from any structure: keep the raw split
        w_v = np.where(total == 1.0, w_v, g_v / total).astype(np.float32)
    return w_v, 1 - w_v


def guided_filter(guide: np.ndarray, src: np.ndarray, radius: int, eps: float) -> np.ndarray:
    """He, Sun & Tang's guided filter (ECCV 2010), grey guide, box windows of side 2r+1."""
    size = 2 * radius + 1
    mean_i = _box_mean(guide, size)
    mean_p = _box_mean(src, size)
    cov_ip = _box_mean(guide * src, size) - mean_i * mean_p
    var_i = _box_mean(guide * guide, size) - mean_i * mean_i
    a = cov_ip / (var_i + np.float32(eps))
    b = mean_p - a * mean_i
    return _box_mean(a, size) * guide + _box_mean(b, size)


def measurement_noise(
    v: np.ndarray, t: np.ndarray, config: KalmanFusionConfig
) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Each camera's measurement variance R (scalar for "global", per-pixel for "activity")."""
    floor = config.min_noise_std**2
    var_v = max(estimate_noise_std(v) ** 2, floor)
    var_t = max(estimate_noise_std(t) ** 2, floor)
    if config.noise_model == "global":
        return var_v, var_t
    w_v, w_t = activity_weights(v, t, config)
    # R_f: noise variance of the weighted combination; R_s = R_f / w_s returns exactly it.
    r_f = w_v * w_v * np.float32(var_v) + w_t * w_t * np.float32(var_t)
    tiny = np.float32(1e-12)  # a weight of 0 means "ignore this camera": R very large
    return r_f / np.maximum(w_v, tiny), r_f / np.maximum(w_t, tiny)


# ---------------------------------------------------------------------------- the filter


def kalman_update(x, P, z, R, H=1.0):
    """One measurement update (Eqs. 4–6, Joseph form) on arrays; returns (x, P)."""
    S = H * P * H + R  # innovation variance
    K = P * H / S  # Eq. 4: Kalman gain
    x = x + K * (z - H * x)  # Eq. 5
    one_minus_KH = 1.0 - K * H
    P = one_minus_KH * P * one_minus_KH + K * R * K  # Eq. 6, Joseph form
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
    shape = v.shape
    # All pixels as one flat float64 array (raster order); float64 keeps the diffuse prior exact.
    x = np.full(v.size, config.prior_mean, dtype=np.float64)
    P = np.full(v.size, config.prior_variance, dtype=np.float64)
    x = config.state_transition * x + config.control_input  # Eq. 2
    P = config.state_transition * P * config.state_transition + config.process_noise  # Eq. 3
    R_v = np.ravel(np.asarray(R_v, np.float64)) if np.ndim(R_v) else float(R_v)
    R_t = np.ravel(np.asarray(R_t, np.float64)) if np.ndim(R_t) else float(R_t)
    x, P = kalman_update(x, P, v.ravel(), R_v, config.visible_gain)
    x, P = kalman_update(x, P, t.ravel(), R_t, config.thermal_gain)
    fused = np.clip(x, 0.0, 1.0).astype(np.float32).reshape(shape)
    if return_variance:
        return fused, P.astype(np.float32).reshape(shape)
    return fused


def kalman_fuse_reference(
    visible: np.ndarray,
    thermal: np.ndarray,
    config: KalmanFusionConfig | None = None,
    *,
    thermal_range: tuple[float, float] | None = None,
) -> np.ndarray:
    """The same filter as a plain Python loop over the pixels in raster order (for tests)."""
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
        out[k] = min(max(x, 0.0), 1.0)
    return out.astype(np.float32).reshape(v.shape)


# ---------------------------------------------------------------------------- video


@dataclass
class KalmanStreamConfig:
    """Per-pixel temporal Kalman filter over a visible + thermal video."""

    fusion: KalmanFusionConfig | None = None
    """The per-frame noise model (R of each camera); None = KalmanFusionConfig()."""
    process_noise: float = (2.0 / 255.0) ** 2
    """Q per frame (Eq. 3): the variance of a static pixel's true change between frames."""
    motion_gate: float = 3.0
    """Innovation beyond this many standard deviations means the pixel moved: P⁻ → P₀."""
    scene_cut_fraction: float = 0.5
    """If more than this fraction of pixels gate in one frame, the scene jumped: full reset."""
    thermal_range: tuple[float, float] | None = None
    """Fixed (lo, hi) counts for 16-bit thermal video, so the scale does not flicker."""

    def __post_init__(self) -> None:
        if self.process_noise < 0:
            raise ValueError(f"process_noise must be >= 0, got {self.process_noise}")
        if self.motion_gate <= 0:
            raise ValueError(f"motion_gate must be > 0, got {self.motion_gate}")
        if not 0 < self.scene_cut_fraction <= 1:
            raise ValueError(f"scene_cut_fraction must be in (0, 1], got {self.scene_cut_fraction}")


class KalmanFusionStream:
    """Fuse a video frame by frame, carrying each pixel's (x, P) across frames.

    ``update(visible, thermal)`` returns the fused frame (float32 rows × columns in [0, 1]);
    ``reset()`` forgets the state. ``last_scene_cut`` and ``last_moving_fraction`` report the
    most recent frame's gating.
    """

    def __init__(self, config: KalmanStreamConfig | None = None) -> None:
        self.config = config or KalmanStreamConfig()
        self.fusion_config = self.config.fusion or KalmanFusionConfig()
        self.x: np.ndarray | None = None  # fused intensity per pixel
        self.P: np.ndarray | None = None  # its variance
        self.frames = 0
        self.last_scene_cut = False
        self.last_moving_fraction = 0.0

    def reset(self) -> None:
        self.x = None
        self.P = None
        self.frames = 0

    def update(self, visible: np.ndarray, thermal: np.ndarray) -> np.ndarray:
        cfg, fcfg = self.config, self.fusion_config
        v, t = prepare_pair(visible, thermal, cfg.thermal_range)
        R_v, R_t = measurement_noise(v, t, fcfg)
        R_v = np.broadcast_to(np.asarray(R_v, np.float32), v.shape)
        R_t = np.broadcast_to(np.asarray(R_t, np.float32), v.shape)
        # This frame alone: the information-weighted measurement and its variance.
        info = 1.0 / R_v + 1.0 / R_t
        R_f = (1.0 / info).astype(np.float32)
        z_f = ((v / R_v + t / R_t) * R_f).astype(np.float32)
        self.last_scene_cut = False
        if self.x is None or self.x.shape != v.shape:
            self.x, self.P = z_f, R_f.copy()
            self.frames = 1
            self.last_moving_fraction = 1.0
            return np.clip(self.x, 0.0, 1.0)
        A = np.float32(fcfg.state_transition)
        x_prior = A * self.x + np.float32(fcfg.control_input)  # Eq. 2
        P_prior = A * self.P * A + np.float32(cfg.process_noise)  # Eq. 3
        innovation = z_f - x_prior
        moving = innovation * innovation > np.float32(cfg.motion_gate**2) * (P_prior + R_f)
        self.last_moving_fraction = float(moving.mean())
        if self.last_moving_fraction > cfg.scene_cut_fraction:
            self.last_scene_cut = True
            self.x, self.P = z_f, R_f.copy()
            self.frames = 1
            return np.clip(self.x, 0.0, 1.0)
        # A moved pixel forgets its history: diffuse prior, so it follows this frame at once.
        P_prior = np.where(moving, np.float32(fcfg.prior_variance), P_prior)
        x, P = kalman_update(x_prior, P_prior, v, R_v, np.float32(fcfg.visible_gain))
        x, P = kalman_update(x, P, t, R_t, np.float32(fcfg.thermal_gain))
        self.x, self.P = x.astype(np.float32), P.astype(np.float32)
        self.frames += 1
        return np.clip(self.x, 0.0, 1.0)


# ---------------------------------------------------------------------------- dispatch


def fuse(visible: np.ndarray, thermal: np.ndarray, method: str = "kalman", **kw) -> np.ndarray:
    """Fuse with any of ``FUSION_METHODS``; keyword options go to that method."""
    from firebot.vision import fusion_baselines as fb

    if method == "kalman":
        return kalman_fuse(visible, thermal, kw.pop("config", None), **kw)
    if method == "kalman_global":
        config = kw.pop("config", None) or KalmanFusionConfig(noise_model="global")
        return kalman_fuse(visible, thermal, config, **kw)
    table = {
        "kalman_pyramid": fb.kalman_pyramid_fuse,
        "average": fb.average_fuse,
        "max": fb.max_fuse,
        "laplacian": fb.laplacian_fuse,
        "dwt": fb.dwt_fuse,
        "gff": fb.gff_fuse,
    }
    if method not in table:
        raise ValueError(f"unknown fusion method {method!r}; choose one of {list(FUSION_METHODS)}")
    return table[method](visible, thermal, **kw)
