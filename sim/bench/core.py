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


def combine_runs(runs: list[list[Record]]) -> list[Record]:
    """One record per name from several runs of the same benchmarks (``crowdface bench
    --repeat``): the median of the runs' values, with the ``detail`` of the run nearest
    that median and ``detail["runs"]``, every run's value in order. Records keep the
    order of the first run; a name missing from some runs combines the runs it is in.

    On a shared machine other jobs slow whole runs, not single ticks, so the spread of
    a record across runs says how far to trust it; the median of the runs is what the
    bench reports.
    """
    by_name: dict[str, list[Record]] = {}
    for run in runs:
        for r in run:
            by_name.setdefault(r.name, []).append(r)
    out = []
    for name, recs in by_name.items():
        values = [r.value for r in recs]
        mid = statistics.median(values)
        nearest = min(recs, key=lambda r: abs(r.value - mid))
        detail = {**nearest.detail, "runs": values}
        out.append(Record(name, mid, nearest.unit, nearest.target, nearest.better, detail))
    return out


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
