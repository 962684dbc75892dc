"""Progress bars for long work: a tqdm bar on a terminal (stderr), silent when piped.

Reporters are always handed down (``progress=``); the library has no default one.
"""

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


class BuildBar:
    """A ``sim.motion.build.Progress`` reporter for terminals: one ``progress`` bar per
    graph build (stderr on a terminal, nothing when piped), closed when the build ends."""

    def __init__(self, desc: str = "graph build") -> None:
        self.desc = desc
        self._bar: Any = None

    def __call__(self, done: int, total: int | None, note: str) -> None:
        if total is not None and done >= total:
            self.close()
            return
        if self._bar is None:
            self._bar = progress(total=total, desc=self.desc)
            self._bar.unit = " regions"
        bar = self._bar
        bar.total = total  # None during a threshold search: a counter, no bar
        bar.n = done
        bar.set_postfix_str(note, refresh=False)
        bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
