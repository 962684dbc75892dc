"""DecaySystem: moods back to personality along each mind map's curve; decay hints."""

from __future__ import annotations

import esper
import numpy as np

from sim.behaviour.decay import decay_mood
from sim.pools import HINT, IDLE, ActionTable, CrowdPools, Requests, TickQueues


class DecaySystem(esper.Processor):
    """One vectorised ``decay_mood`` over every decaying character (per-row curves).

    Every ``hint_interval`` of a decay, an idle face plays the representative action
    of its dominant emotion as a hint clip (no representative action: no hint).
    """

    def __init__(self, pools: CrowdPools, queues: TickQueues, actions: ActionTable) -> None:
        self.pools, self.queues, self.actions = pools, queues, actions

    def all_rows(self, dt: float) -> None:
        """Decay every row at once; rows at rest sit past their duration (mood = target)."""
        p = self.pools
        p.decay_elapsed[p.decaying] += dt
        decay_mood(
            p.decay_start,
            p.personality,
            np.where(p.decaying, p.decay_elapsed, np.inf),
            p.decay_duration,
            p.curve,
            out=p.mood,
        )

    def process(self, dt: float) -> None:
        p = self.pools
        active = np.nonzero(p.decaying)[0]
        if not len(active):
            return
        if 4 * len(active) > p.n:  # most rows decay: whole columns beat gathers
            self.all_rows(dt)
        else:
            p.decay_elapsed[active] += dt
            p.mood[active] = decay_mood(
                p.decay_start[active],
                p.personality[active],
                p.decay_elapsed[active],
                p.decay_duration[active],
                p.curve[active],
            )
        elapsed = p.decay_elapsed[active]
        over = elapsed >= p.decay_duration[active]
        done = active[over]
        if len(done):
            p.mood[done] = p.personality[done]
            p.decaying[done] = False
        due = active[~over & (elapsed >= p.next_hint[active])]
        if not len(due):
            return
        p.next_hint[due] += p.hint_interval[due]
        due = due[p.state[due] == IDLE]
        code = self.actions.representative[p.mindmap_id[due], np.argmax(p.mood[due], axis=1)]
        due, code = due[code >= 0], code[code >= 0]
        if len(due):
            self.queues.requests.append(Requests(due, HINT, self.actions.labels[code], code))
