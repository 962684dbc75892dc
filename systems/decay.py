"""DecaySystem: moods back to personality along each mind map's curve; decay hints."""

from __future__ import annotations

import esper

from sim.pools import HINT, IDLE, ActionTable, CrowdPools, Requests, TickQueues


class DecaySystem(esper.Processor):
    """Advance the crowd's ``DecayPool`` (``pools.decay``): one vectorised step.

    Every ``hint_interval`` of a decay, an idle face plays the representative action
    of its dominant emotion as a hint clip (no representative action: no hint; a face
    mid-clip skips that hint).
    """

    def __init__(self, pools: CrowdPools, queues: TickQueues, actions: ActionTable) -> None:
        self.pools, self.queues, self.actions = pools, queues, actions

    def process(self, dt: float) -> None:
        p = self.pools
        due = p.decay.advance(dt, p.mood, p.personality)
        due = due[p.state[due] == IDLE]
        if not len(due):
            return
        code = self.actions.representative[p.mindmap_id[due], p.mood[due].argmax(axis=1)]
        due, code = due[code >= 0], code[code >= 0]
        if len(due):
            self.queues.requests.append(Requests(due, HINT, self.actions.labels[code], code))
