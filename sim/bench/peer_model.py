"""The minimal mood + contagion model that ``crowdface bench --peers`` runs everywhere.

One definition, written three times (plain numpy here, textbook esper in
``peer_esper``, idiomatic Mesa 3 in ``peer_mesa``) so the frameworks can be timed
on the same work; ``tests/test_bench_peers.py`` checks that all three give the same
moods, tick for tick.

The model (N agents on a grid 1 m apart, E = 7 emotions, float64), each tick at
time ``now``:

1. perception: every agent that performed last tick, in row order, reaches every
   other agent within ``RADIUS`` that has not perceived anything for ``REFRACTORY``
   seconds and is not yet claimed this tick, if the hop count stays within
   ``MAX_HOPS``; the receiver gets the performer's stimulus with ``hop + 1``.
2. stimuli: perceived ones first, then the scripted ones of this tick (hop 0, no
   refractory). Each is eq. 4 in its blend form,
   ``mood = clip((1 - BETA) mood + BETA (ALPHA w + (1 - ALPHA) ptraits), 0, 1)`` with
   ``ptraits = (personality + context) / 2`` (eq. 3); the decay restarts from the new
   mood; if ``max(mood) >= PERFORM_AT`` the agent performs (perceived next tick) and
   marks itself perceived now.
3. decay: every decaying agent moves linearly from its restart mood back to its
   personality over ``DECAY_S``.

Scripted stimuli: ``RATE`` of the agents per second, drawn with one seeded
``np.random.Generator`` (``script``), as ``tick_ms_*`` does for the real world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

E = 7
RADIUS, REFRACTORY, MAX_HOPS = 1.6, 3.0, 2
ALPHA, BETA, PERFORM_AT, DECAY_S = 0.5, 0.5, 0.3, 4.0
TICK_RATE, RATE = 30.0, 0.01
CONTEXT = np.array([0.1, 0, 0, 0, 0, 0, 0], np.float64)
#: stimulus index -> weights over E: gift, insult, joke
WEIGHTS = np.array(
    [[0.8, 0, 0.1, 0, 0, 0, 0], [0, 0.3, 0, 0.7, 0, 0, 0.2], [0.6, 0, 0.4, 0, 0, 0, 0]],
    np.float64,
)


@dataclass(frozen=True, slots=True)
class Setup:
    """Initial state shared by every implementation: positions (N, 2), personality (N, E)."""

    positions: np.ndarray
    personality: np.ndarray

    @property
    def n(self) -> int:
        return len(self.positions)


def setup(n: int, seed: int = 0) -> Setup:
    side = int(np.ceil(np.sqrt(n)))
    k = np.arange(n)
    positions = np.stack([k % side, k // side], axis=1).astype(np.float64)
    personality = np.random.default_rng(seed).uniform(0.0, 0.4, (n, E))
    return Setup(positions, personality)


def script(n: int, ticks: int, seed: int = 1) -> list[tuple[np.ndarray, np.ndarray]]:
    """Scripted stimuli per tick: (rows (m,) int64, sorted, distinct; stimulus index (m,))."""
    rng = np.random.default_rng(seed)
    out, acc = [], 0.0
    for _ in range(ticks):
        acc += n * RATE / TICK_RATE
        m = int(acc)
        acc -= m
        rows = np.sort(rng.choice(n, m, replace=False))
        out.append((rows, rng.integers(0, len(WEIGHTS), m)))
    return out


class NumpyModel:
    """The model on columns: the reference, and what "plain numpy + cKDTree" costs."""

    def __init__(self, s: Setup) -> None:
        n = s.n
        self.tree = cKDTree(s.positions)
        self.positions = s.positions
        self.ptraits = (s.personality + CONTEXT) / 2.0
        self.personality = s.personality
        self.mood = s.personality.copy()
        self.start = self.mood.copy()
        self.elapsed = np.full(n, DECAY_S)
        self.last = np.full(n, -1e9)
        self.hop = np.zeros(n, np.int64)
        self.stim = np.zeros(n, np.int64)
        self.performers = np.zeros(0, np.int64)
        self.tick = 0

    def step(self, rows: np.ndarray, stims: np.ndarray) -> None:
        now = self.tick / TICK_RATE
        perf = self.performers  # sorted: row order
        perf = perf[self.hop[perf] + 1 <= MAX_HOPS]
        got = np.zeros(0, np.int64)
        if len(perf):
            near = self.tree.query_ball_point(self.positions[perf], RADIUS)
            lens = np.fromiter(map(len, near), np.int64, len(near))
            recv = np.concatenate([np.sort(np.asarray(i, np.int64)) for i in near])
            src = np.repeat(perf, lens)
            ok = (now - self.last[recv] >= REFRACTORY) & (recv != src)
            recv, src = recv[ok], src[ok]
            # first performer in row order claims a receiver
            got, first = np.unique(recv, return_index=True)
            src = src[first]
            self.last[got] = now
            self.hop[got] = self.hop[src] + 1
            self.stim[got] = self.stim[src]
        acted = [self._apply(got, now)]
        self.hop[rows] = 0
        self.stim[rows] = stims
        acted.append(self._apply(rows, now))
        self.performers = np.unique(np.concatenate(acted))
        self._decay()
        self.tick += 1

    def _apply(self, rows: np.ndarray, now: float) -> np.ndarray:
        w = WEIGHTS[self.stim[rows]]
        m = (1 - BETA) * self.mood[rows] + BETA * (ALPHA * w + (1 - ALPHA) * self.ptraits[rows])
        m = np.clip(m, 0.0, 1.0)
        self.mood[rows] = m
        self.start[rows] = m
        self.elapsed[rows] = 0.0
        acts = rows[m.max(axis=1) >= PERFORM_AT]
        self.last[acts] = now
        return acts

    def _decay(self) -> None:
        live = np.flatnonzero(self.elapsed < DECAY_S)
        e = self.elapsed[live] + 1.0 / TICK_RATE
        self.elapsed[live] = e
        f = np.minimum(e / DECAY_S, 1.0)[:, None]
        s = self.start[live]
        self.mood[live] = s + (self.personality[live] - s) * f

    def moods(self) -> np.ndarray:
        return self.mood
