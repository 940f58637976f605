"""``firebot building``: generate a seeded burning floor and write its ground truth and plan.

Writes ``building.json`` (ground truth, for evaluation and reports only), ``floor_plan.json``
(walls and doorways: what firefighters know), ``config.json`` and ``floor_plan.png``. When
``firebot.sim.cameras`` provides ``write_viewpoints(building, out_dir)``, its images are written
too (:data:`VIEWPOINT_WRITERS` is the hook).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
from pathlib import Path

from firebot._io import prepare_out_dir, write_json

VIEWPOINT_WRITERS = ("firebot.sim.cameras",)
"""Modules whose ``write_viewpoints(building, out_dir)`` adds images to the output folder."""


def _seed(text: str) -> int:
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"seed must be a non-negative integer, got {text!r}")
    return int(text)


def _robot_spec_with_head():
    """The robot with the cameras engineer's sensor head when that module exists, else None."""
    for module_name in ("firebot.sim.head", "firebot.sim.cameras"):
        if importlib.util.find_spec(module_name) is not None:
            module = importlib.import_module(module_name)
            if hasattr(module, "robot_spec_with_head"):
                return module.robot_spec_with_head()
    return None


def run_building(
    seed: int,
    smoke: str,
    faces_dir: str | None,
    out: str | os.PathLike,
    viewpoints: bool = True,
) -> Path:
    """Build the floor for ``seed`` and write its files into ``out``; returns the folder.

    ``viewpoints`` also writes the camera images (when ``firebot.sim.cameras`` provides
    ``write_viewpoints``); the robot then carries the sensor head (``robot_spec_with_head``).
    """
    from dataclasses import asdict

    from firebot.sim.building import BuildingConfig, build_building, draw_floor_plan
    from firebot.sim.faces import default_face_catalog, scan_face_folder

    config = BuildingConfig(seed=seed, smoke=smoke)  # validates seed and smoke first
    faces = scan_face_folder(faces_dir) if faces_dir is not None else default_face_catalog()
    out_dir = prepare_out_dir(out)
    if not os.access(out_dir, os.W_OK):
        raise PermissionError(f"output folder {str(out_dir)!r} is not writable")
    robot_spec = _robot_spec_with_head() if viewpoints else None
    building = build_building(config, robot_spec=robot_spec, faces=faces)
    write_json(out_dir / "config.json", asdict(config))
    write_json(out_dir / "building.json", building.ground_truth())
    write_json(out_dir / "floor_plan.json", building.floor_plan())
    draw_floor_plan(building.layout, out_dir / "floor_plan.png")
    for module_name in VIEWPOINT_WRITERS if viewpoints else ():
        if importlib.util.find_spec(module_name) is None:
            continue
        module = importlib.import_module(module_name)
        if hasattr(module, "write_viewpoints"):
            module.write_viewpoints(building, out_dir)
    return out_dir


def _cmd_building(args: argparse.Namespace) -> int:
    out_dir = run_building(args.seed, args.smoke, args.faces, args.out, not args.no_viewpoints)
    print(f"building seed {args.seed} written to {out_dir}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    from firebot.sim.building.config import SMOKE_LEVELS

    p = subparsers.add_parser("building", help="generate a seeded burning floor (ground truth + plan)")
    p.add_argument("--seed", type=_seed, required=True, help="non-negative integer seed")
    p.add_argument("--smoke", default="none", help=f"smoke level: {' | '.join(SMOKE_LEVELS)}")
    p.add_argument("--faces", default=None,
                   help="folder of visible/NAME.jpg + thermal/NAME.jpg pairs "
                        "(default: faces_rgbt validation subjects in ../shared/data)")  # fmt: skip
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--no-viewpoints", action="store_true",
                   help="write only the ground truth and the floor plan, no camera images")  # fmt: skip
    p.set_defaults(func=_cmd_building)
