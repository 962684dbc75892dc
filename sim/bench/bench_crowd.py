"""Benchmarks of the crowd tick (scenes/crowd10k.yaml resized).

``tick_ms_1k`` / ``tick_ms_10k`` / ``tick_ms_100k``: median wall time of one
``World.step`` with every system on (events, perception, stimulus, decay,
synthesis with the real ``Synthesizer`` on the ``builtin`` graphs, idle motion,
playback; no recorder), while 1% of the characters receive a stimulus (``gift``)
each second, spread evenly over the ticks; every one of them reacts and its clip is
synthesised, and its neighbours perceive it (contagion). The crowd keeps the
scene's density (a grid 1 m apart, perception radius 1.6 m). Timed after a warm-up
of ``WARMUP_S`` simulated seconds, so clip caches and contagion reach their steady
state. ``detail`` gives the median tick's CPU time (``cpu_ms``: on a shared machine
the wall time less what other jobs took), p90 and the max tick, stimuli delivered and
clips synthesised per second, and the minor page faults per timed tick (fresh numpy
temporaries the allocator maps each tick show up there).

``tick_ms_1m`` / ``build_world_s_1m``: the same tick at 1,000,000 characters (target
200 ms; warm-up ``WARMUP_1M_S``; compare its ``page_faults_per_tick`` and the
per-character time with 100k's for a bend), and the wall time of ``build_world`` for
that world (target 5 s; ``detail`` has the resident memory it added per character).

``bytes_per_character``: memory the world allocates per character (tracemalloc,
the difference between a 12,000- and a 2,000-character world, both built after a
warm-up build, so fixed costs such as the graphs and one-time caches cancel);
``detail`` has the columnar tables' share (target 1,500 B). Identities and pose rows
nobody reads are not made (``appearance.neutral`` at the first read, blend offsets only
while a face blends): the record is what a world that is only ticked holds.

``build_world_s_10k`` / ``build_world_s_100k``: the build alone at 10k and 100k
(median of 3 after a warm-up build; ``detail`` has the time per character).
"""

from __future__ import annotations

import dataclasses
import resource
import statistics
import time
import tracemalloc
from collections.abc import Callable, Iterable

import numpy as np

from sim.bench.core import Bench, Record

SCENE = "crowd10k.yaml"  # a shipped scene
WARMUP_S = 3.0
TARGET_10K_MS = 1000.0 / 60.0  # also the 100k target (issue 15)
TARGET_1M_MS = 200.0
TARGET_BUILD_1M_S = 5.0
TARGET_BYTES = 1500.0  # per character (issue 15)
WARMUP_1M_S = 1.0  # a million faces warm up faster than they time out a 3 s warm-up


def _scene(n: int):
    from sim.scene import load_scene
    from sim.scene.shipped import shipped_scene

    scene = load_scene(shipped_scene(SCENE))
    side = float(np.sqrt(n) - 1)  # 1 m apart
    scene.crowds[0] = dataclasses.replace(scene.crowds[0], count=n, size=(side, side))
    scene.events = []  # the bench drives the stimuli itself
    return scene


def _graphs(scene):
    from sim.assembly import scene_graphs

    return scene_graphs(scene)


def _tick_times(
    n: int, seconds: float, built: dict | None = None, warmup_s: float = WARMUP_S
) -> tuple[list[float], dict]:
    from sim.assembly import build_world

    scene = _scene(n)
    graphs = _graphs(scene)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    world = build_world(scene, graphs=graphs)
    if built is not None:  # what the build cost
        built["build_s"] = time.perf_counter() - t0
        grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0
        built["rss_bytes_per_character"] = round(grown * 1024 / n, 1)
    try:
        cpu: list[float] = []
        times, sent, faults, per_system = timed_ticks(world, warmup_s, seconds, cpu=cpu)
        synth = world.systems["synthesis"]
        detail = {
            "characters": n,
            # the median tick's CPU time: the wall time less what other jobs took
            "cpu_ms": round(statistics.median(cpu) * 1e3, 3),
            "ticks_timed": len(times),
            "stimuli_sent_per_s": round(sent / seconds, 1),
            "stimuli_received_per_s": round(
                len(world.queues.log)
                / ((world.ticks_for(warmup_s) + world.ticks_for(seconds)) * world.dt),
                1,
            ),
            "clips_synthesised": synth.clips_made,
            "page_faults_per_tick": round(faults / max(1, len(times)), 1),
            # where a median tick goes: each system's own median, ms
            "systems_ms": {
                name: round(statistics.median(v) * 1e3, 3) for name, v in per_system.items() if v
            },
        }
        return times, detail
    finally:
        world.close()


def timed_ticks(
    world,
    warmup_s: float,
    seconds: float,
    after_tick: Callable[[], None] | None = None,
    cpu: list[float] | None = None,
) -> tuple[list[float], int, int, dict[str, list[float]]]:
    """Tick ``world`` for ``warmup_s`` then ``seconds`` with the bench's stimuli (1% of
    the crowd per second, seeded); ``after_tick`` runs after each tick, untimed.

    Returns the timed ticks' seconds, the stimuli sent in them, their page faults and
    each system's seconds per timed tick; ``cpu``, if given, gets each timed tick's
    CPU seconds (this thread's: on a shared machine, wall time less what others took).
    """
    gifts = GiftLoad(world)
    warm = world.ticks_for(warmup_s)
    total = warm + world.ticks_for(seconds)
    times, sent, faults = [], 0, 0
    spent = time_systems(world)
    per_system: dict[str, list[float]] = {name: [] for name in spent}
    for k in range(total):
        m = gifts.send()
        f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        c0 = time.thread_time()
        t0 = time.perf_counter()
        world.step()
        if k >= warm:
            times.append(time.perf_counter() - t0)
            if cpu is not None:
                cpu.append(time.thread_time() - c0)
            faults += resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0
            sent += m
            for name, took in spent.items():
                per_system[name].append(took[0])
        for took in spent.values():
            took[0] = 0.0
        if after_tick is not None:
            after_tick()
    return times, sent, faults, per_system


class GiftLoad:
    """The benches' stimuli: 1% of the crowd per second is sent a "gift", the rows
    drawn from one seeded generator, so every bench loads a world the same way."""

    def __init__(self, world) -> None:
        self.world = world
        self.n = len(world.names)
        self.rng = np.random.default_rng(0)
        self.per_tick = self.n * 0.01 / world.tick_rate
        self.acc = 0.0

    def send(self) -> int:
        """Send this tick's share; returns how many were sent."""
        self.acc += self.per_tick
        m = int(self.acc)
        self.acc -= m
        for row in self.rng.choice(self.n, m, replace=False).tolist():
            self.world.send_stimulus(row, "gift")
        return m


def time_systems(world, names: Iterable[str] | None = None) -> dict[str, list[float]]:
    """Wrap the ``process`` of every system (or of ``names``) with a timer: name ->
    [seconds summed since the caller last set it to 0]."""
    spent: dict[str, list[float]] = {}
    for name in world.systems if names is None else names:
        proc = world.systems[name]
        took = spent[name] = [0.0]

        def process(dt: float, inner=proc.process, took=took) -> None:
            t0 = time.perf_counter()
            inner(dt)
            took[0] += time.perf_counter() - t0

        proc.process = process
    return spent


def _tick(
    name: str,
    n: int,
    seconds: float,
    target: float | None,
    built: dict | None = None,
    warmup_s: float = WARMUP_S,
) -> Record:
    times, detail = _tick_times(n, seconds, built, warmup_s)
    detail["warmup_s"] = warmup_s
    ms = [t * 1e3 for t in times]
    detail |= {"p90_ms": round(float(np.percentile(ms, 90)), 3), "max_ms": round(max(ms), 3)}
    return Record(name, statistics.median(ms), "ms", target, "lower", detail)


def _ticks(quick: bool) -> list[Record]:
    return [
        _tick("tick_ms_1k", 1_000, 2.0 if quick else 6.0, None),
        _tick("tick_ms_10k", 10_000, 2.0 if quick else 6.0, TARGET_10K_MS),
        _tick("tick_ms_100k", 100_000, 1.0 if quick else 3.0, TARGET_10K_MS),
    ]


def _million(quick: bool) -> list[Record]:
    built: dict = {}
    tick = _tick("tick_ms_1m", 1_000_000, 0.5 if quick else 1.0, TARGET_1M_MS, built, WARMUP_1M_S)
    detail = {"characters": 1_000_000, "rss_bytes_per_character": built["rss_bytes_per_character"]}
    build = Record("build_world_s_1m", built["build_s"], "s", TARGET_BUILD_1M_S, "lower", detail)
    return [build, tick]


def _allocated(n: int, graphs) -> tuple[int, int]:
    from sim.assembly import build_world

    scene = _scene(n)
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    world = build_world(scene, graphs=graphs)
    used = tracemalloc.get_traced_memory()[0] - base
    tracemalloc.stop()
    pools = world.nbytes()
    world.close()
    return used, pools


def _bytes(quick: bool) -> list[Record]:
    graphs = _graphs(_scene(10))
    # a first build allocates what every later one reuses (clip caches, module
    # tables: about 20 MB); measured inside the 2,000 world it cancelled 10,000
    # characters' worth of growth
    _allocated(200, graphs)
    small, pools_small = _allocated(2_000, graphs)
    big, pools_big = _allocated(12_000, graphs)
    per = (big - small) / 10_000
    detail = {"pools_bytes_per_character": round((pools_big - pools_small) / 10_000, 1)}
    return [Record("bytes_per_character", per, "B", TARGET_BYTES, "lower", detail)]


def _builds(quick: bool) -> list[Record]:
    """``build_world_s_10k`` / ``build_world_s_100k``: median wall time of
    ``build_world`` (graphs given, modules imported: a warm-up build first)."""
    from sim.assembly import build_world

    scene = _scene(10)
    graphs = _graphs(scene)
    build_world(scene, graphs=graphs).close()  # warm-up
    out = []
    for name, n in (("build_world_s_10k", 10_000), ("build_world_s_100k", 100_000)):
        scene, times = _scene(n), []
        for _ in range(1 if quick else 3):
            t0 = time.perf_counter()
            world = build_world(scene, graphs=graphs)
            times.append(time.perf_counter() - t0)
            world.close()
        us = round(statistics.median(times) / n * 1e6, 2)
        detail = {"characters": n, "runs": len(times), "per_character_us": us}
        out.append(Record(name, statistics.median(times), "s", None, "lower", detail))
    return out


BENCHMARKS: list[Bench] = [
    Bench(("build_world_s_10k", "build_world_s_100k"), _builds),
    Bench(("tick_ms_1k", "tick_ms_10k", "tick_ms_100k"), _ticks),
    Bench(("bytes_per_character",), _bytes),
    Bench(("build_world_s_1m", "tick_ms_1m"), _million),
]
