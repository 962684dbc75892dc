"""``blast_tick_ms_100k``: the tick in which a blast reaches 10% of a 100k crowd.

``scenes/crowd10k.yaml`` resized to 100,000 characters (as ``tick_ms_100k``), warmed
up for ``WARMUP_S`` with its 1%-per-second stimuli; then a world stimulus (an
explosion: fear 1.0, surprise 0.3) within the radius that holds 10% of the crowd is
queued before one tick. The record is the worst of that tick and the next one (in
which the 10,000 performers are perceived by their neighbours), as the median over
``REPEATS`` blasts at different places; ``detail`` has both ticks, the steady
median around them and the ratio (target <= 2), and per blast the clips synthesised
and the clips made from stored frames (versions, restarts, returns) in those two ticks.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from sim.bench.core import Bench, Record

N = 100_000
WARMUP_S = 1.0
REPEATS = 3


def _blast(quick: bool) -> list[Record]:
    from sim.assembly import build_world
    from sim.bench.bench_crowd import _graphs, _scene

    scene = _scene(N)
    world = build_world(scene, graphs=_graphs(scene))
    rng = np.random.default_rng(0)
    per_tick, acc = N * 0.01 / world.tick_rate, 0.0

    def tick() -> float:
        nonlocal acc
        acc += per_tick
        m = int(acc)
        acc -= m
        for row in rng.choice(N, m, replace=False).tolist():
            world.send_stimulus(row, "gift")
        t0 = time.perf_counter()
        world.step()
        return time.perf_counter() - t0

    try:
        for _ in range(world.ticks_for(WARMUP_S)):
            tick()
        side = float(np.sqrt(N))
        radius = float(np.sqrt(0.1 * N / np.pi))  # 10% of a crowd 1 m apart
        synthesis = world.systems["synthesis"]

        def counts() -> tuple[int, int]:
            derived = ("clips_lagged", "clips_restarted", "clips_reversed")
            return synthesis.clips_made, sum(getattr(synthesis, c, 0) for c in derived)

        blasts, first, second, steady, reached, made = [], [], [], [], [], []
        for k in range(1 if quick else REPEATS):
            steady += [tick() for _ in range(world.ticks_for(1.0))]
            centre = (side * (0.3 + 0.2 * k) - side / 2, side * (0.5 - 0.1 * k) - side / 2)
            before = len(world.queues.log)
            world.world_stimulus("explosion", centre, radius, {"fear": 1.0, "surprise": 0.3})
            c0 = counts()
            a = tick()
            reached.append(len(world.queues.log) - before)
            b = tick()
            made.append([x - y for x, y in zip(counts(), c0, strict=True)])
            first.append(a)
            second.append(b)
            blasts.append(max(a, b))
        steady_ms = statistics.median(steady) * 1e3
        value = statistics.median(blasts) * 1e3
        detail = {
            "characters": N,
            "reached": reached,
            "blast_tick_ms": [round(t * 1e3, 2) for t in first],
            "next_tick_ms": [round(t * 1e3, 2) for t in second],
            "steady_tick_ms": round(steady_ms, 3),
            "ratio_to_steady": round(value / steady_ms, 2),
            "clips_synthesised": [m[0] for m in made],
            "clips_from_stored_frames": [m[1] for m in made],
        }
        return [Record("blast_tick_ms_100k", value, "ms", 2.0 * steady_ms, "lower", detail)]
    finally:
        world.close()


BENCHMARKS: list[Bench] = [Bench(("blast_tick_ms_100k",), _blast)]
