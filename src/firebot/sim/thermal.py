"""Thermal radiometry and the LWIR sensor model (a FLIR Lepton 3.5-like microbolometer).

The scene contract: a geom's thermal behaviour is a :class:`ThermalSurface`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np


@dataclass(frozen=True)
class ThermalSurface:
    """How one geom looks to a thermal camera (the contract between a scene and the sensors)."""

    temperature_c: float
    """Base / uniform temperature of the geom, °C."""
    emissivity: float
    """LWIR (8–14 µm) emissivity in (0, 1]: skin ≈ 0.98, painted walls ≈ 0.9, polished metal ≈ 0.1."""
    thermal_texture: str | None = None
    """Name of a texture whose grey g ∈ [0, 1] maps linearly onto ``texture_range_c``."""
    texture_range_c: tuple[float, float] = (0.0, 0.0)
    """Temperatures (°C) at grey 0 and grey 1 of ``thermal_texture``."""
    heated_by_fires: bool = False
    """Walls / floor: temperature from ``building.surface_temperature_c(points_world, building, t)``."""

    def __post_init__(self) -> None:
        if not 0.0 < self.emissivity <= 1.0:
            raise ValueError(f"emissivity must be in (0, 1], got {self.emissivity}")
        if not self.temperature_c > -273.15:
            raise ValueError(f"temperature_c must be above absolute zero, got {self.temperature_c}")
        if self.thermal_texture is not None and len(self.texture_range_c) != 2:
            raise ValueError(
                f"texture_range_c must be (grey-0 °C, grey-1 °C), got {self.texture_range_c}"
            )


# ---------------------------------------------------------------------------- radiometry

PLANCK_H = 6.62607015e-34
"""Planck constant, J·s (SI 2019, exact)."""
LIGHT_C = 2.99792458e8
"""Speed of light, m/s (exact)."""
BOLTZMANN_K = 1.380649e-23
"""Boltzmann constant, J/K (exact)."""
KELVIN = 273.15
LWIR_BAND_M: tuple[float, float] = (8e-6, 14e-6)
"""The Lepton 3.5's spectral band, 8–14 µm (datasheet: "nominally 8 to 14 µm")."""
_LUT_RANGE_C = (-60.0, 1400.0)
_LUT_STEP_C = 0.1


def spectral_radiance(wavelength_m: np.ndarray, temperature_k: np.ndarray) -> np.ndarray:
    """Planck's law: black-body spectral radiance, W·m⁻²·sr⁻¹·m⁻¹ (broadcasts its arguments)."""
    wavelength_m = np.asarray(wavelength_m, dtype=np.float64)
    temperature_k = np.asarray(temperature_k, dtype=np.float64)
    c1 = 2.0 * PLANCK_H * LIGHT_C**2
    c2 = PLANCK_H * LIGHT_C / BOLTZMANN_K
    # expm1 keeps precision where hc/λkT is small (hot sources, long wavelengths)
    return c1 / wavelength_m**5 / np.expm1(c2 / (wavelength_m * temperature_k))


def band_radiance_exact(
    temperature_c: np.ndarray, band_m: tuple[float, float] = LWIR_BAND_M, n: int = 601
) -> np.ndarray:
    """In-band radiance ∫ L_λ(T) dλ over ``band_m``, W·m⁻²·sr⁻¹ (Simpson's rule, ``n`` points)."""
    from scipy.integrate import simpson

    wavelengths = np.linspace(band_m[0], band_m[1], n)
    t = np.asarray(temperature_c, dtype=np.float64)[..., None] + KELVIN
    return simpson(spectral_radiance(wavelengths, t), x=wavelengths, axis=-1)


@lru_cache(maxsize=4)
def radiance_table(band_m: tuple[float, float] = LWIR_BAND_M) -> tuple[np.ndarray, np.ndarray]:
    """(temperatures °C, in-band radiances W·m⁻²·sr⁻¹) from −60 to 1400 °C every 0.1 °C.

    Linear interpolation in this table is within 1e-6 (relative) of the integral: the radiance's
    curvature over 0.1 °C is tiny. Computed once per band (≈ 0.5 s), then cached.
    """
    temperatures = np.arange(_LUT_RANGE_C[0], _LUT_RANGE_C[1] + _LUT_STEP_C / 2, _LUT_STEP_C)
    chunks = [band_radiance_exact(c, band_m, n=241) for c in np.array_split(temperatures, 16)]
    radiances = np.concatenate(chunks)
    temperatures.setflags(write=False)
    radiances.setflags(write=False)
    return temperatures, radiances


def _check_table_range(temperature_c: np.ndarray) -> None:
    low, high = _LUT_RANGE_C
    if temperature_c.size and not (
        np.nanmin(temperature_c) >= low and np.nanmax(temperature_c) <= high
    ):
        raise ValueError(
            f"temperatures must be in [{low:g}, {high:g}] °C for the radiance table, got "
            f"[{np.nanmin(temperature_c):.1f}, {np.nanmax(temperature_c):.1f}] °C"
        )


def band_radiance(temperature_c: np.ndarray) -> np.ndarray:
    """In-band (8–14 µm) black-body radiance of ``temperature_c`` (°C), W·m⁻²·sr⁻¹, float64."""
    temperature_c = np.asarray(temperature_c, dtype=np.float64)
    _check_table_range(temperature_c)
    temperatures, radiances = radiance_table()
    return np.interp(temperature_c, temperatures, radiances)


def radiance_to_celsius(radiance: np.ndarray) -> np.ndarray:
    """The black-body temperature (°C) with in-band radiance ``radiance`` (inverse of
    :func:`band_radiance`; radiance is monotonic in temperature). Outside the table: clipped."""
    temperatures, radiances = radiance_table()
    return np.interp(np.asarray(radiance, dtype=np.float64), radiances, temperatures)


def radiance_slope(temperature_c: float) -> float:
    """dL/dT of the in-band radiance at ``temperature_c``, W·m⁻²·sr⁻¹·K⁻¹ (central difference)."""
    step = 0.01
    return float(
        (band_radiance(temperature_c + step) - band_radiance(temperature_c - step)) / (2 * step)
    )


def apparent_radiance(
    temperature_c: np.ndarray, emissivity: np.ndarray, ambient_c: float
) -> np.ndarray:
    """What leaves a grey opaque surface towards the camera: L = ε·L(T) + (1 − ε)·L(T_amb).

    The second term is the surroundings' radiation reflected by the surface (Kirchhoff: an
    opaque grey body reflects 1 − ε); the surroundings are taken at the ambient temperature.
    """
    emissivity = np.asarray(emissivity, dtype=np.float64)
    return emissivity * band_radiance(temperature_c) + (1.0 - emissivity) * band_radiance(
        ambient_c
    )


# ---------------------------------------------------------------------------- the sensor

COUNTS_MAX = 2**14 - 1
"""14-bit radiometric output (the Lepton's RAW14 video format)."""

GAIN_MODES = ("high", "low", "auto")


@dataclass(frozen=True)
class ThermalCameraConfig:
    """A FLIR Lepton 3.5-like LWIR camera (numbers from the Lepton 3.5 datasheet unless noted)."""

    width: int = 160
    """Pixels (columns): Lepton 3.5 is 160 × 120."""
    height: int = 120
    horizontal_fov_deg: float = 57.0
    """Lepton 3.5 horizontal field of view (71° diagonal). The vertical fovy of the camera in the
    model follows from it and the 4:3 aspect (``firebot.sim.head.HeadConfig.thermal_fovy_deg``)."""
    netd_k: float = 0.05
    """Temporal noise: noise-equivalent temperature difference at 30 °C, K (datasheet: < 50 mK).
    Applied as Gaussian noise in radiance of std NETD · dL/dT(30 °C)."""
    netd_reference_c: float = 30.0
    blur_sigma_px: float = 1.0
    """Optics blur, Gaussian std in pixels (a small f/1.1 lens at 12 µm pitch: spot ≈ 1–2 pixels)."""
    fpn_offset_netd: float = 0.5
    """Fixed-pattern offset noise per pixel, std in NETD units (residual after the Lepton's
    flat-field correction; an assumption: the datasheet does not give it)."""
    fpn_gain_std: float = 0.0005
    """Fixed-pattern gain (responsivity) non-uniformity per pixel, relative std (assumption; at
    30 °C it adds ≈ 34 mK of spatial noise, at 800 °C ≈ 2 K)."""
    fpn_seed: int = 0
    """Seeds this camera's fixed pattern: constant over frames, different per camera."""
    noise: bool = True
    """False: no temporal noise and no fixed-pattern noise (for known-answer tests)."""
    gain_mode: str = "auto"
    """``high``: −10…140 °C over 14 bits (datasheet high-gain range; ≈ 0.01 K per count at 30 °C);
    ``low``: −10…1000 °C (the Lepton's low gain reaches 450 °C; extended here so a fire stays
    radiometric; ≈ 0.2 K per count at 30 °C); ``auto``: high unless the frame has pixels above
    the high-gain range, like the Lepton's automatic gain switching (without its hysteresis)."""
    high_gain_range_c: tuple[float, float] = (-10.0, 140.0)
    low_gain_range_c: tuple[float, float] = (-10.0, 1000.0)
    agc: str = "heq"
    """Display image: ``heq`` (histogram equalisation with a clip limit, the Lepton's default
    AGC) or ``linear`` (min–max of the frame after dropping ``agc_tail`` at each end)."""
    agc_clip: float = 0.02
    """HEQ clip limit: a histogram bin holds at most this fraction of the pixels, so a large
    uniform wall does not take most of the grey levels."""
    agc_tail: float = 0.005
    agc_min_span_c: float = 8.0
    """The AGC's largest gain: no 1 K of a scene gets more than 255 / ``agc_min_span_c`` grey
    levels (the Lepton's AGC "max gain" limit). Without it a room at one temperature is
    stretched until its 50 mK of noise fills the whole grey range; with it a uniform room stays
    mid-dark and a 34 °C person stands out of it. 0 turns the limit off."""

    def __post_init__(self) -> None:
        if self.width < 2 or self.height < 2:
            raise ValueError(f"thermal image must be at least 2×2, got {self.width}×{self.height}")
        if not self.netd_k > 0:
            raise ValueError(f"netd_k must be > 0, got {self.netd_k}")
        if self.blur_sigma_px < 0 or self.fpn_offset_netd < 0 or self.fpn_gain_std < 0:
            raise ValueError("blur_sigma_px, fpn_offset_netd and fpn_gain_std must be >= 0")
        if self.gain_mode not in GAIN_MODES:
            raise ValueError(f"gain_mode must be one of {GAIN_MODES}, got {self.gain_mode!r}")
        if self.agc not in ("heq", "linear"):
            raise ValueError(f"agc must be 'heq' or 'linear', got {self.agc!r}")
        for name in ("high_gain_range_c", "low_gain_range_c"):
            low, high = getattr(self, name)
            if not low < high:
                raise ValueError(f"{name} must be (low, high) with low < high, got {(low, high)}")
            _check_table_range(np.array([low, high]))

    def gain_range_c(self, gain: str) -> tuple[float, float]:
        if gain == "high":
            return self.high_gain_range_c
        if gain == "low":
            return self.low_gain_range_c
        raise ValueError(f"gain must be 'high' or 'low' for a frame, got {gain!r}")


def celsius_to_counts(
    temperature_c: np.ndarray, gain: str = "high", config: ThermalCameraConfig | None = None
) -> np.ndarray:
    """14-bit counts (uint16) a noise-free pixel reports for a black body at ``temperature_c``.

    Counts are linear in in-band radiance (the Lepton's radiometric raw output): 0 at the gain
    range's lower temperature, 16383 at its upper one, clipped outside.
    """
    config = config or ThermalCameraConfig()
    return radiance_to_counts(band_radiance(temperature_c), gain, config)


def radiance_to_counts(
    radiance: np.ndarray, gain: str = "high", config: ThermalCameraConfig | None = None
) -> np.ndarray:
    config = config or ThermalCameraConfig()
    low, high = band_radiance(np.array(config.gain_range_c(gain)))
    counts = np.rint((np.asarray(radiance, np.float64) - low) * (COUNTS_MAX / (high - low)))
    return np.clip(counts, 0, COUNTS_MAX).astype(np.uint16)


def counts_to_radiance(
    counts: np.ndarray, gain: str = "high", config: ThermalCameraConfig | None = None
) -> np.ndarray:
    config = config or ThermalCameraConfig()
    low, high = band_radiance(np.array(config.gain_range_c(gain)))
    return low + np.asarray(counts, np.float64) * ((high - low) / COUNTS_MAX)


def counts_to_celsius(
    counts: np.ndarray, gain: str = "high", config: ThermalCameraConfig | None = None
) -> np.ndarray:
    """The apparent (black-body-equivalent, ε = 1) temperature °C of 14-bit counts, float32.

    A surface of emissivity ε < 1 reads between its true and the reflected ambient temperature
    (skin, ε = 0.98, at 34 °C in a 25 °C room reads ≈ 33.8 °C), as a real camera set to ε = 1.
    """
    return radiance_to_celsius(counts_to_radiance(counts, gain, config)).astype(np.float32)


class ThermalSensor:
    """The detector and its electronics: blur → fixed pattern + temporal noise → 14-bit counts.

    The fixed pattern is drawn once from ``config.fpn_seed``; temporal noise comes from the
    ``rng`` passed to :meth:`expose`, so the same rng state gives the same frame, bit for bit.
    """

    def __init__(self, config: ThermalCameraConfig | None = None) -> None:
        self.config = config = config or ThermalCameraConfig()
        shape = (config.height, config.width)
        self.noise_std_radiance = config.netd_k * radiance_slope(config.netd_reference_c)
        """Temporal noise std in radiance, W·m⁻²·sr⁻¹: NETD at the reference temperature."""
        pattern_rng = np.random.default_rng(config.fpn_seed)
        self.fpn_offset = (
            config.fpn_offset_netd * self.noise_std_radiance * pattern_rng.standard_normal(shape)
        )  # (H, W) W·m⁻²·sr⁻¹
        self.fpn_gain = 1.0 + config.fpn_gain_std * pattern_rng.standard_normal(shape)  # (H, W)

    def choose_gain(self, radiance: np.ndarray) -> str:
        if self.config.gain_mode != "auto":
            return self.config.gain_mode
        high_limit = band_radiance(self.config.high_gain_range_c[1])
        return "low" if float(np.max(radiance)) > high_limit else "high"

    def expose(self, radiance: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, str]:
        """Scene radiance (H, W) W·m⁻²·sr⁻¹ at the aperture → (counts (H, W) uint16, gain)."""
        config = self.config
        radiance = np.asarray(radiance, dtype=np.float64)
        if radiance.shape != (config.height, config.width):
            raise ValueError(
                f"radiance image shape {radiance.shape} does not match the thermal camera's "
                f"{config.height}×{config.width} (rows × columns)"
            )
        if config.blur_sigma_px > 0:
            import cv2

            radiance = cv2.GaussianBlur(
                radiance, (0, 0), config.blur_sigma_px, borderType=cv2.BORDER_REPLICATE
            )
        if config.noise:
            radiance = radiance * self.fpn_gain + self.fpn_offset
            radiance = radiance + self.noise_std_radiance * rng.standard_normal(radiance.shape)
        gain = self.choose_gain(radiance)
        return radiance_to_counts(radiance, gain, config), gain


# ---------------------------------------------------------------------------- display


AGC_LINEAR_SHARE = 0.3
"""Share of the grey levels HEQ spreads linearly over the scene's range (see :func:`agc`)."""


def agc(
    counts: np.ndarray,
    config: ThermalCameraConfig | None = None,
    valid=None,
    gain: str = "high",
) -> np.ndarray:
    """An 8-bit display image (H, W) uint8 of 14-bit ``counts`` (``config.agc`` method).

    ``valid`` (H, W) bool limits the statistics to those pixels (e.g. registered pixels); others
    are shown black. ``gain``: the gain the counts are in, for the max-gain limit
    (``config.agc_min_span_c``), which is set in kelvin.
    """
    config = config or ThermalCameraConfig()
    counts = np.asarray(counts)
    if counts.ndim != 2:
        raise ValueError(f"counts must be a 2-D image (rows × columns), got shape {counts.shape}")
    values = counts.astype(np.int64)
    sample = values.reshape(-1) if valid is None else values[valid]
    display = np.zeros(counts.shape, np.uint8)
    if sample.size == 0:
        return display
    # Grey levels one count may take at most: 255 over the counts of agc_min_span_c kelvin
    # around the scene's median (counts are linear in radiance, not in temperature).
    max_slope = np.inf
    if config.agc_min_span_c > 0:
        median_c = float(counts_to_celsius(np.array([np.median(sample)]), gain, config)[0])
        half = config.agc_min_span_c / 2
        span = celsius_to_counts(np.array([median_c - half, median_c + half]), gain, config)
        max_slope = 255.0 / max(float(span[1]) - float(span[0]), 1.0)
    if config.agc == "heq":
        histogram = np.bincount(np.clip(sample, 0, COUNTS_MAX), minlength=COUNTS_MAX + 1)
        limit = max(1, int(config.agc_clip * sample.size))
        # Clipping keeps a flat wall from taking most grey levels; a floor under the scene's
        # range (a share of the levels spread linearly, FLIR's "linear percent") keeps empty
        # temperature gaps, such as room air to skin, from collapsing to one grey level.
        bins = np.minimum(histogram, limit).astype(np.float64)
        lo, hi = int(sample.min()), int(sample.max())
        bins[lo : hi + 1] += AGC_LINEAR_SHARE * bins.sum() / (hi - lo + 1)
        steps = 255.0 * bins / bins.sum()
        steps[lo] = 0.0  # the coldest count is black
        if np.isfinite(max_slope):
            # Water-filling: levels cut off by the cap go to the counts still under it, as
            # CLAHE redistributes its clipped excess; what cannot be placed stays unused.
            in_range = np.zeros_like(steps, dtype=bool)
            in_range[lo + 1 : hi + 1] = True
            steps = np.minimum(steps, max_slope)
            for _ in range(8):
                excess = 255.0 - steps.sum()
                open_bins = in_range & (steps < max_slope - 1e-12)
                if excess < 1e-6 or not open_bins.any():
                    break
                steps[open_bins] += excess / open_bins.sum()
                steps = np.minimum(steps, max_slope)
        cdf = np.cumsum(steps)
        cdf += (255.0 - cdf[hi]) / 2  # a capped (low-contrast) scene sits about mid-grey
        mapped = np.rint(cdf[np.clip(values, 0, COUNTS_MAX)])
    else:
        low, high = np.quantile(sample, [config.agc_tail, 1.0 - config.agc_tail])
        slope = min(255.0 / max(float(high - low), 1.0), max_slope)
        centre = (float(low) + float(high)) / 2
        mapped = np.rint(127.5 + slope * (values - centre))
    display[...] = np.clip(mapped, 0, 255)
    if valid is not None:
        display[~valid] = 0
    return display


def false_colour(grey: np.ndarray, cmap: str = "inferno") -> np.ndarray:
    """(H, W) uint8 display image → (H, W, 3) uint8 through a matplotlib colour map."""
    from matplotlib import colormaps

    grey = np.asarray(grey)
    if grey.dtype != np.uint8 or grey.ndim != 2:
        raise ValueError(f"false_colour needs a (H, W) uint8 image, got {grey.dtype} {grey.shape}")
    table = (colormaps[cmap](np.arange(256))[:, :3] * 255.0 + 0.5).astype(np.uint8)  # (256, 3)
    return table[grey]
