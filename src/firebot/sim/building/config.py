"""Config dataclasses of the burning building: one per component, defaults with their sources.

Issue 12 fixes the ranges marked "issue"; the rest are typical values named in each docstring.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from firebot.seeding import check_seed
from firebot.sim.smoke import SMOKE_LEVELS, check_smoke_level  # noqa: F401 (re-exported)

"""Smoke levels the cameras engineer's attenuation model knows."""


@dataclass(frozen=True)
class FloorConfig:
    """Footprint, rooms, corridor, walls and doorways."""

    length_range_m: tuple[float, float] = (8.0, 14.0)
    """Building length along x, m (issue 12)."""
    width_range_m: tuple[float, float] = (6.0, 10.0)
    """Building width along y, m (issue 12)."""
    room_count_range: tuple[int, int] = (4, 8)
    """Rooms on the floor, not counting the corridor (issue 12)."""
    min_room_length_m: float = 1.9
    """Shortest room side along the corridor, m (a bed fits; 8 m / 4 rooms a side = 2 m)."""
    corridor_width_range_m: tuple[float, float] = (1.2, 1.6)
    """m; 1.2 m is a common minimum for escape corridors (e.g. UK Approved Document B/M)."""
    doorway_width_range_m: tuple[float, float] = (0.8, 1.0)
    """Clear doorway width, m (issue 12)."""
    extra_door_probability: float = 0.3
    """Chance that two neighbouring rooms also share a doorway (connecting rooms)."""
    wall_thickness_m: float = 0.12
    """Interior wall, m: a 100 mm stud or block wall plus plaster."""
    wall_height_m: float = 2.5
    """Floor-to-ceiling height, m (residential 2.4–2.7 m)."""
    door_height_m: float = 2.0
    """Doorway head height, m (standard door leaf 1.98–2.04 m); a lintel fills the rest."""


@dataclass(frozen=True)
class ClutterConfig:
    """Furniture and debris."""

    furniture_per_room_range: tuple[int, int] = (1, 3)
    """Tables, beds, sofas and shelves in each room."""
    low_debris_count_range: tuple[int, int] = (6, 12)
    """Flat debris on the floor (plaster, boards) the robot steps over."""
    low_debris_height_range_m: tuple[float, float] = (0.01, 0.03)
    """m; ≤ 3 cm (issue 12) is under the hexapod's 3 cm swing-leg clearance."""
    tall_debris_count_range: tuple[int, int] = (2, 5)
    """Fallen pieces (beams, boxes, a chair) the robot must walk around."""
    tall_debris_height_range_m: tuple[float, float] = (0.15, 0.45)
    """m; above the 0.1 m torso, so the robot cannot climb them."""
    doorway_clearance_m: float = 1.0
    """Nothing tall stands within this distance in front of a doorway, m."""
    passage_gap_m: float = 0.5
    """Smallest gap kept between tall things, m (the robot's 0.2 m radius twice, plus margin)."""


@dataclass(frozen=True)
class FireConfig:
    """Fires, their flicker and the heating of nearby surfaces.

    Surface temperature (walls, floor, furniture) is
    T(p, t) = T_amb + Σᵢ heat_fraction · (Tᵢ(t) − T_amb) · exp(−dᵢ(p) / decay_length_m) · vᵢ(p),
    dᵢ = distance from p to the centre of fire i's flames, capped at the hottest fire's Tᵢ(t);
    vᵢ(p) is 1 where the flames see p and ``through_wall_fraction`` behind a wall of the plan.
    With the defaults a wall 1 m from a 600 °C fire reads about 56 °C and 2 m away about 26 °C
    (compartment-fire wall readings fall from hundreds of °C at the flames to near ambient a
    few metres away; an exponential is the simplest smooth fall-off with one length scale).
    """

    count_range: tuple[int, int] = (1, 3)
    """issue 12."""
    temperature_range_c: tuple[float, float] = (400.0, 900.0)
    """Flame temperature, °C (issue 12; 400 °C smouldering to 900 °C flashover-level flames)."""
    flicker_fraction: float = 0.06
    """Flame temperature varies by ± this fraction of its base around the base."""
    flicker_frequencies_hz: tuple[float, float, float] = (1.3, 3.7, 9.1)
    """Sum of three sines; buoyant pool flames puff at ~1–3 Hz for 0.3–1 m fires (Zukoski)."""
    heat_fraction: float = 0.35
    """Fraction of (flame − ambient) reached by a surface at the flames, 0..1."""
    decay_length_m: float = 0.6
    """λ of the exponential fall-off of surface heating with distance, m."""
    through_wall_fraction: float = 0.0
    """Share of a fire's heating that reaches a surface behind a wall of the plan, 0..1. The
    heating is the flames' radiation, which a wall stops; 0 until a fire has burned long enough
    to conduct through one (the missions last minutes). 1 is the wall-blind model."""
    light_range_m: float = 4.0
    """Distance at which the fire's light falls to a third of its intensity, m."""


@dataclass(frozen=True)
class SurvivorConfig:
    """Survivors: Gymnasium's humanoid, scaled and posed, with a face on the head."""

    count_range: tuple[int, int] = (1, 5)
    """issue 12."""
    height_m: float = 1.7
    """Standing height of an adult, m (issue 12)."""
    skin_temperature_c: float = 34.0
    """Bare skin (head, hands), °C."""
    clothing_temperature_c: float = 30.0
    """Clothed torso and limbs, °C (cloth over 34 °C skin reads a few degrees cooler)."""
    face_texture_range_c: tuple[float, float] = (24.0, 37.0)
    """°C at grey 0 and 1 of a face's thermal texture (faces_rgbt background ≈ room air)."""
    hidden_probability: float = 0.5
    """Chance that a lying survivor is placed beside furniture (partly hidden)."""
    max_radiant_flux_kw_m2: float = 2.5
    """Survivors lie only where a fire's radiant heat flux is below this, kW/m²: the tenability
    limit for radiant heat of ISO 13571 (above it skin burns within minutes; nobody is found alive
    there). Flames are treated as a black sphere of the fire's radius at its hottest flicker, so a
    0.4 m, 900 °C fire keeps survivors 2.7 m from its centre and a 0.25 m, 400 °C one 0.5 m."""


@dataclass(frozen=True)
class DecoyConfig:
    """Things that look like a person in one band but not the other."""

    kind_count_range: tuple[int, int] = (3, 5)
    """Distinct decoy kinds on a floor (issue 12: at least 3)."""
    pet_temperature_c: float = 38.5
    """Dog/cat body temperature, °C (38–39 °C)."""
    radiator_temperature_range_c: tuple[float, float] = (50.0, 70.0)
    """Hot-water radiator surface, °C (issue 12)."""
    appliance_temperature_range_c: tuple[float, float] = (150.0, 300.0)
    """Stove hob plate, °C (issue 12)."""


@dataclass(frozen=True)
class BuildingConfig:
    """One seeded burning floor. Same seed and config → the same building, bit for bit."""

    seed: int = 0
    """Seeds the whole layout (rooms, clutter, fires, survivors, decoys, faces)."""
    smoke: str = "none"
    """``none`` | ``light`` | ``dense``; stored here, applied by the cameras (firebot.sim.cameras)."""
    ambient_c: float = 22.0
    """Room air and unheated surfaces, °C."""
    robot_radius_m: float = 0.2
    """Half the diagonal of the hexapod's footprint with legs out (0.30 × 0.16 m torso + legs)."""
    floor: FloorConfig = field(default_factory=FloorConfig)
    clutter: ClutterConfig = field(default_factory=ClutterConfig)
    fires: FireConfig = field(default_factory=FireConfig)
    survivors: SurvivorConfig = field(default_factory=SurvivorConfig)
    decoys: DecoyConfig = field(default_factory=DecoyConfig)

    def __post_init__(self) -> None:
        check_seed(self.seed)
        check_smoke_level(self.smoke)
