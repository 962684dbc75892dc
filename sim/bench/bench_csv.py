"""Memory of streaming a big tracker CSV: ``csv_load_peak_mb_1m_rows``.

A 1,000,000-row OpenFace 2 style file (frame, face_id, timestamp, confidence, success
and the 136 landmark columns; about 1 GB) is written to a temporary folder, then read
by ``sim.data.tracks_csv.read_tracks`` in a fresh Python process whose peak resident
memory (``ru_maxrss``, interpreter and numpy included) is the record. ``--quick``
reads 200,000 rows and says so in ``detail``. Writing the file is not measured.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from sim.bench.core import Bench, Record

ROWS = 1_000_000
QUICK_ROWS = 200_000
_CHILD = """
import resource, sys
from sim.data.tracks_csv import read_tracks
tracks = read_tracks(sys.argv[1])
frames = sum(t.frames.shape[0] for t in tracks)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, frames)
"""


def write_openface_csv_rows(path: Path, rows: int, seed: int = 0, block: int = 50_000) -> None:
    """An OpenFace 2 style CSV of ``rows`` frames of one face (landmarks near a face)."""
    rng = np.random.default_rng(seed)
    xs = [f"x_{i}" for i in range(68)]
    ys = [f"y_{i}" for i in range(68)]
    header = ["frame", "face_id", "timestamp", "confidence", "success", *xs, *ys]
    base = np.concatenate([rng.uniform(200, 440, 68), rng.uniform(150, 380, 68)])
    with open(path, "w", encoding="ascii") as fh:
        fh.write(", ".join(header) + "\n")
        for start in range(0, rows, block):
            n = min(block, rows - start)
            frame = np.arange(start + 1, start + n + 1, dtype=np.float64)
            meta = np.column_stack([frame, np.zeros(n), frame / 30.0, np.full(n, 0.98), np.ones(n)])
            xy = base + rng.normal(0, 0.5, (n, 136))
            np.savetxt(
                fh,
                np.column_stack([meta, xy]),
                fmt=["%d", "%d", "%.3f", "%.2f", "%d"] + ["%.3f"] * 136,
                delimiter=", ",
            )


def _csv_peak(quick: bool) -> list[Record]:
    rows = QUICK_ROWS if quick else ROWS
    with tempfile.TemporaryDirectory(prefix="crowdface-bench-csv-") as tmp:
        path = Path(tmp) / "openface.csv"
        write_openface_csv_rows(path, rows)
        size = path.stat().st_size
        t0 = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-c", _CHILD, str(path)],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split()
        seconds = time.perf_counter() - t0
    peak_mb, frames = float(out[0]), int(out[1])
    return [
        Record(
            name="csv_load_peak_mb_1m_rows",
            value=round(peak_mb, 1),
            unit="MB",
            target=2000.0,
            better="lower",
            detail={
                "rows": rows,
                "quick": quick,
                "file_mb": round(size / 2**20, 1),
                "frames_kept": frames,
                "kept_landmarks_mb": round(frames * 136 * 4 / 2**20, 1),
                "load_s": round(seconds, 2),
            },
        )
    ]


BENCHMARKS: list[Bench] = [Bench(("csv_load_peak_mb_1m_rows",), _csv_peak)]
