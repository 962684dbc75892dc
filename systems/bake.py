"""Recording systems of a bake's behaviour pass: they read the world and never write it.

``ScheduleRecorder`` runs between idle and playback (``systems/order.py``): by then this
tick's clips are started and idle poses written, and playback, whose rule the face pass
replays, has not run. ``KeyframeRecorder`` runs last: moods of the tick and, every K
ticks, the recursive face state for the face pass to start from.
"""

from __future__ import annotations

from typing import Protocol

import esper
import numpy as np

from sim.bake.schedule import ScheduleBuilder, keyframe_of
from sim.pools import PLAYING, Clock, CrowdPools, FrameStore
from systems.idle import IdleLink


class BakeSink(Protocol):
    """Where the big per-tick parts of a behaviour pass go (a Zarr store, or memory)."""

    def keyframe(self, index: int, columns: dict[str, np.ndarray]) -> None: ...

    def mood(self, tick: int, mood: np.ndarray) -> None: ...


class ScheduleRecorder(esper.Processor):
    """Append this tick's new clips, clip starts, idle writes and idle hops."""

    def __init__(
        self,
        pools: CrowdPools,
        store: FrameStore,
        idle: IdleLink | None,
        clock: Clock,
        builder: ScheduleBuilder,
    ) -> None:
        self.pools, self.store, self.idle, self.clock, self.builder = (
            pools, store, idle, clock, builder,
        )  # fmt: skip
        self.seen_clips = 0
        self.prev = None if idle is None else idle.state.prev.copy()
        self.cur = None if idle is None else idle.state.cur.copy()
        self.seen_write = None if idle is None else idle.state.last_rows

    def process(self, dt: float) -> None:
        p, st, b, t = self.pools, self.store, self.builder, self.clock.tick
        for cid in range(self.seen_clips, len(st.clips)):
            c = st.clips[cid]
            b.clips.append(st.frames[c.offset : c.offset + c.length].copy())
        self.seen_clips = len(st.clips)
        # started this tick: playing, cursor not yet advanced by playback
        rows = np.flatnonzero((p.state == PLAYING) & (p.cursor == 0))
        if rows.size:
            b.starts.append((t, rows, p.clip_id[rows].copy()))
        if self.idle is None:
            return
        s = self.idle.state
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
    """After the tick: hand its moods and, every K ticks, a keyframe to the sink."""

    def __init__(
        self,
        pools: CrowdPools,
        idle: IdleLink | None,
        clock: Clock,
        every: int,
        sink: BakeSink,
    ) -> None:
        self.pools, self.idle, self.clock, self.every, self.sink = pools, idle, clock, every, sink

    def snapshot(self) -> dict[str, np.ndarray]:
        """The face state before the next tick (keyframe columns)."""
        p, s = self.pools, None if self.idle is None else self.idle.state
        return keyframe_of(
            p.pose, p.offset, p.cursor, p.clip_id, p.state == PLAYING,
            None if s is None else s.prev, None if s is None else s.cur,
        )  # fmt: skip

    def process(self, dt: float) -> None:
        t = self.clock.tick
        self.sink.mood(t, self.pools.mood)
        if (t + 1) % self.every == 0:
            self.sink.keyframe((t + 1) // self.every, self.snapshot())
