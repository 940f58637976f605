"""Gait metrics: support-polygon margin, convex hull, and the trace reductions (synthetic input)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firebot.locomotion.gaits.metrics import (
    GRAVITY,
    GaitTrace,
    convex_hull,
    gait_metrics,
    json_safe,
    support_margins,
    support_polygon_margin,
    tilt_deg,
)

SQUARE = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])


@pytest.mark.parametrize(
    ("com", "expected"),
    [
        ((0.0, 0.0), 1.0),
        ((0.5, 0.0), 0.5),
        ((0.0, -0.9), 0.1),
        ((2.0, 0.0), -1.0),
        ((2.0, 2.0), -math.sqrt(2.0)),
    ],
)
def test_margin_square_known_answers(com, expected):
    """Margin of a point inside/outside a 2 m square is its signed distance to the nearest edge."""
    assert support_polygon_margin(np.array(com), SQUARE) == pytest.approx(expected)


def test_margin_ignores_interior_contacts_and_order():
    """Interior contact points and the order of the feet do not change the margin."""
    feet = np.vstack([SQUARE, [[0.2, 0.1]], [[0.0, 1.0]]])
    rng = np.random.default_rng(0)
    shuffled = feet[rng.permutation(len(feet))]
    assert support_polygon_margin(np.array([0.3, 0.0]), shuffled) == pytest.approx(0.7)


def test_margin_degenerate_polygons_are_non_positive():
    """Two contacts: minus the distance to their segment; one: to the point; none: nearest foot."""
    segment = np.array([[-1.0, 0.0], [1.0, 0.0]])
    assert support_polygon_margin(np.array([0.0, 0.0]), segment) == pytest.approx(0.0)
    assert support_polygon_margin(np.array([0.0, 0.3]), segment) == pytest.approx(-0.3)
    assert support_polygon_margin(np.array([3.0, 4.0]), np.zeros((1, 2))) == pytest.approx(-5.0)
    none = np.zeros((0, 2))
    assert support_polygon_margin(np.zeros(2), none, all_feet_xy=SQUARE) == pytest.approx(
        -math.sqrt(2.0)
    )
    assert support_polygon_margin(np.zeros(2), none) == -math.inf


def test_convex_hull_drops_collinear_and_interior_points():
    """The hull of a square with edge midpoints and a centre point is the four corners, CCW."""
    pts = np.vstack([SQUARE, [[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]]])
    hull = convex_hull(pts)
    assert len(hull) == 4
    area = 0.5 * np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1])
    assert area == pytest.approx(4.0)  # positive: counter-clockwise


def test_support_margins_shape_error():
    """Mismatched CoM / feet / contact arrays are rejected with the shapes named."""
    with pytest.raises(ValueError, match="shapes disagree"):
        support_margins(np.zeros((5, 2)), np.zeros((4, 6, 2)), np.zeros((4, 6), bool))


def _synthetic_trace(n: int = 101, speed: float = 0.2, torque: float = 0.5, omega: float = 2.0):
    t = np.linspace(0.0, 1.0, n)
    torso = np.stack([speed * t, np.zeros(n), np.full(n, 0.1)], axis=1)
    feet = np.tile(
        np.array([[0.2, 0.2], [0.0, 0.25], [-0.2, 0.2], [0.2, -0.2], [0.0, -0.25], [-0.2, -0.2]]),
        (n, 1, 1),
    )
    feet = np.concatenate([feet, np.zeros((n, 6, 1))], axis=2)
    feet[:, 0, 0] += 0.01 * t  # one stance foot slides at 1 cm/s
    return GaitTrace(
        time=t,
        torso_position=torso,
        torso_rpy=np.zeros((n, 3)),
        center_of_mass=torso.copy(),
        foot_positions=feet,
        foot_contacts=np.ones((n, 6), bool),
        joint_torques=np.full((n, 18), torque),
        joint_velocities=np.full((n, 18), omega),
        mass=2.0,
    )


def test_gait_metrics_known_answers():
    """Speed, cost of transport, slip and margin of a synthetic constant-speed walk."""
    m = gait_metrics(_synthetic_trace())
    assert m["forward_speed_m_s"] == pytest.approx(0.2)
    assert m["body_lengths_per_s"] == pytest.approx(0.2 / 0.30)
    # 18 joints * |0.5 N m * 2 rad/s| = 18 W over 1 s, 0.2 m travelled by 2 kg.
    assert m["cost_of_transport"] == pytest.approx(18.0 / (2.0 * GRAVITY * 0.2))
    assert m["mean_foot_slip_m_s"] == pytest.approx(0.01 / 6, rel=1e-6)
    # At the end the CoM (x = 0.2) is 5 mm behind the front edge (0.21, 0.2)-(0.2, -0.2).
    assert m["min_stability_margin_m"] == pytest.approx(0.005, abs=1e-4)
    assert m["mean_stability_margin_m"] > m["min_stability_margin_m"]
    assert m["fell"] is False and m["max_tilt_deg"] == pytest.approx(0.0)


def test_gait_metrics_flags_a_fall():
    """A torso that drops to the floor counts as a fall."""
    trace = _synthetic_trace()
    trace.torso_position[-5:, 2] = 0.02
    assert gait_metrics(trace)["fell"] is True


def test_tilt_from_roll_and_pitch():
    """Tilt is the angle of the body z axis from vertical: 30 deg roll alone → 30 deg."""
    assert tilt_deg(np.array([math.radians(30), 0.0, 1.0])) == pytest.approx(30.0)
    assert tilt_deg(np.array([0.0, math.radians(-20), 0.0])) == pytest.approx(20.0)


def test_trace_validation_and_json_safe():
    """Traces with inconsistent lengths fail; non-finite numbers become null for JSON."""
    trace = _synthetic_trace()
    with pytest.raises(ValueError, match="samples"):
        GaitTrace(
            trace.time,
            trace.torso_position[:-1],
            trace.torso_rpy,
            trace.center_of_mass,
            trace.foot_positions,
            trace.foot_contacts,
            trace.joint_torques,
            trace.joint_velocities,
            2.0,
        )
    with pytest.raises(ValueError, match="fewer than 2 samples"):
        trace.window(5.0)
    assert json_safe({"a": math.inf, "b": {"c": math.nan}, "d": 1.0}) == {
        "a": None,
        "b": {"c": None},
        "d": 1.0,
    }
