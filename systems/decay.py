"""DecaySystem: moods back to personality along each mind map's curve; decay hints."""

from __future__ import annotations

import esper
import numpy as np

from sim.actions import ActionTable
from sim.behaviour.decay import DecayPool
from sim.tables import ClipKind, FaceState, FaceTable, MoodTable, PlacementTable
from sim.tick import Clock, Requests, TickQueues

# (an enum's class attribute costs a lookup through its metaclass, each tick)
_IDLE, _HINT = FaceState.IDLE, ClipKind.HINT

# ``_elapsed``: the pool's stored elapsed times (``DecayPool.elapsed`` reads them up to date)
_DECAY = ("start", "_elapsed", "duration", "hint_interval", "hints", "curve", "active")


class DecaySystem(esper.Processor):
    """Restart the decay of moods a stimulus moved, then advance every decay one step.

    Decay restarts from the mood a stimulus left this tick, with a lag of one tick so
    this tick keeps that mood. Every ``hint_interval`` of a decay, an idle face plays
    the representative action of its dominant emotion as a hint clip (no
    representative action: no hint; a face mid-clip skips that hint).
    """

    READS = frozenset(
        {"placement.mindmap_id", "mood.mood", "mood.personality", "face.state"}
        | {f"decay.{c}" for c in _DECAY}
    )
    WRITES = frozenset({"mood.mood"} | {f"decay.{c}" for c in ("start", "_elapsed", "active")})

    def __init__(
        self,
        placement: PlacementTable,
        mood: MoodTable,
        decay: DecayPool,
        face: FaceTable,
        clock: Clock,
        queues: TickQueues,
        actions: ActionTable,
    ) -> None:
        self.placement, self.mood, self.decay, self.face = placement, mood, decay, face
        self.clock, self.queues, self.actions = clock, queues, actions

    def process(self, dt: float) -> None:
        m, q = self.mood, self.queues
        if q.restarted:
            rows = q.restarted[0] if len(q.restarted) == 1 else np.concatenate(q.restarted)
            q.restarted = []
            self.decay.restart(rows, m.mood, lag=self.clock.dt)
        due = self.decay.advance(dt, m.mood, m.personality)
        if not len(due):
            return
        due = due[self.face.state.take(due) == _IDLE]
        if not len(due):
            return
        mids = self.placement.mindmap_id.take(due)
        code = self.actions.representative[mids, m.mood.take(due, axis=0).argmax(axis=1)]
        due, code = due[code >= 0], code[code >= 0]
        if len(due):
            q.requests.append(Requests(due, _HINT, self.actions.labels.take(code), code))
