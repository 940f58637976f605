"""``floor_plan.png``: rooms, doorways, obstacles, fires, decoys and survivors, with a legend."""

from __future__ import annotations

import os

import numpy as np

from firebot.sim.building.layout import Layout

_DECOY_MARKERS = {"poster": "s", "mannequin": "P", "pet": "^", "radiator": "D", "appliance": "X"}


def draw_floor_plan(layout, path: str | os.PathLike):
    """Draw the floor plan of ``layout`` (a ``Layout`` or a ``Building``) into the PNG ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon, Rectangle

    from firebot._io import save_figure

    layout: Layout = getattr(layout, "layout", layout)
    x0, y0, x1, y1 = layout.extent
    fig, ax = plt.subplots(figsize=(2 + (x1 - x0) * 0.8, 1.5 + (y1 - y0) * 0.8))
    for room in (layout.corridor, *layout.rooms):
        rx0, ry0, rx1, ry1 = room.rect
        ax.add_patch(Rectangle((rx0, ry0), rx1 - rx0, ry1 - ry0, color="0.97", zorder=0))
        ax.text((rx0 + rx1) / 2, (ry0 + ry1) / 2, room.name, ha="center", va="center",
                fontsize=7, color="0.5")  # fmt: skip
    styles = {"wall": ("0.15", "walls"), "furniture": ("#b48a5a", "furniture"),
              "debris_tall": ("#7a6f66", "debris (walk around)"),
              "debris_low": ("#c9c1b8", "debris ≤ 3 cm (step over)")}  # fmt: skip
    labelled: set[str] = set()
    for box in (*layout.walls, *layout.furniture, *layout.debris):
        key = box.kind if box.kind in styles else "furniture"
        colour, label = styles[key]
        ax.add_patch(Polygon(box.corners(), closed=True, color=colour,
                             label=None if label in labelled else label, zorder=2))  # fmt: skip
        labelled.add(label)
    for k, door in enumerate(layout.doorways):
        ax.plot(*door.center, marker="|" if door.axis == "x" else "_", markersize=12, color="tab:green",
                linestyle="none", label="doorway" if k == 0 else None, zorder=3)  # fmt: skip
    fires = np.array([f.center[:2] for f in layout.fires])
    ax.scatter(fires[:, 0], fires[:, 1], s=220, c="orangered", marker="*", label="fire", zorder=4)
    for fire in layout.fires:
        ax.annotate(f"{fire.base_temperature_c:.0f} °C", fire.center[:2], fontsize=7,
                    xytext=(6, 6), textcoords="offset points")  # fmt: skip
    for decoy in layout.decoys:
        ax.scatter(*decoy.footprint.center, marker=_DECOY_MARKERS[decoy.kind], s=60, c="tab:purple",
                   label=f"decoy: {decoy.kind}", zorder=4)  # fmt: skip
    for k, survivor in enumerate(layout.survivors):
        ax.add_patch(Polygon(survivor.footprint.corners(), closed=True, fill=False,
                             edgecolor="tab:blue", linewidth=1, zorder=3))  # fmt: skip
        ax.scatter(survivor.head[0], survivor.head[1], s=50, c="tab:blue", zorder=5,
                   label="survivor (head)" if k == 0 else None)  # fmt: skip
        ax.annotate(survivor.pose, survivor.head[:2], fontsize=6, color="tab:blue",
                    xytext=(4, -8), textcoords="offset points")  # fmt: skip
    sx, sy, syaw = layout.start
    ax.arrow(sx, sy, 0.4 * np.cos(syaw), 0.4 * np.sin(syaw), width=0.06, color="tab:red",
             label="robot start", zorder=5)  # fmt: skip
    ax.set_xlim(x0 - 0.3, x1 + 0.3)
    ax.set_ylim(y0 - 0.3, y1 + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"building seed {layout.seed}, smoke {layout.smoke}")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)
