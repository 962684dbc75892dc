"""Progress bars for long work: a tqdm bar on a terminal (stderr), silent when piped."""

from __future__ import annotations

import sys
from typing import Any


def progress(iterable: Any = None, total: int | None = None, desc: str = "") -> Any:
    """``iterable`` wrapped in a tqdm bar on stderr, disabled when stderr is not a terminal."""
    from tqdm import tqdm

    return tqdm(
        iterable,
        total=total,
        desc=desc,
        disable=not sys.stderr.isatty(),
        leave=False,
        file=sys.stderr,
    )
