"""``crowdface bench --peers``: the same mood + contagion model in other frameworks.

One process, one run, at 1k / 10k / 100k agents (a grid 1 m apart, 1% of the agents
stimulated per second, perception radius 1.6 m, 30 ticks per second):

- ``peers_mesa_ms_*``: ``sim.bench.peer_mesa``, idiomatic Mesa 3 (the ``[bench]`` extra;
  skipped with a note when Mesa is not installed);
- ``peers_esper_ms_*``: ``sim.bench.peer_esper``, textbook esper (one Processor
  iterating entities);
- ``peers_numpy_ms_*``: ``sim.bench.peer_model.NumpyModel``, plain numpy + cKDTree (the floor);
- ``peers_crowdface_mood_ms_*``: crowdface's own perception + stimulus + decay
  systems inside a real ``World`` (``scenes/crowd10k.yaml`` resized, as ``tick_ms_*``):
  the same model plus mind maps, action choice, chains and the event log;
- ``peers_crowdface_tick_ms_*``: that world's whole tick (faces included).

Each value is the median per tick after a warm-up. The ratios
``peers_speedup_mesa_*`` / ``peers_speedup_esper_*`` are the peer's tick over
crowdface's mood + perception part; ``peers_tick_vs_mesa_100k`` is Mesa's mood-only
tick over crowdface's whole tick.
"""

from __future__ import annotations

import statistics
import sys
import time

from sim.bench.core import Bench, Record
from sim.bench.peer_model import TICK_RATE, NumpyModel, script, setup

SIZES = {"1k": 1_000, "10k": 10_000, "100k": 100_000}
MOOD_PART = ("perception", "stimulus", "decay")
MESA_MISSING = "peers: Mesa is not installed (pip install 'crowdface[bench]'): Mesa rows skipped"


def _peer_ms(model, plan: list, warm: int) -> float:
    times = []
    for k, (rows, stims) in enumerate(plan):
        t0 = time.perf_counter()
        model.step(rows, stims)
        if k >= warm:
            times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def _crowdface_ms(n: int, ticks: int, warm: int) -> tuple[float, float]:
    """Median (mood + perception part, whole tick) in ms of a real World of n characters."""
    from sim.assembly import build_world
    from sim.bench.bench_crowd import GiftLoad, _graphs, _scene, time_systems

    scene = _scene(n)
    world = build_world(scene, graphs=_graphs(scene))
    spent = time_systems(world, MOOD_PART)
    try:
        gifts = GiftLoad(world)
        mood, whole = [], []
        for k in range(ticks):
            gifts.send()
            for took in spent.values():
                took[0] = 0.0
            t0 = time.perf_counter()
            world.step()
            if k >= warm:
                whole.append(time.perf_counter() - t0)
                mood.append(sum(took[0] for took in spent.values()))
        return statistics.median(mood) * 1e3, statistics.median(whole) * 1e3
    finally:
        world.close()


def _mesa():
    try:
        from sim.bench.peer_mesa import MesaModel
    except ImportError:
        return None
    return MesaModel


def _peers(quick: bool) -> list[Record]:
    from sim.bench.peer_esper import EsperModel

    warm = int(TICK_RATE * (0.5 if quick else 1.0))
    ticks = warm + int(TICK_RATE * (0.5 if quick else 2.0))
    mesa_model = _mesa()
    if mesa_model is None:
        print(MESA_MISSING, file=sys.stderr)
    records: list[Record] = []
    for tag, n in SIZES.items():
        plan, s = script(n, ticks), setup(n)
        detail = {"agents": n, "ticks_timed": ticks - warm, "tick_rate": TICK_RATE}
        peers = {"numpy": NumpyModel, "esper": EsperModel}
        if mesa_model is not None:
            peers["mesa"] = mesa_model
        ms = {}
        for name, cls in peers.items():
            model = cls(s)
            ms[name] = _peer_ms(model, plan, warm)
            getattr(model, "close", lambda: None)()
            records.append(Record(f"peers_{name}_ms_{tag}", ms[name], "ms", None, "lower", detail))
        mood, whole = _crowdface_ms(n, ticks, warm)
        cf = {"systems": list(MOOD_PART), **detail}
        records.append(Record(f"peers_crowdface_mood_ms_{tag}", mood, "ms", None, "lower", cf))
        records.append(Record(f"peers_crowdface_tick_ms_{tag}", whole, "ms", None, "lower", detail))
        target = None if tag == "1k" else 10.0
        for peer in ("mesa", "esper"):
            if peer in ms:
                what = {"peer_ms": round(ms[peer], 3), "crowdface_mood_ms": round(mood, 3)}
                records.append(
                    Record(
                        f"peers_speedup_{peer}_{tag}", ms[peer] / mood, "x", target, "higher", what
                    )
                )
        if tag == "100k" and "mesa" in ms:
            what = {"mesa_ms": round(ms["mesa"], 3), "crowdface_tick_ms": round(whole, 3)}
            records.append(
                Record("peers_tick_vs_mesa_100k", ms["mesa"] / whole, "x", 1.0, "higher", what)
            )
    return records


_NAMES = tuple(
    f"peers_{what}_{tag}"
    for tag in SIZES
    for what in (
        "numpy_ms",
        "esper_ms",
        "mesa_ms",
        "crowdface_mood_ms",
        "crowdface_tick_ms",
        "speedup_mesa",
        "speedup_esper",
    )
) + ("peers_tick_vs_mesa_100k",)

BENCHMARKS: list[Bench] = [Bench(_NAMES, _peers)]
