"""Gait metrics computed from a simulated trajectory (what the robot did, not what was planned).

A :class:`GaitTrace` holds arrays sampled from the simulation; :func:`gait_metrics` reduces it:

* forward speed, m/s and body lengths/s: torso displacement along world +x over the window;
* static stability margin over time: the signed distance from the centre of mass's ground
  projection to the edge of the support polygon (convex hull of the feet actually in contact),
  positive inside, negative outside (two contacts: minus the distance to their segment; one:
  minus the distance to it; none: minus the distance to the nearest foot);
* roll / pitch / tilt and torso height variation;
* cost of transport ``sum_t sum_j |tau_j * omega_j| dt / (m g d)`` (mechanical, positive work
  and absorbed work both count);
* foot slip: mean horizontal speed of feet that stay in contact between two samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

GRAVITY = 9.81


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of (k, 2) points (Andrew's monotone chain), duplicate and
    collinear points dropped."""
    # Plain tuples: for the <= 6 feet of a hexapod this is several times faster than numpy.
    pts = sorted(set(map(tuple, np.asarray(points, dtype=float).reshape(-1, 2).tolist())))
    if len(pts) <= 2:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def cross(o: tuple, a: tuple, b: tuple) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-15:
            lower.pop()
        lower.append(p)
    upper: list[tuple] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-15:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    denom = float(ab @ ab)
    t = 0.0 if denom == 0.0 else float(np.clip((p - a) @ ab / denom, 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def support_polygon_margin(
    com_xy: np.ndarray, contact_xy: np.ndarray, all_feet_xy: np.ndarray | None = None
) -> float:
    """Signed distance, m, from ``com_xy`` (2,) to the support polygon of ``contact_xy`` (k, 2).

    Positive inside the polygon (distance to the nearest edge), negative outside. Fewer than
    three contacts give a degenerate polygon (segment or point): minus the distance to it. With
    no contact, minus the distance to the nearest of ``all_feet_xy`` (or -inf without them).
    """
    p = np.asarray(com_xy, dtype=float).reshape(2)
    contact_xy = np.asarray(contact_xy, dtype=float).reshape(-1, 2)
    if len(contact_xy) == 0:
        if all_feet_xy is None or len(all_feet_xy) == 0:
            return -math.inf
        return -float(np.min(np.linalg.norm(np.asarray(all_feet_xy) - p, axis=1)))
    hull = convex_hull(contact_xy)
    if len(hull) == 1:
        return -float(np.linalg.norm(p - hull[0]))
    if len(hull) == 2:
        return -_point_segment_distance(p, hull[0], hull[1])
    edges_from = hull
    edges_to = np.roll(hull, -1, axis=0)
    d = edges_to - edges_from  # (n, 2) counter-clockwise edges
    # Signed distance to each edge's line: positive on the left (inside for a CCW polygon).
    cross = d[:, 0] * (p[1] - edges_from[:, 1]) - d[:, 1] * (p[0] - edges_from[:, 0])
    signed = cross / np.linalg.norm(d, axis=1)
    if np.all(signed >= 0.0):
        return float(signed.min())
    return -min(_point_segment_distance(p, a, b) for a, b in zip(edges_from, edges_to, strict=True))


def support_margins(com_xy: np.ndarray, feet_xy: np.ndarray, contacts: np.ndarray) -> np.ndarray:
    """(T,) stability margins for (T, 2) CoM, (T, 6, 2) feet and (T, 6) contact flags."""
    com_xy = np.asarray(com_xy, dtype=float)
    feet_xy = np.asarray(feet_xy, dtype=float)
    contacts = np.asarray(contacts, dtype=bool)
    if (
        com_xy.ndim != 2
        or feet_xy.shape[:1] != com_xy.shape[:1]
        or contacts.shape != feet_xy.shape[:2]
    ):
        raise ValueError(
            f"shapes disagree: com {com_xy.shape}, feet {feet_xy.shape}, contacts {contacts.shape}"
        )
    return np.array(
        [
            support_polygon_margin(c, f[k], f)
            for c, f, k in zip(com_xy, feet_xy, contacts, strict=True)
        ]
    )


TRACE_SAMPLE_FIELDS = (
    "time",
    "torso_position",
    "torso_rpy",
    "center_of_mass",
    "foot_positions",
    "foot_contacts",
    "joint_torques",
    "joint_velocities",
)
"""The per-sample arrays of a :class:`GaitTrace`, in order (``time`` first)."""


@dataclass
class GaitTrace:
    """Simulation samples of one walk, all arrays sharing the first axis T (time)."""

    time: np.ndarray
    """(T,) s."""
    torso_position: np.ndarray
    """(T, 3) world, m."""
    torso_rpy: np.ndarray
    """(T, 3) roll, pitch, yaw, rad."""
    center_of_mass: np.ndarray
    """(T, 3) whole-robot CoM, world, m."""
    foot_positions: np.ndarray
    """(T, 6, 3) foot sites, world, m."""
    foot_contacts: np.ndarray
    """(T, 6) bool, from the touch sensors."""
    joint_torques: np.ndarray
    """(T, 18) actuator torques, N·m."""
    joint_velocities: np.ndarray
    """(T, 18) rad/s."""
    mass: float
    """Total robot mass, kg."""

    def __post_init__(self) -> None:
        n = len(self.time)
        for name in TRACE_SAMPLE_FIELDS[1:]:
            value = np.asarray(getattr(self, name))
            if len(value) != n:
                raise ValueError(f"GaitTrace.{name} has {len(value)} samples, time has {n}")
            setattr(self, name, value)
        self.time = np.asarray(self.time, dtype=float)
        if n < 2:
            raise ValueError(f"a gait trace needs at least 2 samples, got {n}")

    def window(self, start_s: float) -> GaitTrace:
        """The samples from ``start_s`` (relative to the first sample) on."""
        keep = self.time >= self.time[0] + start_s - 1e-9
        if keep.sum() < 2:
            raise ValueError(
                f"window start {start_s} s leaves fewer than 2 samples of a "
                f"{self.time[-1] - self.time[0]:.2f} s trace"
            )
        return GaitTrace(
            self.time[keep],
            self.torso_position[keep],
            self.torso_rpy[keep],
            self.center_of_mass[keep],
            self.foot_positions[keep],
            self.foot_contacts[keep],
            self.joint_torques[keep],
            self.joint_velocities[keep],
            self.mass,
        )


@dataclass(frozen=True)
class FallCriteria:
    """When a walk counts as a fall."""

    min_torso_height_m: float = 0.04
    """Torso centre below this (its underside within ~15 mm of the floor) = fallen."""
    max_tilt_deg: float = 50.0
    """Body tilt (angle of the torso's z axis from vertical) above this = fallen."""


def tilt_deg(rpy: np.ndarray) -> np.ndarray:
    """Angle between the torso's z axis and the vertical, deg, from roll/pitch (ZYX Euler)."""
    rpy = np.asarray(rpy, dtype=float)
    cos_tilt = np.cos(rpy[..., 0]) * np.cos(rpy[..., 1])
    return np.degrees(np.arccos(np.clip(cos_tilt, -1.0, 1.0)))


def gait_metrics(
    trace: GaitTrace,
    body_length_m: float = 0.30,
    fall: FallCriteria | None = None,
) -> dict[str, float | bool]:
    """Reduce a trace to the gait's figures (see the module docstring)."""
    fall = fall if fall is not None else FallCriteria()
    duration = float(trace.time[-1] - trace.time[0])
    displacement = trace.torso_position[-1, :2] - trace.torso_position[0, :2]
    forward_speed = float(displacement[0] / duration)
    distance = float(np.linalg.norm(displacement))
    margins = support_margins(
        trace.center_of_mass[:, :2], trace.foot_positions[:, :, :2], trace.foot_contacts
    )
    dt = np.diff(trace.time)
    # Mechanical power per interval (left Riemann sum).
    power = np.sum(np.abs(trace.joint_torques * trace.joint_velocities), axis=1)
    energy = float(np.sum(power[:-1] * dt))
    cost_of_transport = energy / (trace.mass * GRAVITY * distance) if distance > 1e-6 else math.inf
    # Foot slip: horizontal motion of feet in contact at both ends of an interval.
    both = trace.foot_contacts[1:] & trace.foot_contacts[:-1]  # (T-1, 6)
    foot_step = np.linalg.norm(np.diff(trace.foot_positions[:, :, :2], axis=0), axis=2)
    slip_speed = foot_step / dt[:, None]
    mean_slip = float(slip_speed[both].mean()) if both.any() else 0.0
    tilt = tilt_deg(trace.torso_rpy)
    height = trace.torso_position[:, 2]
    fell = bool(np.any(height < fall.min_torso_height_m) or np.any(tilt > fall.max_tilt_deg))
    yaw = np.unwrap(trace.torso_rpy[:, 2])
    return {
        "forward_speed_m_s": forward_speed,
        "body_lengths_per_s": forward_speed / body_length_m,
        "lateral_drift_m": float(displacement[1]),
        "yaw_rate_rad_s": float((yaw[-1] - yaw[0]) / duration),
        "min_stability_margin_m": float(margins.min()),
        "mean_stability_margin_m": float(margins.mean()),
        "fraction_statically_stable": float(np.mean(margins > 0.0)),
        "cost_of_transport": cost_of_transport,
        "max_tilt_deg": float(tilt.max()),
        "max_abs_roll_deg": float(np.degrees(np.abs(trace.torso_rpy[:, 0]).max())),
        "max_abs_pitch_deg": float(np.degrees(np.abs(trace.torso_rpy[:, 1]).max())),
        "height_std_m": float(height.std()),
        "height_range_m": float(height.max() - height.min()),
        "mean_foot_slip_m_s": mean_slip,
        "mean_feet_in_contact": float(trace.foot_contacts.sum(axis=1).mean()),
        "duration_s": duration,
        "fell": fell,
    }


def json_safe(metrics: dict) -> dict:
    """Replace non-finite floats by ``None`` so the JSON stays standard."""
    out = {}
    for key, value in metrics.items():
        if isinstance(value, dict):
            out[key] = json_safe(value)
        elif isinstance(value, float) and not math.isfinite(value):
            out[key] = None
        else:
            out[key] = value
    return out
