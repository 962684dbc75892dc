"""The options several sub-commands share, declared once, each with one meaning.

``--db SPEC`` the motion database; ``--db-seed N`` the seed of a generated database
(``builtin``, ``builtin:ckplus``); ``--seed N`` the seed of what the command itself
draws (the graph build, the clip, the simulation).
"""

from __future__ import annotations

import argparse
from typing import Any

from sim.data.spec import SPEC_HELP


def seed_arg(text: str) -> int:
    """argparse ``type`` of a seed: a non-negative integer (numpy's seed range)."""
    try:
        v = int(text)
    except ValueError:
        v = -1
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    return v


def add_db(p: Any, *, what: str = "database") -> None:
    """``--db SPEC`` (default ``builtin``) on a parser or argument group."""
    p.add_argument(
        "--db", default="builtin", metavar="SPEC", help=f"{what} ({SPEC_HELP}); default builtin"
    )


def add_db_seed(p: Any) -> None:
    """``--db-seed N``: the seed of a generated database."""
    p.add_argument(
        "--db-seed",
        type=seed_arg,
        default=0,
        metavar="N",
        help="seed of the generated databases (builtin, builtin:ckplus); default 0",
    )


def add_seed(p: Any, what: str, *, default: int | None = 0) -> None:
    """``--seed N``: the seed of ``what`` the command draws."""
    tail = "the scene's" if default is None else str(default)
    help_text = f"seed of {what} (default {tail})"
    p.add_argument("--seed", type=seed_arg, default=default, metavar="N", help=help_text)
