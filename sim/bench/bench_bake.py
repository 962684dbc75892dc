"""Benchmarks of ``crowdface bake`` (scenes/crowd10k.yaml: 10,000 characters).

``bake_frames_per_s_1w`` / ``bake_frames_per_s_2w``: face frames per second the face
pass writes to the Zarr store with a LocalCluster of 1 and 2 worker processes (one
thread each, each pinned to its own core), median of repeated passes over the same
behaviour pass (every chunk's checksum is cleared before a pass, so every chunk is
recomputed and rewritten), 1- and 2-worker passes alternating. The behaviour pass
(one process) is timed once, in ``detail``. ``bake_bytes_per_frame``: bytes of the
whole store (landmarks, moods, schedule, keyframes, checksums) per face frame at
float32; target 1.1 x the raw 68 x 2 float32 landmarks (544 B).
"""

from __future__ import annotations

import logging
import os
import statistics
import tempfile
import time
from pathlib import Path

from sim.bench.core import Bench, Record

SCENE = "crowd10k.yaml"  # a shipped scene
RAW_BYTES = 68 * 2 * 4


def _cluster(n: int):
    from distributed import Client, LocalCluster

    cluster = LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
        silence_logs=logging.ERROR,
    )  # fmt: skip
    client = Client(cluster)
    cpus = list(range(os.cpu_count() or 1))
    for i, addr in enumerate(sorted(client.scheduler_info()["workers"])):
        core = {cpus[i % len(cpus)]}
        client.run(os.sched_setaffinity, 0, core, workers=[addr])
    return client, cluster


def _pass(path: str, digest: str, layout, client) -> float:
    import zarr

    from sim.bake.runner import _face_pass

    zarr.open_group(path, mode="r+")["chunk_checksum"][...] = 0  # every chunk is redone
    t0 = time.perf_counter()
    _face_pass(path, digest, layout, client, None)
    return time.perf_counter() - t0


def bench_bake(quick: bool) -> list[Record]:
    from sim.bake.runner import BakeOptions, _behaviour
    from sim.scene import load_scene
    from sim.scene.shipped import shipped_scene

    seconds, repeat = (1.0, 1) if quick else (2.0, 3)
    with tempfile.TemporaryDirectory(prefix="crowdface-bench-bake-") as tmp:
        out = Path(tmp) / "crowd10k.zarr"
        path = shipped_scene(SCENE)
        opt = BakeOptions(str(path), str(out), seconds=seconds, workers=0)
        t0 = time.perf_counter()
        group, layout, _ = _behaviour(load_scene(path), opt, out)
        behaviour_s = time.perf_counter() - t0
        digest = group.attrs["digest"]
        frames = layout.ticks * layout.chars
        # both clusters up at once, passes alternating: a load that comes and goes on a
        # shared machine falls on both figures alike
        (c1, k1), (c2, k2) = _cluster(1), _cluster(2)
        try:
            one, two = [], []
            for i in range(repeat + 1):  # the first round warms the workers up
                t1 = _pass(str(out), digest, layout, c1)
                t2 = _pass(str(out), digest, layout, c2)
                if i:
                    one.append(t1)
                    two.append(t2)
        finally:
            for c in (c1, c2, k1, k2):
                c.close()
        size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
        land = sum(f.stat().st_size for f in (out / "landmarks").rglob("*") if f.is_file())
    fps1, fps2 = frames / statistics.median(one), frames / statistics.median(two)
    detail = {
        "characters": layout.chars, "ticks": layout.ticks, "frames": frames,
        "chunk": [layout.chunk_chars, layout.chunk_ticks], "behaviour_s": round(behaviour_s, 2),
    }  # fmt: skip
    return [
        Record("bake_frames_per_s_1w", fps1, "frames/s", better="higher",
               detail={**detail, "pass_s": [round(t, 2) for t in one]}),
        Record("bake_frames_per_s_2w", fps2, "frames/s", better="higher",
               detail={**detail, "pass_s": [round(t, 2) for t in two],
                       "ratio_2w_1w": round(fps2 / fps1, 2), "ratio_target": 1.6}),
        Record("bake_bytes_per_frame", size / frames, "B", target=1.1 * RAW_BYTES,
               detail={"landmarks_per_frame": round(land / frames, 1), "raw": RAW_BYTES,
                       "store_bytes": size}),
    ]  # fmt: skip


BENCHMARKS = [
    Bench(("bake_frames_per_s_1w", "bake_frames_per_s_2w", "bake_bytes_per_frame"), bench_bake)
]
