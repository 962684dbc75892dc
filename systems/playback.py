"""PlaybackSystem: advance clip cursors; write the crowd pose array in one gather."""

from __future__ import annotations

import esper
import numpy as np

from sim.actions import ActionTable
from sim.face.play import PlayingPoses, advance_cursors
from sim.frames import FrameStore
from sim.scene.schema import FaceSettings
from sim.tables import (
    BLEND_FRAMES,
    NO_ACTION,
    ClipKind,
    FaceState,
    FaceTable,
    set_anchors,
)
from sim.tick import Requests, TickQueues


class PlaybackSystem(esper.Processor):
    """Advance the clip cursors of playing faces; end clips.

    The pose of a playing face, ``frames[offset + cursor]`` (``play_clips``' rule), is
    written where it is read (``sim.face.play.PlayingPoses``: recorder, ``World.poses``),
    not every tick: a tick touches a few numbers per face. So is the last frame of a
    clip that ends (``PlayingPoses.end``), unless idle motion rewrites the face first;
    a clip that ends inside its blend is written at once.

    A clip's first ``BLEND_FRAMES`` fade from the pose the face had when it started
    (an idle hop away from the clip's start node) into the clip; playback drops the
    offset when the clip ends, and those whose blend is over when the pool that holds
    them runs short (``sim.face.blend.BlendOffsets``).

    A finished action or hint clip holds its peak for ``face.hold`` (half for hints;
    idle motion keeps it alive), plays the next action of its ``then:`` chain if any,
    then returns to neutral; a finished return leaves the face idle. A finished clip's
    end nodes become the face's anchors; with idle motion on, the rows are handed to
    ``IdleSystem`` (``queues.reanchored``).
    """

    READS = frozenset(
        {"face.state", "face.kind", "face.clip_id", "face.cursor", "face.offset"}
        | {"face.hold_left", "face.chain_next", "life.rate"}
    )
    WRITES = frozenset(
        {"face.cursor", "face.pose", "face.state", "face.action", "face.anchor", "face.offset"}
        | {"face.hold_left", "face.chain_next"}
    )

    def __init__(
        self,
        face: FaceTable,
        store: FrameStore,
        queues: TickQueues,
        settings: FaceSettings,
        fps: float,
        actions: ActionTable,
        idle: bool,
        rate: np.ndarray | None = None,
        poses: PlayingPoses | None = None,
    ) -> None:
        self.face, self.store, self.queues = face, store, queues
        self.rate = rate  # per-face playback speed (the life table's time warp), None = 1
        poses = PlayingPoses(face, store, rate) if poses is None else poses
        self.settings, self.fps, self.actions, self.idle = settings, fps, actions, idle
        self.poses = poses  # writes the poses of faces whose clip ends

    def process(self, dt: float) -> None:
        f, st = self.face, self.store
        # faces that reach their peak this tick start holding next tick
        holding = np.nonzero(f.state == FaceState.HOLDING)[0]
        playing = np.nonzero(f.state == FaceState.PLAYING)[0]
        if len(playing):
            cid = f.clip_id[playing]
            done = advance_cursors(
                f.clip_id, st.lengths, f.cursor, playing, self.fps * dt, self.rate, cid
            )
            if done.any():
                self.poses.end(playing[done])  # the last frame stays when the clip ends
                self.finish(playing[done], cid[done])
                f.offset.release(playing[done])
            if f.offset.crowded():  # blends over: their offsets are never read again
                f.offset.end(f.cursor, BLEND_FRAMES)
        if len(holding):
            left = f.hold_left[holding] - dt
            f.hold_left[holding] = left
            expired = holding[left <= 0]
            if len(expired):
                f.state[expired] = FaceState.WAITING  # asked once; the request waits
                zeros = np.zeros(len(expired), np.int16)
                self.queues.requests.append(
                    Requests(expired, ClipKind.NEUTRAL, zeros, zeros + NO_ACTION)
                )

    def finish(self, rows: np.ndarray, cids: np.ndarray) -> None:
        f = self.face
        # a face's (R,) end nodes as one record (take of the (C, R) end rows: fancy
        # indexing of rows this short costs several times more)
        set_anchors(f.anchor, rows, self.store.end.take(cids, axis=0))
        if self.idle:
            self.queues.reanchored.append(rows)
        kind = f.kind[rows]
        back = rows[kind == ClipKind.NEUTRAL]
        f.state[back], f.action[back] = FaceState.IDLE, NO_ACTION
        peak = rows[kind != ClipKind.NEUTRAL]
        f.state[peak] = FaceState.HOLDING
        f.hold_left[rows[kind == ClipKind.ACTION]] = self.settings.hold
        f.hold_left[rows[kind == ClipKind.HINT]] = 0.5 * self.settings.hold
        chained = rows[(kind == ClipKind.ACTION) & (f.chain_next[rows] != NO_ACTION)]
        if len(chained):
            self.chain(chained)

    def chain(self, rows: np.ndarray) -> None:
        """Queue the next action of each face's ``then:`` chain; others perceive it."""
        f, table = self.face, self.actions
        codes = f.chain_next[rows]
        f.chain_next[rows] = table.then[codes]
        names = [table.names[code] for code in codes.tolist()]
        self.queues.performed.extend(zip(rows.tolist(), names, strict=True))
        f.state[rows] = FaceState.WAITING
        self.queues.requests.append(Requests(rows, ClipKind.ACTION, table.labels[codes], codes))
