"""Benchmarks of the mood model (paper sec. 6).

``mood_update_100k_ms``: one vectorised eq. 4 update (``form="blend"``) of 100k
characters' moods (E = 7, float32 pools, scalar parameters, in place with
``out=mood``); eq. 2 and 3 inputs are prepared beforehand. ``detail`` also gives
the same update with per-row parameters and with ``form="paper"``, and the whole
eq. 2 -> 3 -> 4 chain.

``mood_decay_100k_ms``: one ``decay_mood`` step of 100k decaying moods (E = 7,
sigmoid curve, per-row elapsed and duration).
"""

from __future__ import annotations

import numpy as np

from sim.bench.core import Bench, Record, median_time

N, E = 100_000, 7


def _pools(seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    keys = ("mood", "weights", "affect", "personality", "context")
    return {k: rng.random((N, E), dtype=np.float32) for k in keys}


def _ms(fn, quick: bool) -> tuple[float, list[float]]:
    value, times = median_time(fn, repeat=7 if quick else 31, warmup=3)
    return value * 1e3, [round(t * 1e3, 3) for t in times]


def _mood_update(quick: bool) -> list[Record]:
    from sim.behaviour.mood import ptraits, stimulus_vector, update_mood

    p = _pools()
    mood = p["mood"]
    stim = stimulus_vector(p["weights"], p["affect"], 0.3)
    traits = ptraits(p["personality"], p["context"])
    rng = np.random.default_rng(1)
    alpha, beta = rng.random(N, dtype=np.float32), rng.random(N, dtype=np.float32)

    value, times = _ms(
        lambda: update_mood(mood, stim, traits, alpha=0.5, beta=0.5, out=mood), quick
    )
    per_row, _ = _ms(
        lambda: update_mood(mood, stim, traits, alpha=alpha, beta=beta, out=mood), quick
    )
    paper, _ = _ms(
        lambda: update_mood(mood, stim, traits, alpha=0.5, beta=0.5, form="paper", out=mood),
        quick,
    )

    def chain() -> None:
        s = stimulus_vector(p["weights"], p["affect"], 0.3)
        t = ptraits(p["personality"], p["context"])
        update_mood(mood, s, t, alpha=0.5, beta=0.5, out=mood)

    whole, _ = _ms(chain, quick)
    return [
        Record(
            name="mood_update_100k_ms",
            value=value,
            unit="ms",
            target=5.0,
            better="lower",
            detail={
                "characters": N,
                "emotions": E,
                "dtype": "float32",
                "form": "blend",
                "times_ms": times,
                "per_row_params_ms": round(per_row, 3),
                "paper_form_ms": round(paper, 3),
                "eq2_eq3_eq4_ms": round(whole, 3),
            },
        )
    ]


def _decay(quick: bool) -> list[Record]:
    from sim.behaviour.decay import decay_mood

    p = _pools(2)
    rng = np.random.default_rng(3)
    duration = rng.uniform(2.0, 8.0, N)
    elapsed = rng.uniform(0.0, 8.0, N)
    out = np.empty_like(p["mood"])
    value, times = _ms(
        lambda: decay_mood(p["mood"], p["personality"], elapsed, duration, "sigmoid", out=out),
        quick,
    )
    return [
        Record(
            name="mood_decay_100k_ms",
            value=value,
            unit="ms",
            target=10.0,
            better="lower",
            detail={"characters": N, "emotions": E, "curve": "sigmoid", "times_ms": times},
        )
    ]


BENCHMARKS: list[Bench] = [
    Bench(("mood_update_100k_ms",), _mood_update),
    Bench(("mood_decay_100k_ms",), _decay),
]
