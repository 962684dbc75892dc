"""Benchmark of segmenting a long recording (``crowdface db segment``).

``segment_track_s``: seconds to segment a 10-minute 30 fps track (18,000 frames, 68
landmarks, the 20 py-feat AU columns) into episodes: AU activation, the actor's neutral,
episodes and labels, and the out-of-plane head rotation of every frame. Reading the CSV
is not timed (``detail.read_s`` says what reading the same track as CSV costs).
"""

from __future__ import annotations

import csv
import tempfile
import time
from pathlib import Path

import numpy as np

from sim.bench.core import Bench, Record, median_time

FRAMES = 18_000
PYFEAT_AUS = (1, 2, 4, 5, 6, 7, 9, 10, 11, 12, 14, 15, 17, 20, 23, 24, 25, 26, 28, 43)


def long_track(n: int, seed: int = 0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A generated recording: a built-in face, an expression every ~8 s, AU noise."""
    from sim.data.builtin import generate
    from sim.data.prototypes import PROTOTYPES

    rng = np.random.default_rng(seed)
    db = generate("builtin", seed)
    by_label = {s.label: s.frames.astype(np.float64) for s in db.sequences}
    labels = sorted(set(by_label) & set(PROTOTYPES))
    neutral = next(iter(by_label.values()))[0]
    frames = np.repeat(neutral[None], n, axis=0)
    col = {au: k for k, au in enumerate(PYFEAT_AUS)}
    aus = rng.uniform(0, 0.3, len(PYFEAT_AUS)) + 0.02 * rng.standard_normal((n, len(PYFEAT_AUS)))
    x = np.arange(n, dtype=np.float64)
    for onset in range(60, n - 120, 240):
        label = labels[rng.integers(len(labels))]
        curve = np.clip(1 - np.abs(x - onset - 30) / 30, 0, 1) * rng.uniform(0.5, 0.9)
        seq = by_label[label]
        frames += curve[:, None, None] * (seq[-1] - seq[0])
        for group in PROTOTYPES[label]:
            if group[0] in col:
                aus[:, col[group[0]]] += curve
    frames += 0.3 * rng.standard_normal(frames.shape)
    return frames, {f"AU{au:02d}": np.clip(aus[:, k], 0, 1) for au, k in col.items()}


def _segment(quick: bool) -> list[Record]:
    from sim.data.headpose import head_rotation
    from sim.data.segment import SegmentOptions, segment_arrays
    from sim.data.tracks_csv import read_tracks

    n = FRAMES // 10 if quick else FRAMES
    frames, columns = long_track(n)
    opts = SegmentOptions()

    def run():
        seg = segment_arrays(frames, columns, opts)
        head_rotation(frames, columns, seg.profile.calm)
        return seg

    repeat = 3 if quick else 5
    value, times = median_time(run, repeat=repeat, warmup=1)
    episodes = len(run().episodes)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "take.csv"
        names = [f"x_{i}" for i in range(68)] + [f"y_{i}" for i in range(68)] + list(columns)
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(names)
            body = np.concatenate(
                [frames[..., 0], frames[..., 1], np.stack(list(columns.values()), 1)], axis=1
            )
            w.writerows(np.round(body, 3).tolist())
        t0 = time.perf_counter()
        read_tracks(path)
        read_s = time.perf_counter() - t0
    return [
        Record(
            name="segment_track_s",
            value=value,
            unit="s",
            target=1.0 if not quick else None,
            better="lower",
            detail={
                "frames": n,
                "au_columns": len(columns),
                "episodes": episodes,
                "repeat": repeat,
                "times_s": [round(t, 4) for t in times],
                "read_s": round(read_s, 3),
            },
        )
    ]


BENCHMARKS: list[Bench] = [Bench(("segment_track_s",), _segment)]
