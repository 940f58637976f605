"""A burning building floor generated from a seed (issue 12, part 1).

* :mod:`.config` — ``BuildingConfig`` and one dataclass per component, defaults with sources.
* :mod:`.layout` — the seeded ground truth (pure Python/numpy): ``generate_layout``.
* :mod:`.occupancy` — ``occupancy_grid``, ``rooms_reachable`` (for planning too).
* :mod:`.heat` — fire flicker, ``surface_temperature_c``.
* :mod:`.figures` — Gymnasium's humanoid scaled, posed and frozen.
* :mod:`.spec` — ``build_building`` → ``Building`` (MjSpec → MjModel); each geom's
  ``firebot.sim.thermal.ThermalSurface``.
* :mod:`.plan` — ``draw_floor_plan``.
"""

from firebot.sim.building.config import (
    SMOKE_LEVELS,
    BuildingConfig,
    ClutterConfig,
    DecoyConfig,
    FireConfig,
    FloorConfig,
    SurvivorConfig,
)
from firebot.sim.building.heat import fire_temperature_c, flicker_factor, surface_temperature_c
from firebot.sim.building.layout import Layout, generate_layout
from firebot.sim.building.occupancy import OccupancyGrid, occupancy_grid, rooms_reachable
from firebot.sim.building.plan import draw_floor_plan
from firebot.sim.building.spec import Building, build_building
from firebot.sim.thermal import ThermalSurface

__all__ = [
    "SMOKE_LEVELS", "Building", "BuildingConfig", "ClutterConfig", "DecoyConfig", "FireConfig",
    "FloorConfig", "Layout", "OccupancyGrid", "SurvivorConfig", "ThermalSurface", "build_building",
    "draw_floor_plan", "fire_temperature_c", "flicker_factor", "generate_layout", "occupancy_grid",
    "rooms_reachable", "surface_temperature_c",
]  # fmt: skip
