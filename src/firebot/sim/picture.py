"""Render the standing hexapod to a PNG (the README picture): ``python -m firebot.sim.picture [OUT]``."""

from __future__ import annotations

import sys
from pathlib import Path

from PIL import Image

from firebot.sim.model import SIDE_CAMERA
from firebot.sim.physics import HexapodPhysics

DEFAULT_OUT = Path("docs/images/hexapod.png")


def render_standing(width: int = 640, height: int = 400, settle_s: float = 1.0):
    """(height, width, 3) uint8 image of the robot standing, seen by the side camera after settling."""
    physics = HexapodPhysics()
    for _ in range(round(settle_s / physics.timestep)):
        physics.step(physics.standing)
    image = physics.render(SIDE_CAMERA, width, height)
    physics.close()
    return image


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else DEFAULT_OUT
    if out.exists() and out.is_dir():
        raise IsADirectoryError(f"output path {out} is a directory; give a .png file name")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp.png")
    Image.fromarray(render_standing()).save(tmp, optimize=True)
    tmp.replace(out)  # atomic: a reader never sees half a PNG
    print(f"wrote {out} ({out.stat().st_size // 1024} KB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
