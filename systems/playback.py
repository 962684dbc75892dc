"""PlaybackSystem: advance clip cursors; write the crowd pose array in one gather."""

from __future__ import annotations

from collections.abc import Sequence

import esper
import numpy as np

from components import FaceTrack
from sim.pools import (
    ACTION,
    BLEND_FRAMES,
    HINT,
    HOLDING,
    IDLE,
    NEUTRAL,
    PLAYING,
    ActionTable,
    CrowdPools,
    FrameStore,
    Requests,
    TickQueues,
)
from sim.scene.schema import FaceSettings
from systems.idle import IdleLink


class PlaybackSystem(esper.Processor):
    """Poses of playing faces are ``frames[offset + cursor]`` (one fancy-indexed gather).

    A clip's first ``BLEND_FRAMES`` fade from the pose the face had when it started
    (an idle hop away from the clip's start node) into the clip.

    A finished action or hint clip holds its peak for ``face.hold`` (half for hints;
    idle motion keeps it alive), plays the next action of its ``then:`` chain if any,
    then returns to neutral; a finished return leaves the face idle.
    """

    def __init__(
        self,
        pools: CrowdPools,
        store: FrameStore,
        queues: TickQueues,
        face: FaceSettings,
        fps: float,
        actions: ActionTable,
        tracks: Sequence[FaceTrack],
        idle: IdleLink | None,
        rate: np.ndarray | None = None,
    ) -> None:
        self.pools, self.store, self.queues, self.face = pools, store, queues, face
        self.rate = rate  # per-face playback speed (time warp), None = 1
        self.fps, self.actions, self.tracks, self.idle = fps, actions, tracks, idle

    def process(self, dt: float) -> None:
        p, st = self.pools, self.store
        # faces that reach their peak this tick start holding next tick
        holding = np.nonzero((p.state == HOLDING) & np.isfinite(p.hold_left))[0]
        playing = np.nonzero(p.state == PLAYING)[0]
        if len(playing):
            cid = p.clip_id[playing]
            step = self.fps * dt
            p.cursor[playing] += step if self.rate is None else step * self.rate[playing]
            last = st.lengths[cid].astype(np.int64) - 1
            # a negative cursor is a reaction latency: the clip's first frame (blended)
            cur = np.clip(p.cursor[playing], 0.0, last.astype(np.float32))
            frame = cur.astype(np.int64)
            base = st.offsets[cid] + frame
            pose = st.frames[base]
            if self.rate is not None:
                # time-warped faces fall between frames: interpolate, so no two warps
                # show the same poses
                frac = (cur - frame)[:, None, None]
                nxt = st.frames[base + (frame < last)]
                pose += (nxt - pose) * frac
            fresh = p.cursor[playing] < BLEND_FRAMES
            if fresh.any():
                w = np.minimum(1.0 - p.cursor[playing[fresh]] / BLEND_FRAMES, 1.0)
                pose[fresh] += p.offset[playing[fresh]] * w[:, None, None]
            p.pose[playing] = pose
            done = frame >= last
            if done.any():
                self.finish(playing[done], cid[done])
        if len(holding):
            p.hold_left[holding] -= dt
            expired = holding[p.hold_left[holding] <= 0]
            if len(expired):
                p.hold_left[expired] = np.inf  # asked once; the request waits in synthesis
                zeros = np.zeros(len(expired), np.int16)
                self.queues.requests.append(Requests(expired, NEUTRAL, zeros, zeros - 1))

    def finish(self, rows: np.ndarray, cids: np.ndarray) -> None:
        p = self.pools
        end = self.store.end[cids]
        for j, r in enumerate(self.store.regions):
            p.nodes[r][rows] = end[:, j]
        if self.idle is not None:
            self.idle.set_nodes(rows, {r: end[:, j] for j, r in enumerate(self.store.regions)})
        kind = p.kind[rows]
        back = rows[kind == NEUTRAL]
        p.state[back], p.action[back] = IDLE, -1
        peak = rows[kind != NEUTRAL]
        p.state[peak] = HOLDING
        p.hold_left[rows[kind == ACTION]] = self.face.hold
        p.hold_left[rows[kind == HINT]] = 0.5 * self.face.hold
        chained = rows[(kind == ACTION) & p.has_chain[rows]]
        if len(chained):
            self.chain(chained)

    def chain(self, rows: np.ndarray) -> None:
        """Queue the next action of each face's ``then:`` chain (an event per face)."""
        p, table = self.pools, self.actions
        codes = np.empty(len(rows), np.int32)
        for i, row in enumerate(rows.tolist()):
            track = self.tracks[row]
            name = track.chain.pop(0)
            p.has_chain[row] = bool(track.chain)
            codes[i] = table.code[p.mindmap_id[row]][name]
            self.queues.performed.append((row, name))
        p.hold_left[rows] = np.inf
        self.queues.requests.append(Requests(rows, ACTION, table.labels[codes], codes))
