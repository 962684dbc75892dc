"""IdleSystem: faces with no clip playing hop between same-label graph nodes."""

from __future__ import annotations

import esper
import numpy as np

from sim.motion.idle import IdleMotion, IdleState
from sim.tables import FaceState, FaceTable, anchors_of
from sim.tick import TickQueues

_IDLE = ("prev", "cur", "t", "interval", "reach", "written", "dirty")
_IDLE += ("last_rows", "last_w")  # what the last write wrote (a bake records it)
_IDLE += ("pose_prev", "pose_cur", "pose_w", "stale", "marked")  # writes not yet blended


class IdleSystem(esper.Processor):
    """Advance the idle motion of every face not playing a clip; decide which poses to
    rewrite.

    ``IdleMotion`` records each write's hop and weight and the landmarks are blended
    where they are read (``sim.face.play.PlayingPoses``); an idle motion that cannot
    defer (a test's stand-in) writes ``face.pose`` itself. Faces whose clip ended last
    tick (``queues.reanchored``) first come to rest on their new anchors.
    """

    READS = frozenset({"face.state", "face.anchor"} | {f"idle.{c}" for c in _IDLE})
    WRITES = frozenset(f"idle.{c}" for c in _IDLE)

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
            if isinstance(self.motion, IdleMotion) and tuple(f.regions) == tuple(self.motion.names):
                self.motion.set_node_array(self.idle, rows, anchors_of(f.anchor, rows))
            else:
                anchor = f.anchor
                nodes = {r: anchor[j][rows] for j, r in enumerate(f.regions)}
                self.motion.set_nodes(self.idle, rows, nodes)
        mask = f.state != FaceState.PLAYING
        if not mask.any():
            return
        self.motion.advance(self.idle, mask, dt, self.rng, anchor=f.anchor)
        if isinstance(self.motion, IdleMotion):
            self.motion.mark_poses(self.idle, mask)
        else:
            self.motion.write_poses(self.idle, f.pose, mask)
