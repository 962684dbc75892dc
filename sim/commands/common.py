"""Helpers shared by sub-commands: JSON output, progress bars (atomic writes re-exported)."""

from __future__ import annotations

import json
import sys
from typing import Any

from sim.atomic import atomic_open, atomic_path

__all__ = ["atomic_open", "atomic_path", "print_json", "progress"]


def print_json(obj: Any) -> None:
    json.dump(obj, sys.stdout, indent=2, sort_keys=False)
    sys.stdout.write("\n")


def progress(iterable: Any = None, total: int | None = None, desc: str = "") -> Any:
    """A tqdm bar on a terminal (stderr), silent when piped."""
    from tqdm import tqdm

    return tqdm(
        iterable,
        total=total,
        desc=desc,
        disable=not sys.stderr.isatty(),
        leave=False,
        file=sys.stderr,
    )
