"""IdleSystem: faces with no clip playing hop between same-label graph nodes."""

from __future__ import annotations

import esper
import numpy as np

from sim.motion.idle import IdleMotion, IdleState
from sim.tables import FaceState, FaceTable
from sim.tick import TickQueues

_IDLE = ("prev", "cur", "t", "interval", "base", "delta", "reach", "written", "dirty")
_IDLE += ("last_rows", "last_w")  # what the last write wrote (a bake records it)


class IdleSystem(esper.Processor):
    """Advance the idle motion of every face not playing a clip; write their poses.

    Faces whose clip ended last tick (``queues.reanchored``) first come to rest on
    their new anchors.
    """

    READS = frozenset({"face.state", "face.anchor", "face.pose"} | {f"idle.{c}" for c in _IDLE})
    WRITES = frozenset({"face.pose"} | {f"idle.{c}" for c in _IDLE})

    def __init__(
        self,
        face: FaceTable,
        idle: IdleState,
        motion: IdleMotion,
        queues: TickQueues,
        rng: np.random.Generator,
    ) -> None:
        self.face, self.idle, self.motion, self.queues, self.rng = face, idle, motion, queues, rng

    def process(self, dt: float) -> None:
        f, q = self.face, self.queues
        if q.reanchored:
            rows, q.reanchored = np.concatenate(q.reanchored), []
            anchor = f.anchor
            nodes = {r: anchor[j, rows] for j, r in enumerate(f.regions)}
            self.motion.set_nodes(self.idle, rows, nodes)
        mask = f.state != FaceState.PLAYING
        if not mask.any():
            return
        self.motion.advance(self.idle, mask, dt, self.rng, anchor=f.anchor)
        self.motion.write_poses(self.idle, f.pose, mask)
