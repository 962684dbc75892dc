"""DecaySystem: moods back to personality along each mind map's curve; decay hints."""

from __future__ import annotations

from collections.abc import Sequence

import esper
import numpy as np

from components import FaceTrack
from sim.behaviour.decay import decay_mood
from sim.pools import HINT, IDLE, CrowdPools, Request, TickQueues


class DecaySystem(esper.Processor):
    """Vectorised over every decaying character, one call per mind map.

    Every ``hint_interval`` of a decay, an idle face plays the representative action
    of its dominant emotion as a hint clip (mind maps without one give no hint).
    """

    def __init__(
        self,
        pools: CrowdPools,
        queues: TickQueues,
        mindmaps: Sequence,
        emotions: tuple[str, ...],
        tracks: Sequence[FaceTrack],
    ) -> None:
        self.pools, self.queues, self.mindmaps = pools, queues, list(mindmaps)
        self.emotions, self.tracks = emotions, tracks

    def process(self, dt: float) -> None:
        p = self.pools
        active = np.nonzero(p.decaying)[0]
        if not len(active):
            return
        p.decay_elapsed[active] += dt
        mids = p.mindmap_id[active]
        for mid in np.unique(mids).tolist():
            r = active[mids == mid]
            curve = self.mindmaps[mid].params.decay_curve
            p.mood[r] = decay_mood(
                p.decay_start[r], p.personality[r], p.decay_elapsed[r], p.decay_duration[r], curve
            )
        done = active[p.decay_elapsed[active] >= p.decay_duration[active]]
        if len(done):
            p.mood[done] = p.personality[done]
            p.decaying[done] = False
        due = active[p.decaying[active] & (p.decay_elapsed[active] >= p.next_hint[active])]
        for row in due.tolist():
            p.next_hint[row] += p.hint_interval[row]
            if p.state[row] != IDLE:
                continue
            mm = self.mindmaps[p.mindmap_id[row]]
            emotion = self.emotions[int(np.argmax(p.mood[row]))]
            name = mm.representative.get(emotion)
            if name is not None and name in mm.actions:
                self.queues.requests.append(Request(row, HINT, mm.actions[name].label, name))
