"""PlaybackSystem: advance clip cursors; write the crowd pose array in one gather."""

from __future__ import annotations

from collections.abc import Sequence

import esper
import numpy as np

from components import FaceTrack
from sim.pools import (
    ACTION,
    HOLDING,
    IDLE,
    NEUTRAL,
    PLAYING,
    CrowdPools,
    FrameStore,
    Request,
    TickQueues,
)
from sim.scene.schema import FaceSettings
from systems.idle import IdleLink


class PlaybackSystem(esper.Processor):
    """Poses of playing faces are ``frames[offset + cursor]`` (one fancy-indexed gather).

    A finished action or hint clip holds its peak for ``face.hold`` (idle motion keeps
    it alive), plays the next action of its ``then:`` chain if any, then returns to
    neutral; a finished return leaves the face idle.
    """

    def __init__(
        self,
        pools: CrowdPools,
        store: FrameStore,
        queues: TickQueues,
        face: FaceSettings,
        fps: float,
        mindmaps: Sequence,
        tracks: Sequence[FaceTrack],
        idle: IdleLink | None,
    ) -> None:
        self.pools, self.store, self.queues, self.face = pools, store, queues, face
        self.fps, self.mindmaps, self.tracks, self.idle = fps, list(mindmaps), tracks, idle

    def process(self, dt: float) -> None:
        p, st = self.pools, self.store
        # faces that reach their peak this tick start holding next tick
        holding = np.nonzero((p.state == HOLDING) & np.isfinite(p.hold_left))[0]
        playing = np.nonzero(p.state == PLAYING)[0]
        if len(playing):
            cid = p.clip_id[playing]
            p.cursor[playing] += self.fps * dt
            last = st.lengths[cid].astype(np.int64) - 1
            frame = np.minimum(p.cursor[playing].astype(np.int64), last)
            p.pose[playing] = st.frames[st.offsets[cid] + frame]
            for row in playing[frame >= last].tolist():
                self.finish(row)
        if len(holding):
            p.hold_left[holding] -= dt
            for row in holding[p.hold_left[holding] <= 0].tolist():
                p.hold_left[row] = np.inf  # asked once; the request waits in synthesis
                self.queues.requests.append(Request(row, NEUTRAL, "neutral"))

    def finish(self, row: int) -> None:
        p, track = self.pools, self.tracks[row]
        clip = self.store.clips[p.clip_id[row]]
        for r, n in clip.end_nodes.items():
            p.nodes[r][row] = n
        if self.idle is not None:
            self.idle.set_nodes(row, clip.end_nodes)
        if p.kind[row] == NEUTRAL:
            p.state[row] = IDLE
            track.action = track.label = None
            return
        p.state[row] = HOLDING
        if p.kind[row] == ACTION and track.chain:
            name = track.chain.pop(0)
            action = self.mindmaps[p.mindmap_id[row]].actions[name]
            p.hold_left[row] = np.inf
            self.queues.requests.append(Request(row, ACTION, action.label, name))
            self.queues.performed.append((row, name))
            return
        p.hold_left[row] = self.face.hold if p.kind[row] == ACTION else 0.5 * self.face.hold
