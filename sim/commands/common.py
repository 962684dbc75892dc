"""Helpers shared by sub-commands: JSON output (atomic writes and progress re-exported)."""

from __future__ import annotations

import json
import sys
from typing import Any

from sim.atomic import atomic_open, atomic_path
from sim.progress import progress

__all__ = ["atomic_open", "atomic_path", "print_json", "progress"]


def print_json(obj: Any) -> None:
    json.dump(obj, sys.stdout, indent=2, sort_keys=False)
    sys.stdout.write("\n")
