"""``tick_ms_100k_recording``: the 100k bench tick with the recorder on (stride 1).

The world and stimuli of ``tick_ms_100k`` (``sim.bench.bench_crowd``), built with
``record=True, record_stride=1``: every tick composes every face (identity,
expression, amplitude, life) and copies the poses, moods and head poses, as
``crowdface run`` does. What a tick recorded is dropped after it is timed, so the
record measures the per-tick cost of recording without holding 54 MB per tick; the
copies are fresh arrays each tick, as in a real run (``detail`` has the page faults).
"""

from __future__ import annotations

import statistics

import numpy as np

from sim.bench.bench_crowd import WARMUP_S, _graphs, _scene, timed_ticks
from sim.bench.core import Bench, Record


def _forget(tracks) -> None:
    for column in (tracks.times, tracks.poses, tracks.moods, tracks.heads):
        column.clear()


def _recording(quick: bool) -> list[Record]:
    from sim.assembly import build_world

    n, seconds = 100_000, 0.5 if quick else 1.0
    scene = _scene(n)
    world = build_world(scene, graphs=_graphs(scene), record=True, record_stride=1)
    try:  # the stimuli of tick_ms_100k
        warmup_s = 1.0 if quick else WARMUP_S
        times, _, faults, _ = timed_ticks(
            world, warmup_s, seconds, after_tick=lambda: _forget(world.tracks)
        )
    finally:
        world.close()
    ms = [t * 1e3 for t in times]
    detail = {
        "characters": n,
        "record_stride": 1,
        "ticks_timed": len(times),
        "p90_ms": round(float(np.percentile(ms, 90)), 3),
        "page_faults_per_tick": round(faults / max(1, len(times)), 1),
    }
    return [Record("tick_ms_100k_recording", statistics.median(ms), "ms", None, "lower", detail)]


BENCHMARKS: list[Bench] = [Bench(("tick_ms_100k_recording",), _recording)]
