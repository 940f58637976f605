"""Reference gaits: a phase-based generator with the classic patterns as presets, and the
pattern-step controller that executes any sequence of support patterns.

Both produce foot targets in the torso frame as offsets from the standing pose's feet; the
same two primitives shape every foot path, so a preset and a learned sequence that command the
same stance/swing timing move the feet identically:

* stance: the foot moves back (relative to the torso) along its stroke vector at constant speed,
* swing: the foot lifts on a half sine of height ``step_height_m`` while it moves forward on a
  smooth ``(1 - cos(pi s)) / 2`` profile, landing at the front end of the stroke.

Phase convention (per leg): ``phi = (t / cycle_time + offset) mod 1``; the leg is in stance for
``phi < duty_factor`` (it touches down at ``phi = 0``) and in swing for the rest. With equal
stride ``S`` and swing time ``T_sw``, a gait of duty factor ``beta`` has stance time
``T_st = beta / (1 - beta) * T_sw`` and ideal speed ``S / T_st``: bipod 2 S/T_sw, tripod S/T_sw,
ripple S/(2 T_sw), wave S/(5 T_sw).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from firebot.sim.model import LEG_NAMES

N_LEGS = len(LEG_NAMES)


@dataclass(frozen=True)
class GaitParams:
    """Stride and timing limits shared by every gait on the robot (presets and learned)."""

    stride_m: float = 0.06
    """Foot stroke per stance phase along the walking direction, m (negative = backwards)."""
    step_height_m: float = 0.03
    """Swing foot clearance at mid-swing, m."""
    swing_time_s: float = 0.3
    """Duration of one swing, s; equal for every gait so that speeds compare at equal swing time."""
    yaw_rate_rad_s: float = 0.0
    """Commanded turning rate, rad/s (counter-clockwise seen from above is positive)."""

    def __post_init__(self) -> None:
        if not math.isfinite(self.stride_m) or abs(self.stride_m) > 0.12:
            raise ValueError(
                f"stride_m must be finite with |stride| <= 0.12 m, got {self.stride_m}"
            )
        if not 0.0 <= self.step_height_m <= 0.08:
            raise ValueError(f"step_height_m must be in [0, 0.08] m, got {self.step_height_m}")
        if not self.swing_time_s > 0.0:
            raise ValueError(f"swing_time_s must be > 0 s, got {self.swing_time_s}")
        if not math.isfinite(self.yaw_rate_rad_s):
            raise ValueError(f"yaw_rate_rad_s must be finite, got {self.yaw_rate_rad_s}")


@dataclass(frozen=True)
class GaitPattern:
    """A periodic gait: duty factor and per-leg phase offsets (fractions of a cycle)."""

    name: str
    duty_factor: float
    """Fraction of the cycle each leg spends in stance."""
    phase_offsets: tuple[float, ...]
    """Per leg in ``LEG_NAMES`` order; legs with equal offsets move together."""

    def __post_init__(self) -> None:
        if not 0.0 < self.duty_factor < 1.0:
            raise ValueError(f"duty_factor must be in (0, 1), got {self.duty_factor}")
        if len(self.phase_offsets) != N_LEGS:
            raise ValueError(
                f"phase_offsets needs {N_LEGS} values (one per leg), got {len(self.phase_offsets)}"
            )

    def cycle_time(self, params: GaitParams) -> float:
        """Cycle time, s, at the shared swing time: ``T_sw / (1 - duty)``."""
        return params.swing_time_s / (1.0 - self.duty_factor)

    def stance_time(self, params: GaitParams) -> float:
        return self.cycle_time(params) * self.duty_factor

    def ideal_speed(self, params: GaitParams) -> float:
        """Planned body speed, m/s: stride over stance time."""
        return abs(params.stride_m) / self.stance_time(params)


def _from_liftoffs(name: str, duty_factor: float, liftoffs: tuple[float, ...]) -> GaitPattern:
    """A pattern from per-leg lift-off times (fractions of the cycle): offset = duty - lift-off."""
    return GaitPattern(
        name, duty_factor, tuple(float(np.mod(duty_factor - t, 1.0)) for t in liftoffs)
    )


# Lift-off times in LEG_NAMES order (L1, L2, L3, R1, R2, R3), fractions of the cycle.
PRESETS: dict[str, GaitPattern] = {
    # Two alternating tripods {L1, R2, L3} and {R1, L2, R3}.
    "tripod": _from_liftoffs("tripod", 1 / 2, (0.0, 1 / 2, 0.0, 1 / 2, 0.0, 1 / 2)),
    # Two legs on the ground at a time (the paper's "bipod"): three diagonal pairs whose support
    # line passes under the body centre, {L1, R3}, {L2, R2}, {L3, R1}, each in stance a third.
    "bipod": _from_liftoffs("bipod", 1 / 3, (0.0, 1 / 3, 2 / 3, 2 / 3, 1 / 3, 0.0)),
    # Ripple (four legs down): a back-to-front wave on each side, the sides half a cycle apart.
    "ripple": _from_liftoffs("ripple", 2 / 3, (2 / 3, 1 / 3, 0.0, 1 / 6, 5 / 6, 1 / 2)),
    # Wave: one leg swings at a time, R3 R2 R1 L3 L2 L1 (back to front on each side).
    "wave": _from_liftoffs("wave", 5 / 6, (5 / 6, 4 / 6, 3 / 6, 2 / 6, 1 / 6, 0.0)),
}
"""The classic hexapod gaits, by name."""


def preset(name: str) -> GaitPattern:
    """The preset gait ``name``; a clear error listing the known names otherwise."""
    if name not in PRESETS:
        raise ValueError(f"unknown gait {name!r}; known gaits: {', '.join(PRESETS)}")
    return PRESETS[name]


def swing_profile(s: np.ndarray) -> np.ndarray:
    """Forward progress of a swing foot, 0 → 1, smooth at lift-off and touch-down."""
    return 0.5 * (1.0 - np.cos(np.pi * np.clip(s, 0.0, 1.0)))


def swing_lift(s: np.ndarray, step_height: float) -> np.ndarray:
    """Foot clearance during swing: a half sine, zero at both ends."""
    return step_height * np.sin(np.pi * np.clip(s, 0.0, 1.0))


def stroke_vectors(neutral_feet: np.ndarray, params: GaitParams, stance_time: float) -> np.ndarray:
    """(6, 2) torso-frame displacement of the body over one stance, per foot, m.

    Translation by the stride along +x plus a rigid yaw ``yaw_rate * stance_time`` about the
    torso centre (small-angle: ``psi * (-y, x)``). A stance foot moves by minus this vector.
    """
    neutral_xy = np.asarray(neutral_feet, dtype=float)[:, :2]
    yaw = params.yaw_rate_rad_s * stance_time
    strokes = np.zeros_like(neutral_xy)
    strokes[:, 0] = params.stride_m
    strokes += yaw * np.stack([-neutral_xy[:, 1], neutral_xy[:, 0]], axis=1)
    return strokes


def leg_phases(t: float | np.ndarray, pattern: GaitPattern, params: GaitParams) -> np.ndarray:
    """Per-leg phase in [0, 1) at time(s) ``t``: shape (6,) or (T, 6)."""
    t = np.asarray(t, dtype=float)
    cycle = pattern.cycle_time(params)
    return np.mod(t[..., None] / cycle + np.asarray(pattern.phase_offsets), 1.0)


def stance_mask(phases: np.ndarray, duty_factor: float) -> np.ndarray:
    """True where a leg is in stance (phase below the duty factor)."""
    return np.asarray(phases) < duty_factor


def phase_foot_offsets(
    phases: np.ndarray, pattern: GaitPattern, params: GaitParams, strokes: np.ndarray
) -> np.ndarray:
    """(6, 3) foot offsets from the neutral feet at per-leg ``phases`` (6,), torso frame, m."""
    phases = np.asarray(phases, dtype=float)
    beta = pattern.duty_factor
    in_stance = phases < beta
    stance_progress = np.where(in_stance, phases / beta, 0.0)
    swing_progress = np.where(in_stance, 0.0, (phases - beta) / (1.0 - beta))
    # Stance: +stroke/2 (front) → -stroke/2 (rear); swing: back to the front.
    along = np.where(in_stance, 0.5 - stance_progress, -0.5 + swing_profile(swing_progress))
    offsets = np.zeros((N_LEGS, 3))
    offsets[:, :2] = along[:, None] * strokes
    offsets[:, 2] = np.where(in_stance, 0.0, swing_lift(swing_progress, params.step_height_m))
    return offsets


class PhaseGaitGenerator:
    """Foot targets of a periodic preset gait over time (pure: no simulation)."""

    def __init__(self, pattern: GaitPattern, params: GaitParams, neutral_feet: np.ndarray):
        self.pattern = pattern
        self.params = params
        self.neutral_feet = np.asarray(neutral_feet, dtype=float)
        if self.neutral_feet.shape != (N_LEGS, 3):
            raise ValueError(f"neutral_feet must have shape (6, 3), got {self.neutral_feet.shape}")
        self.strokes = stroke_vectors(self.neutral_feet, params, pattern.stance_time(params))

    def foot_targets(self, t: float) -> np.ndarray:
        """(6, 3) torso-frame foot targets at time ``t`` s."""
        phases = leg_phases(t, self.pattern, self.params)
        return self.neutral_feet + phase_foot_offsets(
            phases, self.pattern, self.params, self.strokes
        )

    def stance(self, t: float) -> np.ndarray:
        """(6,) planned stance legs at time ``t``."""
        return stance_mask(leg_phases(t, self.pattern, self.params), self.pattern.duty_factor)


def pattern_to_mask(pattern: int) -> np.ndarray:
    """Support pattern index (bit i = leg i in stance, legs in ``LEG_NAMES`` order) → (6,) bool."""
    if not 0 <= int(pattern) < 2**N_LEGS:
        raise ValueError(f"support pattern must be in [0, {2**N_LEGS - 1}], got {pattern}")
    return (int(pattern) >> np.arange(N_LEGS)) & 1 == 1


def mask_to_pattern(mask: np.ndarray) -> int:
    """(6,) bool stance mask → support pattern index (bit i = leg i in stance)."""
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != (N_LEGS,):
        raise ValueError(f"stance mask must have shape ({N_LEGS},), got {mask.shape}")
    return int(np.sum(mask.astype(int) << np.arange(N_LEGS)))


def pattern_label(pattern: int) -> str:
    """Readable name of a support pattern: the stance legs, e.g. ``'L1+R2+L3'`` (``'-'``: none)."""
    legs = [LEG_NAMES[i] for i in np.flatnonzero(pattern_to_mask(pattern))]
    return "+".join(legs) if legs else "-"


class PatternStepController:
    """Executes an arbitrary sequence of support patterns, one per fixed-length pattern step.

    Each leg keeps a stroke coordinate ``u`` in ``[-S/2, +S/2]`` (its foot's place along its
    stroke vector, +S/2 = front). During a step of length ``swing_time_s``:

    * legs in swing lift and move to the front (``u → +S/2``), landing at the step's end;
    * legs in stance all move back by the same body advance ``d = min(S, min_stance(u + S/2))``:
      as far as the most retracted stance foot still can, so no foot overruns its workspace and
      stance feet never push against each other. A stance leg at the rear stalls the body, which
      the learner sees as lost progress.

    With alternating tripods this gives exactly the tripod preset's foot paths (stance S in
    T_sw, swing S in T_sw); a leg kept in stance two steps shares the stroke over both.
    """

    def __init__(self, params: GaitParams, neutral_feet: np.ndarray):
        self.params = params
        self.neutral_feet = np.asarray(neutral_feet, dtype=float)
        if self.neutral_feet.shape != (N_LEGS, 3):
            raise ValueError(f"neutral_feet must have shape (6, 3), got {self.neutral_feet.shape}")
        # Unit stroke vectors per leg (straight walking: all along +x times the stride's sign).
        self.strokes = stroke_vectors(self.neutral_feet, params, stance_time=params.swing_time_s)
        self.reset()

    def reset(self, stroke_positions: np.ndarray | None = None) -> None:
        """Start with all feet at ``stroke_positions`` (fractions of S, default 0 = neutral)."""
        u = np.zeros(N_LEGS) if stroke_positions is None else np.asarray(stroke_positions, float)
        self.u = u.copy()  # (6,) in units of the stride, in [-1/2, 1/2]
        self._u_start = self.u.copy()
        self._u_end = self.u.copy()
        self._stance = np.ones(N_LEGS, dtype=bool)
        self._step_height = self.params.step_height_m
        self.advance = 0.0

    def begin_step(self, stance: np.ndarray, step_height_m: float | None = None) -> float:
        """Plan the next step with ``stance`` (6,) bool (and, optionally, a swing clearance other
        than the gait's); returns the planned body advance in units of the stride (0…1)."""
        self._step_height = self.params.step_height_m if step_height_m is None else step_height_m
        stance = np.asarray(stance, dtype=bool)
        if stance.shape != (N_LEGS,):
            raise ValueError(f"stance mask must have shape ({N_LEGS},), got {stance.shape}")
        self._u_start = self.u.copy()
        remaining = self.u[stance] + 0.5
        advance = float(min(1.0, remaining.min())) if stance.any() else 0.0
        advance = max(advance, 0.0)
        self._u_end = np.where(stance, self.u - advance, 0.5)
        self._stance = stance.copy()
        self.advance = advance
        return advance

    def foot_targets(self, step_fraction: float) -> np.ndarray:
        """(6, 3) torso-frame foot targets at ``step_fraction`` in [0, 1] of the current step."""
        s = float(np.clip(step_fraction, 0.0, 1.0))
        along = np.where(
            self._stance,
            self._u_start + (self._u_end - self._u_start) * s,
            self._u_start + (self._u_end - self._u_start) * swing_profile(np.array(s)),
        )
        offsets = np.zeros((N_LEGS, 3))
        offsets[:, :2] = along[:, None] * self.strokes
        offsets[:, 2] = np.where(self._stance, 0.0, swing_lift(np.array(s), self._step_height))
        return self.neutral_feet + offsets

    def end_step(self) -> None:
        self.u = self._u_end.copy()


def gait_diagram_rows(stance_history: np.ndarray) -> list[str]:
    """Text gait diagram: one row per leg, ``#`` stance, ``.`` swing (for logs and tests)."""
    stance_history = np.asarray(stance_history, dtype=bool)  # (T, 6)
    return [
        f"{leg} " + "".join("#" if s else "." for s in stance_history[:, i])
        for i, leg in enumerate(LEG_NAMES)
    ]
