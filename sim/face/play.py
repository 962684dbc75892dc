"""Clip playback in two halves: cursors every tick, poses when they are read.

``sim.motion.playback.play_clips`` (the one rule, which the bake's face pass calls)
advances cursors and returns poses in one go. A tick needs only the cursors (and which
clips ended); the pose of a playing face is a pure function of its columns (clip,
cursor, blend offset, rate), so the live world writes it when someone reads the poses
(``PlayingPoses.sync``: the recorder, ``World.poses``) and for faces whose clip ends.
``write_poses`` is ``play_clips``' arithmetic bit for bit, chunk by chunk through reused
buffers, without its (k, L, 2) float64 temporaries. ``tests/test_play_into.py`` holds
the halves equal to ``play_clips``.
"""

from __future__ import annotations

import math

import numpy as np

from sim.face.blend import BlendOffsets
from sim.frames import FrameStore
from sim.motion.idle import IdleMotion, IdleState, _halves, put_rows
from sim.motion.playback import BLEND_FRAMES
from sim.tables import FaceState, FaceTable

#: Rows per chunk: a chunk's float64 scratch (rows x L x 2 x 8 bytes) stays in L2.
CHUNK = 1024
#: Rows per chunk of a clip start (``PlayingPoses.start``): its blend temporaries, row
#: and frame buffers (~0.4 MB) stay in L2 from chunk to chunk, where 1024-row chunks
#: write cold buffers (1.93 vs 2.21 ms a tick for 1.5k starts at 100k; 128: 2.04).
START_CHUNK = 256


class PlayScratch:
    """Reusable scratch buffers for ``play_into`` (grown on demand, never shrunk)."""

    def __init__(self) -> None:
        self.size = 0
        self.f32 = np.empty((3, 0), np.float32)
        self.f64 = np.empty(0, np.float64)

    def get(self, shape: tuple[int, ...]) -> tuple[np.ndarray, ...]:
        """Three float32 buffers and one float64 buffer of ``shape``."""
        size = math.prod(shape)  # np.prod of a tuple costs ~10 us a call
        if self.size < size:
            self.size = size
            self.f32 = np.empty((3, size), np.float32)
            self.f64 = np.empty(size, np.float64)
        a, b, c = (self.f32[k, :size].reshape(shape) for k in range(3))
        return a, b, c, self.f64[:size].reshape(shape)


def advance_cursors(
    clip_id: np.ndarray,
    clip_lengths: np.ndarray,
    cursor: np.ndarray,
    rows: np.ndarray,
    step: float,
    rate: np.ndarray | None,
    cid: np.ndarray | None = None,
) -> np.ndarray:
    """Advance the cursors of faces ``rows`` (k,) (distinct) by ``step`` frames (times
    ``rate``); ``cid`` (k,) is ``clip_id[rows]`` if the caller has it.

    Returns ``done`` (k,) bool: the face shows its clip's last frame (``play_clips``).
    """
    at = cursor[rows]  # each column gathered once (scattered faces: cache misses)
    at += step if rate is None else step * rate[rows]
    cursor[rows] = at
    last = clip_lengths[clip_id[rows] if cid is None else cid] - 1
    if last.size and last.min() <= 0:  # one-frame clips: play_clips' arithmetic as it is
        last = last.astype(np.int64)
        return np.clip(at, 0.0, last.astype(np.float32)).astype(np.int64) >= last
    # with last >= 1 the frame shown, clip(at, 0, last) truncated, reaches last exactly
    # where at does (NaN neither): one exact comparison for the clip and the cast
    return at >= last


def write_poses(
    frames: np.ndarray,
    clip_offsets: np.ndarray,
    clip_lengths: np.ndarray,
    clip_id: np.ndarray,
    cursor: np.ndarray,
    offset: np.ndarray | BlendOffsets,
    rows: np.ndarray,
    rate: np.ndarray | None,
    pose: np.ndarray,
    scratch: PlayScratch,
) -> None:
    """Write ``pose[rows]`` (N, L, 2): the frames the cursors of ``rows`` point at.

    What ``play_clips`` returns for cursors already advanced (its parameters, plus
    ``pose`` float32 and ``scratch``); a pure function of the face columns, so it can
    run when the poses are read rather than every tick.
    """
    cid = clip_id[rows]
    at = cursor[rows]
    last = clip_lengths[cid].astype(np.int64) - 1
    # np.clip's values (NaN too) without its wrapper's cost
    cur = np.minimum(np.maximum(at, 0.0), last.astype(np.float32))
    frame = cur.astype(np.int64)
    base = clip_offsets[cid] + frame
    # between frames only where the fraction is not 0 (pose + 0 * d is pose, exactly)
    frac = cur - frame  # float64, as play_clips computes it
    between = (frac != 0) if rate is not None else np.zeros(len(rows), bool)
    fresh = at < BLEND_FRAMES
    w = np.minimum(1.0 - at / BLEND_FRAMES, 1.0)  # float32; used where fresh
    shape = frames.shape[1:]
    for i in range(0, len(rows), CHUNK):
        j = min(i + CHUNK, len(rows))
        p, d, q, wide = scratch.get((j - i, *shape))
        b = base[i:j]
        np.take(frames, b, axis=0, out=p)
        sel = np.flatnonzero(between[i:j])
        if sel.size == j - i:  # play_clips: pose += (nxt - pose) * frac, in float64
            np.take(frames, b + 1, axis=0, out=d)
            d -= p
            np.multiply(d, frac[i:j][:, None, None], out=wide)
            wide += p
            p[...] = wide
        elif sel.size:
            k = sel.size
            qs, ds, ws = q[:k], d[:k], wide[:k]
            np.take(p, sel, axis=0, out=qs)
            np.take(frames, b[sel] + 1, axis=0, out=ds)
            ds -= qs
            np.multiply(ds, frac[i:j][sel][:, None, None], out=ws)
            ws += qs
            p[sel] = ws
        sel = np.flatnonzero(fresh[i:j])
        if sel.size:
            o = d[: sel.size]
            if isinstance(offset, BlendOffsets):
                offset.take(rows[i:j][sel], out=o)
            else:
                np.take(offset, rows[i:j][sel], axis=0, out=o)
            o *= w[i:j][sel][:, None, None]
            p[sel] += o
        if pose.flags.c_contiguous:  # a pose row an item (19 vs 27 us for 850 rows)
            put_rows(pose.reshape(len(pose), -1), rows[i:j], p.reshape(j - i, -1))
        else:
            pose[rows[i:j]] = p


class PlayingPoses:
    """Writes the poses the tick leaves unwritten into ``FaceTable.pose``, on demand.

    Three kinds of face are left: faces playing a clip (the tick advances their cursors
    only), faces whose clip ended (``end``: the clip's last frame, written when read
    unless idle motion rewrites the face first) and idle faces whose write
    ``IdleMotion.mark_poses`` recorded but did not blend (``IdleState.stale``). Between
    reads their rows of ``FaceTable.pose`` are stale; every other row is exact. ``sync``
    makes every row exact; ``settle(rows)`` makes the rows of faces not playing exact
    (what a clip's start blends from).

    With ``rest`` (L, 2), the pose every face starts in, a row is given it when it is
    first read or written, not at the build: ``FaceTable.pose`` is zeros (pages the
    system has not handed out) until then, so a million-face world that reads a few
    faces touches only theirs (the 544 MB fill was most of a big build). Only such a
    world (its readers all ``settle``/``sync``) defers the poses of clips that end;
    without ``rest`` ``end`` writes them at once.
    """

    def __init__(
        self,
        face: FaceTable,
        store: FrameStore,
        rate: np.ndarray | None,
        idle: tuple[IdleMotion, IdleState] | None = None,
        rest: np.ndarray | None = None,
    ) -> None:
        self.face, self.store, self.rate = face, store, rate
        self.scratch = PlayScratch()
        self.rest = None if rest is None else np.asarray(rest, np.float32)
        # rows of face.pose not yet given ``rest`` (none without it)
        self.unposed = np.ones(len(face.state) if rest is not None else 0, bool)
        self._left = len(self.unposed)
        # only IdleMotion defers its writes (another idle motion writes them itself)
        self.idle = idle if idle is not None and isinstance(idle[0], IdleMotion) else None
        # faces whose clip ended and whose last frame is not written yet, with the clip
        # and cursor it ended on (a new clip overwrites the face's own columns before
        # its start settles the row); made at the first deferred end
        self._defer = rest is not None
        self._ended: np.ndarray | None = None
        self._end_clip = self._end_cursor = np.zeros(0)
        self._n_ended = 0
        self._start_buf = np.empty((2, 0, 0), np.float32)  # ``start``'s chunks

    def write(self, rows: np.ndarray) -> None:
        """Write the poses of playing faces ``rows`` (k,)."""
        f, st = self.face, self.store
        if self._left:  # a write gives the rows their whole pose
            self._posed(rows[self.unposed[rows]])
        write_poses(
            st.frames, st.offsets, st.lengths, f.clip_id, f.cursor, f.offset, rows,
            self.rate, f.pose, self.scratch,
        )  # fmt: skip

    def end(self, rows: np.ndarray) -> None:
        """Faces ``rows`` (k,) (distinct) show the last frame of the clip that just
        ended: written when read (``settle``), not now; once idle motion has rewritten
        a face (``IdleSystem`` does, the next tick) the frame is never read and never
        written. A face still in its clip's blend is written now (the blend offset is
        released when its clip ends)."""
        f = self.face
        if not self._defer:
            self.write(rows)
            return
        at = f.cursor[rows]
        fresh = at < BLEND_FRAMES
        if fresh.any():
            self._write_blending_ends(rows[fresh], at[fresh])
            rows, at = rows[~fresh], at[~fresh]
        if not rows.size:
            return
        if self.idle is not None:  # an idle write before the end is blended first, so
            motion, state = self.idle  # any idle write pending with an end came after it
            if state.stale[rows].any():
                motion.flush(state, f.pose, rows)
        if self._ended is None:
            n = len(f.state)
            self._ended = np.zeros(n, bool)
            self._end_clip = np.zeros(n, np.int32)
            self._end_cursor = np.zeros(n, np.float32)
        if self._left:  # the deferred write gives the rows their whole pose
            self._posed(rows[self.unposed[rows]])
        self._n_ended += rows.size - int(np.count_nonzero(self._ended[rows]))
        self._ended[rows] = True
        self._end_clip[rows] = f.clip_id[rows]
        self._end_cursor[rows] = at

    def _write_blending_ends(self, rows: np.ndarray, at: np.ndarray) -> None:
        """``write(rows)`` for faces whose clip ended inside its blend, ``at`` (k,) their
        cursors: the last frame plus the faded offset, ``write_poses``' float32 bits,
        in a third of its calls (an ended cursor is on its clip's last frame, so no row
        is between frames)."""
        f, st = self.face, self.store
        shown = self._end_frames(f.clip_id[rows], at)
        if shown is None or not isinstance(f.offset, BlendOffsets) or not f.pose.flags.c_contiguous:
            self.write(rows)
            return
        if self._left:  # a write gives the rows their whole pose
            self._posed(rows[self.unposed[rows]])
        width = f.pose[0].size
        p = st.frames.reshape(len(st.frames), -1).take(shown, axis=0)
        o = self._bufs(rows.size)[0]
        f.offset.take(rows, out=o.reshape(rows.size, *f.pose.shape[1:]))
        w = np.minimum(1.0 - at / BLEND_FRAMES, 1.0)  # float32, as write_poses
        o *= w[:, None]
        p += o
        put_rows(f.pose.reshape(len(f.pose), width), rows, p)

    def settle(self, rows: np.ndarray | None = None) -> None:
        """Write the poses of faces ``rows`` (k,) (distinct) or all that are not playing
        and not yet written: rows never written get ``rest``, then the last frames of
        clips that ended (``end``), then the idle writes not yet blended."""
        if self._left:
            new = np.flatnonzero(self.unposed) if rows is None else rows[self.unposed[rows]]
            if new.size:
                self.face.pose[new] = self.rest
                self._posed(new)
        if self._n_ended:
            self._write_ends(rows)
        if self.idle is not None:
            motion, state = self.idle
            motion.flush(state, self.face.pose, rows)

    def start(self, rows: np.ndarray, at: np.ndarray) -> None:
        """Faces ``rows`` (k,) (distinct) start clips whose first frames are
        ``store.frames[at]`` (k,): ``settle(rows)`` then ``face.offset.start(rows,
        face.pose, store.frames, at)``, the same offsets, but a face's cold rows touched
        once: an idle write is blended and, still in cache, less the first frame put
        into the offset pool, a chunk at a time. The blended pose is not put into
        ``face.pose``: the face plays now, and a playing face's row is written where it
        is read (``sync``, ``end``), so nothing would read that write (the row holds
        what it held until then; bake keyframes store playing rows stale too)."""
        f, st = self.face, self.store
        offset = f.offset
        if self.idle is None or not isinstance(offset, BlendOffsets) or not rows.size:
            self.settle(rows)
            offset.start(rows, f.pose, st.frames, at)
            return
        motion, state = self.idle
        if self._left:
            new = rows[self.unposed[rows]]
            if new.size:
                f.pose[new] = self.rest
                self._posed(new)
        stale = state.stale[rows]
        if self._n_ended:  # the last frames of clips that ended, unless idle wrote since
            ended = self._ended[rows]
            if ended.any():
                gone = rows[ended]
                self._ended[gone] = False
                self._n_ended -= gone.size
                self._last_frames(rows[ended & ~stale])  # before the claim: offsets as were
        motion._check_out(state, f.pose)
        idle = np.flatnonzero(stale)
        slots = offset.claim(rows)  # after the ends: they read the offsets as they were
        # the pool as one void item a row, viewed once: a chunk's rows put as items
        # (put_rows) without its per-call views
        frames = st.frames.reshape(len(st.frames), -1)
        pool = _items(offset.pool)
        if idle.size:
            last = _halves(state.pose_prev, state.pose_cur)
            if idle.size < rows.size:
                ri, ai, si = rows[idle], at[idle], slots[idle]
            else:
                ri, ai, si = rows, at, slots
            buf = self._bufs(START_CHUNK)[0]
            for i in range(0, ri.size, START_CHUNK):
                r = ri[i : i + START_CHUNK]
                row = motion.blend_rows(state, r, last)  # flush's rows
                q = buf[: r.size]
                np.take(frames, ai[i : i + START_CHUNK], axis=0, out=q)
                np.subtract(row, q, out=q)  # pose[r] - frames[at], in float32
                pool.put(si[i : i + START_CHUNK], q.view(pool.dtype).reshape(-1))
            state.stale[ri] = False
        if idle.size < rows.size:  # exact already (or their last frame just written)
            sel = np.flatnonzero(~stale)
            p, q = self._bufs(sel.size)
            np.take(f.pose.reshape(len(f.pose), -1), rows[sel], axis=0, out=p)
            np.take(frames, at[sel], axis=0, out=q)
            np.subtract(p, q, out=p)
            pool.put(slots[sel], p.view(pool.dtype).reshape(-1))

    def _last_frames(self, ended: np.ndarray) -> None:
        """Write the last frames of the clips that ended on faces ``ended`` (k,)
        (``end`` deferred them): ``_write_ends``' ``write_poses``, the same bits, as one
        gather where no cursor is between frames or in a blend (a deferred end's cursor
        is at its clip's last frame, past the blend: its call's ~25 small numpy calls
        cost more than the few rows a start finds)."""
        if not ended.size:
            return
        st, f = self.store, self.face
        at = self._end_cursor[ended]
        shown = self._end_frames(self._end_clip[ended], at)
        if shown is None or bool((at < BLEND_FRAMES).any()) or not f.pose.flags.c_contiguous:
            write_poses(
                st.frames, st.offsets, st.lengths, self._end_clip, self._end_cursor,
                f.offset, ended, self.rate, f.pose, self.scratch,
            )  # fmt: skip
            return
        got = st.frames.reshape(len(st.frames), -1).take(shown, axis=0)
        put_rows(f.pose.reshape(len(f.pose), -1), ended, got)

    def _end_frames(self, cid: np.ndarray, at: np.ndarray) -> np.ndarray | None:
        """(k,) store rows of the frames that cursors ``at`` (k,) show on the clips
        ``cid`` (k,) they ended, clamped as ``write_poses`` clamps them; None where a
        time warp (``rate``) left one between frames (``write_poses`` blends it)."""
        st = self.store
        last = st.lengths[cid].astype(np.int64) - 1
        cur = np.minimum(np.maximum(at, 0.0), last.astype(np.float32))  # write_poses'
        frame = cur.astype(np.int64)
        if self.rate is not None and bool((cur != frame).any()):
            return None
        return st.offsets[cid] + frame

    def _bufs(self, k: int) -> np.ndarray:
        """Two reused (k, 2 L) float32 buffers, (2, k, 2 L) (fresh ones a tick cost page
        faults at 100k)."""
        width = self.face.pose[0].size
        if self._start_buf.shape[1] < k or self._start_buf.shape[2] != width:
            self._start_buf = np.empty((2, max(k, START_CHUNK), width), np.float32)
        return self._start_buf[:, :k]

    def _write_ends(self, rows: np.ndarray | None) -> None:
        ended = np.flatnonzero(self._ended) if rows is None else rows[self._ended[rows]]
        if not ended.size:
            return
        self._ended[ended] = False
        self._n_ended -= ended.size
        if self.idle is not None:  # an idle write since the end: the frame is never seen
            ended = ended[~self.idle[1].stale[ended]]
        if ended.size:
            st = self.store
            write_poses(
                st.frames, st.offsets, st.lengths, self._end_clip, self._end_cursor,
                self.face.offset, ended, self.rate, self.face.pose, self.scratch,
            )  # fmt: skip

    def _posed(self, rows: np.ndarray) -> None:
        self.unposed[rows] = False
        self._left -= rows.size

    def sync(self) -> None:
        """Write the poses of every face not yet written (``settle``) and every playing
        face."""
        self.settle()
        rows = np.flatnonzero(self.face.state == FaceState.PLAYING)
        if rows.size:
            self.write(rows)


def _items(table: np.ndarray) -> np.ndarray:
    """A C-contiguous (n, ...) float32 table as an (n,) view of void items, a row an item
    (what ``put_rows`` puts through)."""
    if not table.flags.c_contiguous or table.dtype != np.float32:
        raise ValueError("expected a C-contiguous float32 table")
    item = np.dtype((np.void, 4 * math.prod(table.shape[1:])))
    return table.reshape(len(table), -1).view(item).reshape(-1)
