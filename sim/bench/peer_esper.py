"""The peer model (``sim.bench.peer_model``) in textbook esper: one Processor iterating entities.

Components are plain dataclasses, one entity per agent, and a single
``MoodContagionProcessor`` walks the entities each tick, as esper's examples do.
Neighbours come from a ``cKDTree`` over the (static) positions, so the comparison
times the ECS pattern, not a naive neighbour search.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import esper
import numpy as np
from scipy.spatial import cKDTree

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

_worlds = itertools.count(1)


@dataclass(slots=True)
class Position:
    x: float
    y: float


@dataclass(slots=True)
class Mood:
    values: np.ndarray  # (E,)
    start: np.ndarray  # (E,) where the decay began
    elapsed: float


@dataclass(slots=True)
class Personality:
    values: np.ndarray  # (E,)
    ptraits: np.ndarray  # (E,) eq. 3


@dataclass(slots=True)
class Contagion:
    last: float = -1e9
    hop: int = 0
    stim: int = 0
    performed: bool = False  # last tick
    performs: bool = False  # this tick
    inbox: list | None = None  # (stimulus, hop) received this tick


class MoodContagionProcessor(esper.Processor):
    def __init__(self, tree: cKDTree, entities: list[int]) -> None:
        self.tree, self.entities = tree, entities
        self.scripted: list[tuple[int, int]] = []  # (entity, stimulus) for this tick
        self.tick = 0

    def process(self, dt: float) -> None:
        now = self.tick / TICK_RATE
        performers = []
        for ent, (pos, c) in esper.get_components(Position, Contagion):
            c.performed, c.performs = c.performs, False
            if c.performed and c.hop + 1 <= MAX_HOPS:
                performers.append((ent, pos))
        performers.sort(key=lambda item: item[0])  # row order, not esper's set order
        for ent, pos in performers:
            src = esper.component_for_entity(ent, Contagion)
            for i in sorted(self.tree.query_ball_point((pos.x, pos.y), RADIUS)):
                other = self.entities[i]
                c = esper.component_for_entity(other, Contagion)
                if other == ent or c.inbox is not None or now - c.last < REFRACTORY:
                    continue
                c.last = now
                c.inbox = [(src.stim, src.hop + 1)]
        for ent, stim in self.scripted:
            c = esper.component_for_entity(ent, Contagion)
            c.inbox = (c.inbox or []) + [(stim, 0)]
        for _ent, (mood, pers, c) in esper.get_components(Mood, Personality, Contagion):
            if c.inbox is not None:
                for stim, hop in c.inbox:
                    c.stim, c.hop = stim, hop
                    w = WEIGHTS[stim]
                    m = (1 - BETA) * mood.values + BETA * (ALPHA * w + (1 - ALPHA) * pers.ptraits)
                    m = np.clip(m, 0.0, 1.0)
                    mood.values, mood.start, mood.elapsed = m, m, 0.0
                    if m.max() >= PERFORM_AT:
                        c.performs = True
                        c.last = now
                c.inbox = None
            if mood.elapsed < DECAY_S:
                mood.elapsed = mood.elapsed + dt
                f = min(mood.elapsed / DECAY_S, 1.0)
                mood.values = mood.start + (pers.values - mood.start) * f
        self.tick += 1


class EsperModel:
    """Builds the esper world of a ``Setup`` and steps it with the shared script."""

    def __init__(self, s: Setup) -> None:
        self.ctx = f"peer-esper-{next(_worlds)}"
        previous = esper.current_world
        esper.switch_world(self.ctx)
        self.entities = [
            esper.create_entity(
                Position(float(x), float(y)),
                Mood(p.copy(), p.copy(), DECAY_S),
                Personality(p, (p + CONTEXT) / 2.0),
                Contagion(),
            )
            for (x, y), p in zip(s.positions.tolist(), s.personality, strict=True)
        ]
        self.proc = MoodContagionProcessor(cKDTree(s.positions), self.entities)
        esper.add_processor(self.proc)
        esper.switch_world(previous)

    def step(self, rows: np.ndarray, stims: np.ndarray) -> None:
        previous = esper.current_world
        esper.switch_world(self.ctx)
        ents = self.entities
        self.proc.scripted = [
            (ents[r], s) for r, s in zip(rows.tolist(), stims.tolist(), strict=True)
        ]
        esper.process(1.0 / TICK_RATE)
        esper.switch_world(previous)

    def moods(self) -> np.ndarray:
        previous = esper.current_world
        esper.switch_world(self.ctx)
        out = np.stack([esper.component_for_entity(e, Mood).values for e in self.entities])
        esper.switch_world(previous)
        return out

    def close(self) -> None:
        if esper.current_world == self.ctx:
            esper.switch_world("default")
        esper.delete_world(self.ctx)
