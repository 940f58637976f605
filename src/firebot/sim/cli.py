"""``firebot building``: generate a seeded burning floor and write its ground truth and plan.

Writes ``building.json`` (ground truth, for evaluation and reports only), ``floor_plan.json``
(walls and doorways: what firefighters know), ``config.json``, ``floor_plan.png`` and, unless
``--no-viewpoints``, the robot's camera images at a few viewpoints with an ``index.html``
(``firebot.sim.cameras.write_viewpoints``).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from firebot._io import prepare_out_dir, write_json
from firebot.cli_options import add_out, add_seed


def run_building(
    seed: int,
    smoke: str,
    faces_dir: str | None,
    out: str | os.PathLike,
    viewpoints: bool = True,
) -> Path:
    """Build the floor for ``seed`` and write its files into ``out``; returns the folder.

    ``viewpoints`` also writes the camera images (``firebot.sim.cameras.write_viewpoints``).
    """
    from dataclasses import asdict

    from firebot.sim.building import BuildingConfig, build_building, draw_floor_plan
    from firebot.sim.faces import default_face_catalog, scan_face_folder

    config = BuildingConfig(seed=seed, smoke=smoke)  # validates seed and smoke first
    faces = scan_face_folder(faces_dir) if faces_dir is not None else default_face_catalog()
    out_dir = prepare_out_dir(out)  # a clear error when it cannot be created or written
    building = build_building(config, faces=faces)
    write_json(out_dir / "config.json", asdict(config))
    write_json(out_dir / "building.json", building.ground_truth())
    write_json(out_dir / "floor_plan.json", building.floor_plan())
    draw_floor_plan(building.layout, out_dir / "floor_plan.png")
    if viewpoints:
        from firebot.sim.cameras import write_viewpoints

        write_viewpoints(building, out_dir)
    return out_dir


def _cmd_building(args: argparse.Namespace) -> int:
    out_dir = run_building(args.seed, args.smoke, args.faces, args.out, not args.no_viewpoints)
    print(f"building seed {args.seed} written to {out_dir}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    from firebot.sim.building.config import SMOKE_LEVELS

    p = subparsers.add_parser("building", help="generate a seeded burning floor (ground truth + plan)")
    add_seed(p, "building seed")
    p.add_argument("--smoke", default="none", help=f"smoke level: {' | '.join(SMOKE_LEVELS)}")
    p.add_argument("--faces", default=None,
                   help="folder of visible/NAME.jpg + thermal/NAME.jpg pairs "
                        "(default: faces_rgbt validation subjects in ../shared/data)")  # fmt: skip
    add_out(p)
    p.add_argument("--no-viewpoints", action="store_true",
                   help="write only the ground truth and the floor plan, no camera images")  # fmt: skip
    p.set_defaults(func=_cmd_building)
