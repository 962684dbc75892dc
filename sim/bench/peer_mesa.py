"""The peer model (``sim.bench.peer_model``) written idiomatically in Mesa 3.

A ``mesa.Model`` with one ``mesa.Agent`` per character on a ``ContinuousSpace``;
``model.step`` runs the phases through ``self.agents.do(...)`` (agent creation
order, which is row order) and neighbours come from ``space.get_neighbors``. Mesa
is the optional ``[bench]`` extra: ``import sim.bench.peer_mesa`` fails without it.
"""

from __future__ import annotations

import mesa
import numpy as np
from mesa.space import ContinuousSpace

from sim.bench.peer_model import (
    ALPHA,
    BETA,
    CONTEXT,
    DECAY_S,
    MAX_HOPS,
    PERFORM_AT,
    RADIUS,
    REFRACTORY,
    TICK_RATE,
    WEIGHTS,
    Setup,
)


class Villager(mesa.Agent):
    def __init__(self, model: PeerModel, personality: np.ndarray) -> None:
        super().__init__(model)
        self.personality = personality
        self.ptraits = (personality + CONTEXT) / 2.0
        self.mood = personality.copy()
        self.start = personality.copy()
        self.elapsed = DECAY_S
        self.last = -1e9
        self.hop = 0
        self.stim = 0
        self.performed = self.performs = False
        self.inbox: list[tuple[int, int]] | None = None

    def begin(self) -> None:
        self.performed, self.performs = self.performs, False

    def perceive(self) -> None:
        if not self.performed or self.hop + 1 > MAX_HOPS:
            return
        now = self.model.now
        for other in self.model.space.get_neighbors(self.pos, RADIUS, include_center=True):
            if other is self or other.inbox is not None or now - other.last < REFRACTORY:
                continue
            other.last = now
            other.inbox = [(self.stim, self.hop + 1)]

    def react(self) -> None:
        if self.inbox is None:
            return
        for stim, hop in self.inbox:
            self.stim, self.hop = stim, hop
            w = WEIGHTS[stim]
            m = (1 - BETA) * self.mood + BETA * (ALPHA * w + (1 - ALPHA) * self.ptraits)
            m = np.clip(m, 0.0, 1.0)
            self.mood, self.start, self.elapsed = m, m, 0.0
            if m.max() >= PERFORM_AT:
                self.performs = True
                self.last = self.model.now
        self.inbox = None

    def decay(self) -> None:
        if self.elapsed < DECAY_S:
            self.elapsed = self.elapsed + 1.0 / TICK_RATE
            f = min(self.elapsed / DECAY_S, 1.0)
            self.mood = self.start + (self.personality - self.start) * f


class PeerModel(mesa.Model):
    def __init__(self, s: Setup, seed: int = 0) -> None:
        super().__init__(seed=seed)
        hi = s.positions.max(axis=0) + 1.0
        self.space = ContinuousSpace(float(hi[0]), float(hi[1]), torus=False)
        self.villagers = []
        for pos, p in zip(s.positions, s.personality, strict=True):
            a = Villager(self, p)
            self.space.place_agent(a, (float(pos[0]), float(pos[1])))
            self.villagers.append(a)
        self.ticks = 0
        self.now = 0.0
        self.scripted: list[tuple[int, int]] = []

    def step(self) -> None:
        self.now = self.ticks / TICK_RATE
        self.agents.do("begin")
        self.agents.do("perceive")
        for row, stim in self.scripted:
            a = self.villagers[row]
            a.inbox = (a.inbox or []) + [(stim, 0)]
        self.agents.do("react")
        self.agents.do("decay")
        self.ticks += 1


class MesaModel:
    """Steps a ``PeerModel`` with the shared script."""

    def __init__(self, s: Setup) -> None:
        self.model = PeerModel(s)

    def step(self, rows: np.ndarray, stims: np.ndarray) -> None:
        self.model.scripted = list(zip(rows.tolist(), stims.tolist(), strict=True))
        self.model.step()

    def moods(self) -> np.ndarray:
        return np.stack([a.mood for a in self.model.villagers])
