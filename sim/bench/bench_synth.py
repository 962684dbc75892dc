"""Synthesis speed: one clip (all five regions, variation and smoothing on) and idle ticks."""

from __future__ import annotations

import os
import tempfile
import time

import numpy as np

from sim.bench.core import Bench, Record, median_time

LABELS7 = ("anger", "contempt", "disgust", "fear", "happiness", "sadness", "surprise")


def _graphs(spec: str):
    from sim.motion.cache import graphs_for

    if "CROWDFACE_CACHE" not in os.environ:  # keep a benchmark from filling ~/.cache
        os.environ["CROWDFACE_CACHE"] = os.path.join(tempfile.gettempdir(), "crowdface-bench")
    return graphs_for(spec, compression=0.9, seed=0)


def bench_synth(quick: bool) -> list[Record]:
    from sim.motion.synth import Synthesizer

    spec = "builtin" if quick else "builtin:ckplus"
    synth = Synthesizer(_graphs(spec))
    rng = np.random.default_rng(0)
    batch = 70 if quick else 700  # clips per timed run, every label in turn
    labels = [LABELS7[i % 7] for i in range(batch)]

    def run() -> None:
        for lab in labels:
            synth.clip(lab, rng)

    med, _ = median_time(run, repeat=3 if quick else 7, warmup=1)
    per = med / batch
    from sim.motion.onset_fit import QUICK_STEPS

    detail = {"graphs": spec, "compression": 0.9, "variation": True, "smoothing": True}
    # what a new base's sigmoid fit runs (sim.motion.onset_fit)
    detail["onset_fit"] = f"grid + {QUICK_STEPS} Gauss-Newton steps"
    # synth_clip_ms asks from the neutral source only, so after the warm-up every
    # clip's deterministic base (walk, timing, Savitzky-Golay + sigmoid fit) is a cache
    # hit and only variation runs. Two more records say what the crowd also pays:
    # a base built for every clip (a start the cache has not seen, e.g. an idle hop;
    # ``cache_clear`` also forgets the smoothed regions), and chains where each clip
    # starts at the last one's varied end nodes (regions smoothed before are reused).
    few = labels[: batch // 10]

    def cold() -> None:
        for lab in few:
            synth.cache_clear()
            synth.clip(lab, rng)

    med_cold, _ = median_time(cold, repeat=3 if quick else 7, warmup=1)
    end = synth.clip("fear", rng).end_nodes

    def chain() -> None:
        nonlocal end
        for lab in labels:
            end = synth.clip(lab, rng, start=end).end_nodes

    med_chain, _ = median_time(chain, repeat=3 if quick else 7, warmup=1)
    return [
        Record(
            "synth_clip_ms",
            per * 1e3,
            "ms",
            target=0.2,  # issue 15 (was issue 3's 1 ms)
            detail={**detail, "start": "neutral source", "base": "cached"},
        ),
        Record("synth_clips_per_s", 1.0 / per, "clips/s", better="higher", detail=detail),
        Record(
            "synth_clip_cold_ms",
            med_cold / len(few) * 1e3,
            "ms",
            target=1.0,  # issue 15
            detail={**detail, "start": "neutral source", "base": "rebuilt every clip"},
        ),
        Record(
            "synth_chain_ms",
            med_chain / batch * 1e3,
            "ms",
            detail={**detail, "start": "the previous clip's end nodes", "base": "LRU cache"},
        ),
    ]


def bench_idle(quick: bool) -> list[Record]:
    from sim.motion.idle import IdleMotion

    graphs = _graphs("builtin")
    n = 10_000
    motion = IdleMotion(graphs, hop_interval_s=1.5, hold_s=0.6, fps=60.0)
    rng = np.random.default_rng(0)
    state = motion.start({r: np.zeros(n, np.int64) for r in graphs.regions}, rng)
    anchor = np.zeros((len(graphs.regions), n), np.int64)
    out = np.repeat(graphs.neutral[None], n, axis=0)
    mask = np.ones(n, dtype=bool)
    for _ in range(120):  # reach the steady mix of moving and holding faces
        motion.advance(state, mask, 1 / 60, rng, anchor=anchor)
        motion.write_poses(state, out, mask)
    times = []
    for _ in range(60 if quick else 300):
        t0 = time.perf_counter()
        motion.advance(state, mask, 1 / 60, rng, anchor=anchor)
        motion.write_poses(state, out, mask)
        times.append(time.perf_counter() - t0)
    detail = {"characters": n, "hop_interval_s": 1.5, "hold_s": 0.6, "tick_hz": 60}
    return [
        Record("idle_tick_ms_10k", float(np.median(times)) * 1e3, "ms", target=2.0, detail=detail)
    ]


BENCHMARKS: list[Bench] = [
    Bench(
        ("synth_clip_ms", "synth_clips_per_s", "synth_clip_cold_ms", "synth_chain_ms"),
        bench_synth,
    ),
    Bench(("idle_tick_ms_10k",), bench_idle),
]
