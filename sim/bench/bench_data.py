"""Benchmarks of the motion database: preparation (paper sec. 4).

``prepare_ckplus_s``: seconds to prepare the CK+-sized built-in database (593
sequences) with the defaults (head motion removal, per-region Procrustes, sigmoid
cleaning, reversed copies). Generating the database is not timed.
"""

from __future__ import annotations

from sim.bench.core import Bench, Record, median_time


def _prepare_ckplus(quick: bool) -> list[Record]:
    from sim.data.builtin import generate
    from sim.data.prepare import prepare

    db = generate("ckplus", seed=0)
    repeat = 2 if quick else 5
    value, times = median_time(lambda: prepare(db), repeat=repeat, warmup=1)
    align, _ = median_time(lambda: prepare(db, clean=False), repeat=repeat, warmup=0)
    return [
        Record(
            name="prepare_ckplus_s",
            value=value,
            unit="s",
            target=5.0,
            better="lower",
            detail={
                "db": "builtin:ckplus",
                "sequences": len(db),
                "frames": db.n_frames,
                "repeat": repeat,
                "times_s": [round(t, 4) for t in times],
                "without_cleaning_s": round(align, 4),
            },
        )
    ]


BENCHMARKS: list[Bench] = [Bench(("prepare_ckplus_s",), _prepare_ckplus)]
