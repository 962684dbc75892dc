"""EventSystem: scripted events due at this tick -> the stimulus queue."""

from __future__ import annotations

import esper
import numpy as np

from sim.scene.schema import EventSpec
from sim.tick import Clock, StimulusBatch, TickQueues


class EventSystem(esper.Processor):
    """Fire each scene event at the first tick whose time reaches its ``at``.

    Parameters
    ----------
    events : scene events sorted by time.
    targets : per event, the rows it reaches (int64 arrays, sorted).
    sources : per event, the source row or -1.
    """

    READS: frozenset[str] = frozenset()
    WRITES: frozenset[str] = frozenset()

    def __init__(
        self,
        events: list[EventSpec],
        targets: list[np.ndarray],
        sources: list[int],
        clock: Clock,
        queues: TickQueues,
    ) -> None:
        self.events, self.targets, self.sources = events, targets, sources
        self.clock, self.queues = clock, queues
        self.next = 0

    def process(self, dt: float) -> None:
        now = self.clock.time + 1e-9
        while self.next < len(self.events) and self.events[self.next].at <= now:
            ev = self.events[self.next]
            src = self.sources[self.next]
            weights = ev.weights if ev.world else None
            origin = ev.target.center if ev.world else None
            rows = self.targets[self.next]
            rows = rows[rows != src]
            k = len(rows)
            zeros = np.zeros(k, np.int64)
            self.queues.stimuli.append(
                StimulusBatch(rows, [ev.stimulus], zeros, zeros + src, zeros, weights, origin)
            )
            self.next += 1
