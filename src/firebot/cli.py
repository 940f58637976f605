"""The ``firebot`` command: a thin dispatcher over each stage's own CLI module.

Each stage module exposes ``register(subparsers)``, adding parsers whose ``func(args) -> int``
does the work. Library errors (``ValueError``, ``OSError``) become a one-line message and exit
code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys

from firebot.cli_options import add_out, check_seed

# (parent command or None for top level, module). A group's module adds sub-commands to it.
_STAGE_MODULES: list[tuple[str | None, str]] = [
    (None, "firebot.sim.cli"),
    ("gait", "firebot.locomotion.paper.cli"),
    ("gait", "firebot.locomotion.gaits.cli"),
    (None, "firebot.fusion.cli"),
    (None, "firebot.detection.cli"),
    (None, "firebot.mission.cli"),
]

_GROUP_HELP = {"gait": "learn and measure hexapod gaits"}


def _demo(args: argparse.Namespace) -> int:
    """The main job on built-in defaults: the mission when it exists, else the paper's gait run."""
    if importlib.util.find_spec("firebot.mission.cli") is not None:
        from firebot.mission import cli as mission_cli

        if hasattr(mission_cli, "run_demo"):
            return mission_cli.run_demo(args.out)
    return main(["gait", "paper", "--seed", "0", "--out", args.out])


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="firebot", description="Firefighting rescue hexapod: gaits, fusion, detection."
    )
    top = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    demo = top.add_parser("demo", help="run the main job on built-in defaults")
    add_out(demo, default="runs/demo")
    demo.set_defaults(func=_demo)

    groups: dict[str, argparse._SubParsersAction] = {}
    for parent, module_name in _STAGE_MODULES:
        if importlib.util.find_spec(module_name) is None:
            continue  # that stage is not built yet
        module = importlib.import_module(module_name)
        if parent is None:
            module.register(top)
            continue
        if parent not in groups:
            group = top.add_parser(parent, help=_GROUP_HELP.get(parent))
            groups[parent] = group.add_subparsers(
                dest=f"{parent}_command", metavar="COMMAND", required=True
            )
        module.register(groups[parent])
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        check_seed(args)
        return int(args.func(args) or 0)
    except (ValueError, TypeError, OSError) as error:
        print(f"firebot: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
