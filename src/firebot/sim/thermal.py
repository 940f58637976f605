"""Thermal radiometry and the LWIR sensor model (a FLIR Lepton 3.5-like microbolometer).

The scene contract: a geom's thermal behaviour is a :class:`ThermalSurface`.
"""

from __future__ import annotations

from dataclasses import dataclass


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
