"""Benchmark of the AU solver (``sim.rig.aus``).

``au_solve_frames_per_s``: frames per second of ``solve_weights`` on one face's
neutral-relative landmarks (what a crowd tick or a clip hands it: one neutral, many
frames), the per-face matrices built beforehand. Frames are the generator's AU fields
mixed at random (about a third of the AUs active, up to full intensity) on the mean
face at 250 px per face unit, with 0.4 px of tracker jitter.
"""

from __future__ import annotations

import numpy as np

from bench.core import Bench, Record, median_time

FRAMES = 20_000


def _solve(quick: bool) -> list[Record]:
    from sim.rig import aus
    from sim.rig import basis as rb

    rng = np.random.default_rng(0)
    neutral = rb.mean_face() * 250.0 + [320.0, 245.0]
    n = FRAMES // 4 if quick else FRAMES
    w = rng.random((1, n, rb.K)) * (rng.random((1, n, rb.K)) < 0.33)
    frames = aus.resynthesise(w, neutral[None]) + rng.normal(0.0, 0.4, (1, n, 68, 2))
    solver = aus.make_solver(neutral)
    disp = frames - neutral
    value, times = median_time(
        lambda: aus.solve_weights(disp, solver), repeat=5 if quick else 11, warmup=1
    )
    return [
        Record(
            name="au_solve_frames_per_s",
            value=n / value,
            unit="frames/s",
            target=100_000.0,
            better="higher",
            detail={
                "frames": n,
                "columns": rb.K,
                "sweeps": aus.SWEEPS,
                "times_s": [round(t, 4) for t in times],
            },
        )
    ]


BENCHMARKS: list[Bench] = [Bench(("au_solve_frames_per_s",), _solve)]
