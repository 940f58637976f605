"""Faults that strand the hexapod: a dead leg, an obstacle, a slippery patch, a pit.

Terrain is added through the model's MJCF hook (:func:`firebot.sim.model.model_xml`); a dead leg
is injected into a running simulation by zeroing that leg's servo gains in the ``MjModel`` (the
joints go limp, keeping only their passive damping).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from firebot.sim.model import ACTUATOR_NAMES, LEG_NAMES, load_model_from_string, model_xml
from firebot.sim.physics import HexapodPhysics

FAULT_KINDS = ("dead-leg", "obstacle", "slippery", "pit")


@dataclass(frozen=True)
class Fault:
    """A parsed ``--fault`` value."""

    kind: str
    leg: str | None = None
    """For ``dead-leg``: the leg whose three motors die."""
    start_x_m: float = 0.55
    """Terrain faults: where along +x the obstacle / patch / pit begins, m."""

    @property
    def is_terrain(self) -> bool:
        return self.kind != "dead-leg"


def parse_fault(text: str) -> Fault:
    """``dead-leg:R2`` | ``obstacle`` | ``slippery`` | ``pit`` → :class:`Fault`."""
    kind, _, arg = str(text).partition(":")
    if kind not in FAULT_KINDS:
        raise ValueError(
            f"unknown fault {text!r}; use one of dead-leg:LEG (LEG in {', '.join(LEG_NAMES)}), "
            "obstacle, slippery, pit"
        )
    if kind == "dead-leg":
        if arg not in LEG_NAMES:
            raise ValueError(
                f"dead-leg fault needs a leg, one of {', '.join(LEG_NAMES)}: got {text!r}"
            )
        return Fault(kind, leg=arg)
    if arg:
        raise ValueError(f"fault {kind!r} takes no argument, got {text!r}")
    return Fault(kind)


# Terrain geometry (m). The obstacle is higher than the swing clearance (3 cm + foot radius),
# the patch is an icy ramp, the pit is deeper than the clearance so the feet must climb its far edge.
OBSTACLE_HEIGHT = 0.045
SLIPPERY_FRICTION = 0.08
SLIPPERY_SLOPE_DEG = 10.0
PIT_DEPTH = 0.05
PIT_LENGTH = 0.35
HFIELD_SIZE = (4.0, 1.5)  # half-extents x, y of the height field, m
HFIELD_ROWS, HFIELD_COLS = 40, 400  # rows along y, columns along x (1 cm cells)


def terrain_xml(fault: Fault) -> tuple[str, str]:
    """(extra worldbody, extra assets) MJCF for a terrain fault."""
    x0 = fault.start_x_m
    if fault.kind == "obstacle":
        return (
            f'<geom name="obstacle" type="box" pos="{x0 + 0.02:g} 0 {OBSTACLE_HEIGHT / 2:g}" '
            f'size="0.02 0.6 {OBSTACLE_HEIGHT / 2:g}" rgba="0.6 0.3 0.2 1"/>',
            "",
        )
    if fault.kind == "slippery":
        # On flat ground even ice strands nobody (no drag to overcome), so the low-friction
        # patch is a gentle ramp: tan(slope) > friction, stance feet slide back.
        # priority=1: this geom's friction wins over the foot's (MuJoCo otherwise takes the max).
        theta = np.radians(SLIPPERY_SLOPE_DEG)
        half_len, half_thick = 1.0, 0.01
        cx = x0 + half_len * np.cos(theta) + half_thick * np.sin(theta)
        cz = half_len * np.sin(theta) - half_thick * np.cos(theta)
        return (
            f'<geom name="slippery_patch" type="box" pos="{cx:.4f} 0 {cz:.4f}" '
            f'size="{half_len:g} 1.5 {half_thick:g}" euler="0 {-SLIPPERY_SLOPE_DEG:g} 0" '
            f'friction="{SLIPPERY_FRICTION:g} 0.005 0.0001" priority="1" rgba="0.6 0.8 1 1"/>',
            "",
        )
    if fault.kind == "pit":
        sx, sy = HFIELD_SIZE
        return (
            f'<geom name="pit_terrain" type="hfield" hfield="pit" pos="{sx - 1.0:g} 0 0" '
            'rgba="0.5 0.45 0.4 1"/>',
            f'<hfield name="pit" nrow="{HFIELD_ROWS}" ncol="{HFIELD_COLS}" '
            f'size="{sx:g} {sy:g} {PIT_DEPTH:g} 0.01"/>',
        )
    return "", ""


def pit_heights(fault: Fault) -> np.ndarray:
    """(rows, cols) normalised heights: a raised plateau (height PIT_DEPTH) with a pit at floor
    level from ``start_x_m`` for ``PIT_LENGTH``."""
    sx, _ = HFIELD_SIZE
    x = np.linspace(-sx, sx, HFIELD_COLS) + (sx - 1.0)  # world x of each column
    heights = np.ones((HFIELD_ROWS, HFIELD_COLS))
    in_pit = (x >= fault.start_x_m) & (x < fault.start_x_m + PIT_LENGTH)
    heights[:, in_pit] = 0.0
    return heights


def start_height(fault: Fault | None) -> float:
    """How far above the flat floor the robot starts (the pit's plateau), m."""
    return PIT_DEPTH if fault is not None and fault.kind == "pit" else 0.0


def build_physics(fault: Fault | None) -> HexapodPhysics:
    """A simulation with the fault's terrain in place (a dead leg is injected later)."""
    if fault is None or not fault.is_terrain:
        return HexapodPhysics()
    worldbody, assets = terrain_xml(fault)
    model = load_model_from_string(model_xml(extra_worldbody=worldbody, extra_assets=assets))
    if fault.kind == "pit":
        model.hfield_data[:] = pit_heights(fault).reshape(-1)
    return HexapodPhysics(model)


def kill_leg(model: mujoco.MjModel, leg: str) -> np.ndarray:
    """Zero the three servos of ``leg`` (gain and bias), returning the old values to restore."""
    if leg not in LEG_NAMES:
        raise ValueError(f"unknown leg {leg!r}; legs are {', '.join(LEG_NAMES)}")
    ids = [
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
        for n in ACTUATOR_NAMES
        if n.startswith(f"{leg}_")
    ]
    saved = np.concatenate(
        [model.actuator_gainprm[ids].copy(), model.actuator_biasprm[ids].copy()], axis=1
    )
    model.actuator_gainprm[ids, :] = 0.0
    model.actuator_biasprm[ids, :] = 0.0
    return saved


def restore_leg(model: mujoco.MjModel, leg: str, saved: np.ndarray) -> None:
    """Undo :func:`kill_leg`."""
    ids = [
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
        for n in ACTUATOR_NAMES
        if n.startswith(f"{leg}_")
    ]
    n = model.actuator_gainprm.shape[1]
    model.actuator_gainprm[ids] = saved[:, :n]
    model.actuator_biasprm[ids] = saved[:, n:]
