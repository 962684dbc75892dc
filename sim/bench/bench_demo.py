"""``demo_s``: wall seconds of ``crowdface demo`` (the README's main job), cache warm.

Runs the command as a user does, in a subprocess with its own output folder, after
one warm-up run that fills the graph cache. The child may use every CPU of the
machine (the user's demo does: ffmpeg and llvmpipe run threads), not the one core
the other benchmarks are pinned to; ``detail`` says how many that was.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

from sim.bench.core import Bench, Record

TARGET_S = 10.0


def _all_cpus() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, range(os.cpu_count() or 1))


def _demo_once(out: str) -> float:
    env = {k: v for k, v in os.environ.items() if k != "CROWDFACE_BENCH_CHILD"}
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "sim", "demo", "--out", out],
        check=True,
        stdout=subprocess.DEVNULL,
        env=env,
        preexec_fn=_all_cpus,
    )
    return time.perf_counter() - t0


def _demo(quick: bool) -> list[Record]:
    with tempfile.TemporaryDirectory(prefix="crowdface-bench-demo-") as tmp:
        _demo_once(os.path.join(tmp, "warm"))
        times = [_demo_once(os.path.join(tmp, f"run{k}")) for k in range(1 if quick else 3)]
    value = sorted(times)[len(times) // 2]
    detail = {"runs_s": [round(t, 2) for t in times], "cpus": os.cpu_count(), "cache": "warm"}
    return [Record("demo_s", value, "s", TARGET_S, "lower", detail)]


BENCHMARKS: list[Bench] = [Bench(("demo_s",), _demo)]
