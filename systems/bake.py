"""Recording systems of a bake's behaviour pass: they read the tables and never change
what they hold (a keyframe writes the idle poses the tick left unwritten, first).

``ScheduleRecorder`` runs between idle and playback (``systems/order.py``): by then this
tick's clips are started and idle poses written, and playback, whose rule the face pass
replays, has not run. ``KeyframeRecorder`` runs last: moods and composition inputs
(amplitude, blink, gaze, head) of the tick and, every K ticks, the recursive face state
for the face pass to start from.
"""

from __future__ import annotations

from typing import Protocol

import esper
import numpy as np

from sim.bake.schedule import LIFE_FIELDS, ScheduleBuilder, keyframe_of
from sim.face.life import LifeTable, settle_head
from sim.face.play import PlayingPoses
from sim.face.table import AppearanceTable
from sim.frames import FrameStore
from sim.motion.idle import IdleState
from sim.tables import FaceState, FaceTable, MoodTable
from sim.tick import Clock

_IDLE_READS = frozenset({"idle.prev", "idle.cur", "idle.last_rows", "idle.last_w"})


class BakeSink(Protocol):
    """Where the big per-tick parts of a behaviour pass go (a Zarr store, or memory)."""

    def keyframe(self, index: int, columns: dict[str, np.ndarray]) -> None: ...

    def mood(self, tick: int, mood: np.ndarray) -> None: ...

    def life(self, tick: int, columns: dict[str, np.ndarray]) -> None: ...


class ScheduleRecorder(esper.Processor):
    """Append this tick's new clips, clip starts, idle writes and idle hops.

    A start is a playing face whose clip, cursor or blend offset differ from what they
    were after the last tick's playback (``remember``): with reaction latency a clip
    starts at a negative cursor, so the cursor alone does not tell.
    """

    READS = frozenset({"face.state", "face.cursor", "face.clip_id", "face.offset"}) | _IDLE_READS
    WRITES: frozenset[str] = frozenset()

    def __init__(
        self,
        face: FaceTable,
        store: FrameStore,
        idle: IdleState | None,
        clock: Clock,
        builder: ScheduleBuilder,
    ) -> None:
        self.face, self.store, self.idle, self.clock, self.builder = (
            face, store, idle, clock, builder,
        )  # fmt: skip
        self.seen_clips = 0
        self.prev = None if idle is None else idle.prev.copy()
        self.cur = None if idle is None else idle.cur.copy()
        self.seen_write = None if idle is None else idle.last_rows
        self.remember()

    def remember(self) -> None:
        """Keep the face state after a tick (``KeyframeRecorder`` calls it, after playback)."""
        f = self.face
        self.was = (f.state == FaceState.PLAYING, f.clip_id.copy(), f.cursor.copy())
        self.was_offset = f.offset.copy()

    def process(self, dt: float) -> None:
        f, st, b, t = self.face, self.store, self.builder, self.clock.tick
        for cid in range(self.seen_clips, len(st.clips)):
            c = st.clips[cid]
            b.clips.append(st.frames[c.offset : c.offset + c.length].copy())
        self.seen_clips = len(st.clips)
        # started this tick: playing, cursor not yet advanced by playback
        playing, clip, cursor = self.was
        changed = ~playing | (f.clip_id != clip) | (f.cursor != cursor)
        changed |= (f.offset != self.was_offset).any(axis=(1, 2))
        rows = np.flatnonzero((f.state == FaceState.PLAYING) & changed)
        if rows.size:
            b.starts.append((t, rows, f.clip_id[rows].copy(), f.cursor[rows].copy()))
        s = self.idle
        if s is None:
            return
        moved = np.flatnonzero((s.prev != self.prev).any(axis=0) | (s.cur != self.cur).any(axis=0))
        if moved.size:
            b.hops.append((t, moved, s.prev[:, moved].T.copy(), s.cur[:, moved].T.copy()))
            self.prev[:, moved] = s.prev[:, moved]
            self.cur[:, moved] = s.cur[:, moved]
        # write_poses stores a new rows array each call: the same object means idle
        # did not write this tick (every face was playing)
        if s.last_rows is not self.seen_write:
            self.seen_write = s.last_rows
            if s.last_rows.size:
                b.idle.append((t, s.last_rows.copy(), s.last_w.copy()))


class KeyframeRecorder(esper.Processor):
    """After the tick: hand its moods, composition inputs and, every K ticks, a keyframe
    to the sink; then let the schedule recorder remember the face state."""

    READS = frozenset(
        {"face.pose", "face.offset", "face.cursor", "face.clip_id", "face.state"}
        | {"mood.mood", "idle.prev", "idle.cur", "appearance.amplitude"}
        | {"life.blink", "life.gaze", "life.head"}
        | {f"life.{c}" for c in ("head_freq", "head_phase", "head_amp", "head_expr", "height")}
        | {f"idle.{c}" for c in ("pose_prev", "pose_cur", "pose_w", "stale")}
    )
    WRITES = frozenset({"face.pose", "idle.stale", "life.head"})  # settles what the tick left

    def __init__(
        self,
        face: FaceTable,
        mood: MoodTable,
        idle: IdleState | None,
        clock: Clock,
        every: int,
        sink: BakeSink,
        looks: AppearanceTable | None = None,
        life: LifeTable | None = None,
        schedule: ScheduleRecorder | None = None,
        poses: PlayingPoses | None = None,
    ) -> None:
        self.face, self.mood, self.idle, self.clock = face, mood, idle, clock
        self.poses = poses  # writes the idle poses the tick left unwritten
        self.every, self.sink = every, sink
        self.looks, self.life, self.schedule = looks, life, schedule

    def snapshot(self) -> dict[str, np.ndarray]:
        """The face state before the next tick (keyframe columns)."""
        f, s = self.face, self.idle
        if self.poses is not None:  # idle faces exact; playing faces' rows stay stale
            self.poses.settle()
        return keyframe_of(
            f.pose, f.offset, f.cursor, f.clip_id, f.state == FaceState.PLAYING,
            None if s is None else s.prev, None if s is None else s.cur,
        )  # fmt: skip

    def process(self, dt: float) -> None:
        t = self.clock.tick
        self.sink.mood(t, self.mood.mood)
        if self.looks is not None and self.life is not None:
            lf = self.life
            settle_head(lf)  # the head the tick left unwritten
            cols = {"amplitude": self.looks.amplitude, "blink": lf.blink}
            cols |= {"gaze": lf.gaze, "head": lf.head}
            self.sink.life(t, {k: np.asarray(cols[k], np.float32).copy() for k in LIFE_FIELDS})
        if self.schedule is not None:
            self.schedule.remember()
        if (t + 1) % self.every == 0:
            self.sink.keyframe((t + 1) // self.every, self.snapshot())
