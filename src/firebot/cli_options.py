"""The options that every stage's command shares, declared once: ``--seed``, ``--out``,
``--episodes``, ``--resume`` (and its opposite, ``--no-resume``, for commands that resume by
default)."""

from __future__ import annotations

import argparse


def check_seed(args: argparse.Namespace) -> None:
    """The one check of ``--seed`` for every command (``firebot.cli.main`` calls it)."""
    seed = getattr(args, "seed", None)
    if seed is not None and seed < 0:
        raise ValueError(f"--seed must be >= 0 (a non-negative integer), got {seed}")


def add_seed(parser: argparse.ArgumentParser, what: str = "random seed") -> None:
    parser.add_argument("--seed", type=int, default=0, help=f"{what} (default 0)")


def add_out(
    parser: argparse.ArgumentParser, what: str = "output folder", default: str | None = None
) -> None:
    if default is None:
        parser.add_argument("--out", required=True, help=what)
    else:
        parser.add_argument("--out", default=default, help=f"{what} (default {default})")


def add_episodes(parser: argparse.ArgumentParser, default: int, what: str) -> None:
    parser.add_argument("--episodes", type=int, default=default, help=f"{what} (default {default})")


def add_resume(parser: argparse.ArgumentParser, what: str, *, on_by_default: bool = False) -> None:
    """``--resume`` (continue from ``what``), or ``--no-resume`` where resuming is the default;
    either way ``args.resume`` says whether to resume."""
    if on_by_default:
        parser.add_argument(
            "--no-resume", dest="resume", action="store_false", help=f"ignore {what}; start afresh"
        )
    else:
        parser.add_argument("--resume", action="store_true", help=f"continue from {what}")


def add_value(parser: argparse.ArgumentParser, flag: str, default: float | int, what: str) -> None:
    """A numeric option whose type is its default's and whose help shows that default."""
    parser.add_argument(
        flag, type=type(default), default=default, help=f"{what} (default {default})"
    )


def add_gamma(parser: argparse.ArgumentParser, default: float) -> None:
    add_value(parser, "--gamma", default, "discount factor in [0, 1]")
