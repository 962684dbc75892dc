"""``demo_s``: wall seconds of ``crowdface demo`` (the README's main job), cache warm.

Runs the command as a user does, in a subprocess with its own output folder, after
one warm-up run that fills the graph cache. The child may use every CPU of the
machine (the user's demo does: the video is drawn by a process of its own beside the
simulation, ffmpeg and llvmpipe run threads), not the one core the other benchmarks
are pinned to; ``detail`` says how many that was, and the median run's stages from
its ``--json`` summary: ``sim_s`` (build and simulation, the video drawn beside it),
``video_wait_s`` (the video's frames left after the simulation, and the poster),
``draw_cpu_s`` and ``encode_cpu_s`` (CPU of the drawing process and of ffmpeg).
"""

from __future__ import annotations

import json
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


def _demo_once(out: str) -> tuple[float, dict]:
    env = {k: v for k, v in os.environ.items() if k != "CROWDFACE_BENCH_CHILD"}
    t0 = time.perf_counter()
    r = subprocess.run(
        [sys.executable, "-m", "sim", "demo", "--out", out, "--json"],
        check=True,
        stdout=subprocess.PIPE,
        env=env,
        preexec_fn=_all_cpus,
    )
    wall = time.perf_counter() - t0
    summary = json.loads(r.stdout)
    video = summary.get("video", {})
    stages = {
        "sim_s": summary.get("sim_seconds"),
        "video_wait_s": video.get("wait_s"),
        "draw_cpu_s": video.get("draw_cpu_s"),
        "encode_cpu_s": video.get("encode_cpu_s"),
    }
    return wall, stages


def _demo(quick: bool) -> list[Record]:
    with tempfile.TemporaryDirectory(prefix="crowdface-bench-demo-") as tmp:
        _demo_once(os.path.join(tmp, "warm"))
        runs = [_demo_once(os.path.join(tmp, f"run{k}")) for k in range(1 if quick else 3)]
    times = [wall for wall, _ in runs]
    median = sorted(range(len(runs)), key=lambda k: times[k])[len(runs) // 2]
    detail = {
        "runs_s": [round(t, 2) for t in times],
        "cpus": os.cpu_count(),
        "cache": "warm",
        "stages": runs[median][1],
    }
    return [Record("demo_s", times[median], "s", TARGET_S, "lower", detail)]


BENCHMARKS: list[Bench] = [Bench(("demo_s",), _demo)]
