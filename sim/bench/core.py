"""Records and timing helpers shared by every benchmark module.

A benchmark module defines ``BENCHMARKS``: a list of ``Bench`` (the record names it
produces and a function ``fn(quick) -> list[Record]``). ``sim/bench/registry.py`` lists the
modules. Timings are medians of repeated runs after a warm-up; ``crowdface bench`` pins
the process to one core before any benchmark runs.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any, Literal


@dataclass(slots=True)
class Record:
    name: str
    value: float
    unit: str
    target: float | None = None
    better: Literal["lower", "higher"] = "lower"
    detail: dict[str, Any] = field(default_factory=dict)

    @property
    def meets_target(self) -> bool | None:
        if self.target is None:
            return None
        return self.value <= self.target if self.better == "lower" else self.value >= self.target

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, slots=True)
class Bench:
    names: tuple[str, ...]
    fn: Callable[[bool], list[Record]]


def median_time(
    fn: Callable[[], Any], repeat: int = 7, warmup: int = 1
) -> tuple[float, list[float]]:
    """Median wall time of ``fn()`` in seconds over ``repeat`` runs after ``warmup`` runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times
