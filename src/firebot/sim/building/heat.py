"""Fire flicker and the heating of surfaces near fires: pure functions of (layout, sim time).

Flicker: fire i's flame temperature is
Tᵢ(t) = T_base,i · (1 + f · (sin(2π·1.3·t + φ₁) + sin(2π·3.7·t + φ₂) + sin(2π·9.1·t + φ₃)) / 3),
f = ``FireConfig.flicker_fraction`` (0.06), phases φ drawn from the seed. Its light's brightness and
its flames' glow scale with the same factor.

Surface heating (walls, floor, furniture): see :class:`~firebot.sim.building.config.FireConfig`:
T(p, t) = T_amb + Σᵢ 0.35 · (Tᵢ(t) − T_amb) · exp(−dᵢ(p) / 0.6 m) · vᵢ(p), capped at maxᵢ Tᵢ(t),
vᵢ(p) = 1 where fire i's flames see p, ``FireConfig.through_wall_fraction`` where a wall of the
plan stands between them: the flames heat what their radiation reaches.
"""

from __future__ import annotations

import math

import numpy as np

from firebot.sim.building.config import FireConfig
from firebot.sim.building.layout import Layout

DEFAULT_FIRE = FireConfig()


def flicker_factor(layout: Layout, index: int, t: float, config: FireConfig = DEFAULT_FIRE) -> float:
    """Fire ``index``'s brightness/temperature factor at sim time ``t`` s, around 1 (± f)."""
    fire = layout.fires[index]
    waves = sum(
        math.sin(2 * math.pi * freq * t + phase)
        for freq, phase in zip(config.flicker_frequencies_hz, fire.flicker_phases, strict=True)
    )
    return 1.0 + config.flicker_fraction * waves / len(fire.flicker_phases)


def fire_temperature_c(layout: Layout, index: int, t: float, config: FireConfig = DEFAULT_FIRE) -> float:
    """Flame temperature of fire ``index`` at sim time ``t``, °C."""
    return layout.fires[index].base_temperature_c * flicker_factor(layout, index, t, config)


def surface_temperature_c(points_world, building, t: float, config: FireConfig | None = None) -> np.ndarray:
    """Temperature (N,) °C of heated surfaces (walls, floor, furniture) at world points (N, 3).

    ``building`` is a ``Building`` or its ``Layout``. Vectorised over points and fires.
    """
    layout: Layout = getattr(building, "layout", building)
    if config is None:
        building_config = getattr(building, "config", None)
        config = building_config.fires if building_config is not None else FireConfig()
    points = np.asarray(points_world, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points_world must have shape (N, 3), got {points.shape}")
    ambient = layout.ambient_c
    if not layout.fires:
        return np.full(len(points), ambient)
    centres = np.array([f.center for f in layout.fires])  # (F, 3)
    flames = np.array([fire_temperature_c(layout, i, t, config) for i in range(len(layout.fires))])
    distance = np.linalg.norm(points[:, None, :] - centres[None, :, :], axis=2)  # (N, F)
    rise = config.heat_fraction * (flames - ambient)[None, :] * np.exp(-distance / config.decay_length_m)
    walls = getattr(layout, "walls", ())
    if config.through_wall_fraction < 1.0 and walls:
        # only points a fire warms measurably need the wall test (most of a frame is far away)
        warmed = np.flatnonzero(rise.max(axis=1) > 0.01)
        near = rise[warmed]
        near[behind_a_wall(centres[:, :2], points[warmed, :2], walls)] *= config.through_wall_fraction
        rise[warmed] = near
    return np.minimum(ambient + rise.sum(axis=1), flames.max())


def behind_a_wall(sources_xy, points_xy, walls) -> np.ndarray:
    """(N, S) bool: whether a wall piece stands between source s and point n, in plan.

    A wall counts when the segment from the source to the point crosses its centre line, so a
    point on the wall's face towards the source is in view and one on its far face is not.
    ``walls`` are the plan's axis-aligned wall :class:`Box` pieces (doorways are gaps between
    them)."""
    sources = np.asarray(sources_xy, np.float64).reshape(-1, 2)
    points = np.asarray(points_xy, np.float64).reshape(-1, 2)
    behind = np.zeros((len(points), len(sources)), bool)
    for wall in walls:
        # the wall's long axis: along x (0) or along y (1); its centre line at ``line`` across
        along = 0 if wall.half[0] >= wall.half[1] else 1
        across = 1 - along
        line = wall.center[across]
        lo, hi = wall.center[along] - wall.half[along], wall.center[along] + wall.half[along]
        offset = points[:, across] - line
        for s, source in enumerate(sources):
            a = source[across] - line
            crossing = np.flatnonzero(offset * a < 0)
            if not len(crossing):
                continue
            b = offset[crossing]
            at = source[along] + a / (a - b) * (points[crossing, along] - source[along])
            behind[crossing[(at >= lo) & (at <= hi)], s] = True
    return behind
