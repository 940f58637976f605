"""Smoke between the cameras and the scene: Beer–Lambert attenuation plus the smoke's own light.

Per pixel, over the distance ``d`` along the pixel's ray (from the depth render):

* visible (Koschmieder): I' = I·e^(−σ_v·d) + A·(1 − e^(−σ_v·d)), A = the airlight (the smoke's
  grey, lit by the room's light),
* thermal: L' = L·e^(−σ_t·d) + L(T_smoke)·(1 − e^(−σ_t·d)), the smoke emitting at its own
  temperature (Kirchhoff: what it absorbs it emits).

Numbers (:class:`SmokeConfig`):

* σ_v = K / V with Koschmieder's K = ln(1/0.02) = 3.912 (2 % contrast threshold) and the
  visibility V of each level: ``light`` V = 10 m (a smoky corridor one can still walk through),
  ``dense`` V = 1.5 m (the brief's dense smoke; Jin (1978) finds people in dense fire smoke see
  only 1–3 m). So σ_v = 0.39 m⁻¹ (light) and 2.6 m⁻¹ (dense).
* σ_t = σ_v / 50. Why so much smaller: fire smoke particles are ~0.1–1 µm across, so visible
  light (0.4–0.7 µm) meets them near the Mie resonance (extinction efficiency ~2–4) while at
  8–14 µm they are deep in the Rayleigh regime (size parameter πd/λ ≈ 0.1–0.3, efficiency
  ~0.02–0.1): one to two orders of magnitude less extinction, which is why thermal imaging
  cameras are firefighters' tool in smoke. The ratio 1/50 is our estimate in that range, not a
  measured value for a particular fuel. Dense smoke: σ_t = 0.052 m⁻¹ (5 m → 77 % transmitted).
* Depth (the D435's active IR stereo at 850 nm is attenuated like visible light): a pixel whose
  one-way transmittance e^(−σ_v·d) is below ``depth_min_transmittance`` (5 %) loses its depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SMOKE_LEVELS = ("none", "light", "dense")


def check_smoke_level(level: str) -> str:
    """``level`` if it is one of :data:`SMOKE_LEVELS`; else a ValueError naming both."""
    if level not in SMOKE_LEVELS:
        raise ValueError(
            f"unknown smoke level {level!r}; smoke level must be one of {', '.join(SMOKE_LEVELS)}"
        )
    return level
KOSCHMIEDER_CONSTANT = 3.912
"""ln(1/0.02): visibility V = 3.912/σ for a 2 % contrast threshold (Koschmieder 1924)."""


@dataclass(frozen=True)
class SmokeConfig:
    """How thick the smoke is and how it looks (see the module docstring for the sources)."""

    level: str = "none"
    """``none``, ``light`` or ``dense``."""
    light_visibility_m: float = 10.0
    """Visibility V in light smoke, m."""
    dense_visibility_m: float = 1.5
    """Visibility V in dense smoke, m (people see 1–3 m in dense fire smoke, Jin 1978)."""
    thermal_extinction_ratio: float = 0.02
    """σ_t / σ_v for 8–14 µm against visible light (Mie vs Rayleigh regime, module docstring)."""
    airlight_rgb: tuple[float, float, float] = (0.55, 0.55, 0.55)
    """The smoke's own colour in the visible image, linear [0, 1] per channel (a lit grey)."""
    temperature_c: float | None = None
    """The smoke's temperature for its thermal emission, °C; None = the scene's ambient."""
    depth_min_transmittance: float = 0.05
    """Depth pixels whose transmittance is below this are missing (the projector is lost)."""

    def __post_init__(self) -> None:
        check_smoke_level(self.level)
        if not (self.light_visibility_m > 0 and self.dense_visibility_m > 0):
            raise ValueError("smoke visibilities must be > 0 m")
        if not 0 <= self.thermal_extinction_ratio <= 1:
            raise ValueError(
                f"thermal_extinction_ratio must be in [0, 1], got {self.thermal_extinction_ratio}"
            )
        if len(self.airlight_rgb) != 3 or not all(0 <= c <= 1 for c in self.airlight_rgb):
            raise ValueError(f"airlight_rgb must be 3 values in [0, 1], got {self.airlight_rgb}")

    @property
    def visibility_m(self) -> float:
        """Visibility V of this level, m (inf without smoke)."""
        return {
            "none": np.inf,
            "light": self.light_visibility_m,
            "dense": self.dense_visibility_m,
        }[self.level]

    @property
    def sigma_visible(self) -> float:
        """Visible extinction coefficient σ_v = 3.912 / V, m⁻¹."""
        return KOSCHMIEDER_CONSTANT / self.visibility_m

    @property
    def sigma_thermal(self) -> float:
        """LWIR extinction coefficient σ_t, m⁻¹."""
        return self.sigma_visible * self.thermal_extinction_ratio


def _check_range(range_m: np.ndarray, shape: tuple[int, ...], what: str) -> np.ndarray:
    range_m = np.asarray(range_m, dtype=np.float32)
    if range_m.shape != shape:
        raise ValueError(
            f"range image shape {range_m.shape} does not match the {what} image's {shape} "
            "(render the depth from the same camera at the same size)"
        )
    if np.any(range_m < 0):
        raise ValueError("ranges must be >= 0 m (inf for rays that hit nothing)")
    return range_m


def transmittance(range_m: np.ndarray, sigma: float) -> np.ndarray:
    """Beer–Lambert e^(−σ·d) per pixel, float32 (0 for infinite range in smoke, 1 without)."""
    if sigma == 0:
        return np.ones(np.shape(range_m), np.float32)
    return np.exp(-sigma * np.asarray(range_m, np.float32)).astype(np.float32)


def smoke_visible(rgb: np.ndarray, range_m: np.ndarray, config: SmokeConfig) -> np.ndarray:
    """Koschmieder's law on an RGB image (H, W, 3) uint8 → uint8, ``range_m`` (H, W) along rays."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"visible image must be (H, W, 3) uint8, got {rgb.dtype} {rgb.shape}")
    range_m = _check_range(range_m, rgb.shape[:2], "visible")
    if config.level == "none":
        return rgb.copy()
    t = transmittance(range_m, config.sigma_visible)[..., None]  # (H, W, 1)
    airlight = 255.0 * np.asarray(config.airlight_rgb, np.float32)  # (3,)
    out = rgb.astype(np.float32) * t + airlight * (1.0 - t)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def smoke_thermal(
    radiance: np.ndarray, range_m: np.ndarray, config: SmokeConfig, smoke_radiance: float
) -> np.ndarray:
    """Beer–Lambert with the smoke's emission on a radiance image (H, W) → float64.

    ``smoke_radiance`` is the in-band radiance of a black body at the smoke's temperature
    (``firebot.sim.thermal.band_radiance(T_smoke)``).
    """
    radiance = np.asarray(radiance, np.float64)
    if radiance.ndim != 2:
        raise ValueError(f"radiance image must be (H, W), got shape {radiance.shape}")
    range_m = _check_range(range_m, radiance.shape, "thermal")
    if config.level == "none":
        return radiance.copy()
    t = transmittance(range_m, config.sigma_thermal).astype(np.float64)
    return radiance * t + smoke_radiance * (1.0 - t)


def depth_lost_in_smoke(range_m: np.ndarray, config: SmokeConfig) -> np.ndarray:
    """(H, W) bool: depth pixels the smoke hides (transmittance below the config's threshold)."""
    if config.level == "none":
        return np.zeros(np.shape(range_m), bool)
    return transmittance(range_m, config.sigma_visible) < config.depth_min_transmittance
