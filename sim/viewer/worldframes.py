"""A running world's faces as frame-store references, for ``CrowdRenderer.draw_refs``.

The viewer draws a live crowd without uploading its poses: the renderer's frame store
mirrors what the world already keeps, and each frame sends three references and three
weights per face (``sim.framerefs``). Store rows, for N faces:

- ``[0, N)``: each face's idle hop start pose, ``[N, 2N)``: its hop change (the
  ``IdleTables.hop`` of the idle state's nodes), rewritten for the faces whose hop nodes
  changed since the last sync;
- ``[2N, 3N)``: each face's clip-start blend offset (``face.offset``), rewritten
  for the faces that started a clip;
- ``[3N, ...)``: the world's clip frame store (``World.store``), appended as clips are
  added and rewritten whole when it compacts.

A playing face is ``(clip frame, 1 - u) + (next frame, u) + (blend offset, fade)``,
as ``play_clips`` composes it (u: where its time warp falls between frames), and so
is a face in the tick its clip ended (the world shows the last frame for that tick);
any other face ``(hop start, 1) + (hop change, smoothstep)``,
the exact idle pose that ``IdleMotion.write_poses`` approximates to ``precision_px``.
These are mean-face poses; a world with per-character faces (``World.face``, issue
11's identities and life) is composed from them on the GPU: ``sync`` writes the
identities once (``set_identities``) and ``life`` gives each face's packed amplitude,
blink, gaze and head (``sim.faceparams``), so the shader draws ``World.poses``. This
reads the world and never writes it. A world without idle motion has no hop rows,
and a world with a tick step beyond ``COMPOSED_STEPS`` (one that rewrites the poses
some other way) is not what these references draw: ``WorldFrames.of`` gives None for
both and the viewer draws ``World.poses``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from sim.faceparams import FaceIdentities, pack_life
from sim.framerefs import K
from sim.motion.idle import IdleState
from sim.tables import BLEND_FRAMES, FaceState

PLAYING = FaceState.PLAYING
#: The tick steps whose poses the references reproduce (clip playback, idle hops).
COMPOSED_STEPS = frozenset(
    {"events", "perception", "stimulus", "decay", "synthesis", "idle", "playback", "recorder"}
    | {"compose"}  # identity and life: composed from ``life()`` (sim/face/compose.py)
)


class FrameSink(Protocol):
    """Where the rows go: ``CrowdRenderer`` (or a numpy mirror in tests)."""

    def write_frames(self, start: int, frames: np.ndarray) -> None: ...

    def write_frame_rows(self, rows: np.ndarray, frames: np.ndarray) -> None: ...

    def set_identities(self, ids: FaceIdentities) -> None: ...


class WorldFrames:
    """Keeps a ``FrameSink`` in step with ``world`` and gives the per-face references."""

    @classmethod
    def of(cls, world) -> WorldFrames | None:
        """For a ``World`` with ``IdleMotion``; None for anything else (idle off, another
        idle motion, a stand-in): the viewer then draws ``world.poses``."""
        systems = getattr(world, "systems", {})
        if not isinstance(getattr(world, "idle", None), IdleState) or "idle" not in systems:
            return None
        if set(systems) - COMPOSED_STEPS:  # e.g. a per-character face composition step:
            return None  # its poses are not what the references compose
        return cls(world)

    def __init__(self, world) -> None:
        self.world = world
        self.n = len(world.positions)
        self._store_used = 0
        self._store_offsets = np.zeros(0, np.int64)
        self._hop: np.ndarray | None = None  # (2R, N) prev and cur nodes last written
        self._clip = np.full(self.n, -2, np.int64)  # clip id whose offset was written
        self._cursor = np.zeros(self.n, np.float32)
        self._tick = -1
        self._playing = np.zeros(self.n, bool)  # at the last tick seen
        self._tick_cursor = np.zeros(self.n, np.float32)
        self._ended = np.zeros(0, np.int64)  # faces whose clip ended in the last tick
        self._identities_sent = False
        looks = getattr(world, "face", None)
        #: The world's identities (None: its poses are the mean-face poses themselves).
        self.identities = None if looks is None else FaceIdentities.of(looks)

    def sync(self, sink: FrameSink) -> None:
        """Write every row that changed since the last ``sync`` into ``sink``."""
        w, n = self.world, self.n
        if self.identities is not None and not self._identities_sent:
            sink.set_identities(self.identities)
            self._identities_sent = True
        lm = w.tables.face.pose.shape[1]
        state = w.idle
        hop = np.concatenate([state.prev, state.cur])
        changed = (
            np.arange(n) if self._hop is None else np.flatnonzero((hop != self._hop).any(axis=0))
        )
        if len(changed):
            prev, cur = state.prev[:, changed], state.cur[:, changed]
            base, delta = w.systems["idle"].motion.tables().hop(prev, cur)
            sink.write_frame_rows(changed, base.reshape(-1, lm, 2))
            sink.write_frame_rows(changed + n, delta.reshape(-1, lm, 2))
            self._hop = hop.copy()
        p = w.tables.face
        if w.tick != self._tick:
            # a clip ended in the last tick: it was playing, or it started and ended
            # within the tick (its cursor moved)
            playing = p.state == PLAYING
            moved = p.cursor != self._tick_cursor
            self._ended = np.flatnonzero(~playing & (self._playing | moved))
            self._playing, self._tick = playing, w.tick
            self._tick_cursor = p.cursor.copy()
        started = np.flatnonzero(
            (p.clip_id != self._clip) | ((p.cursor < self._cursor) & (p.state == PLAYING))
        )
        if len(started):
            sink.write_frame_rows(started + 2 * n, p.offset[started])
            self._clip[started] = p.clip_id[started]
        self._cursor[:] = p.cursor
        st = w.store
        k = len(self._store_offsets)
        compacted = st.used < self._store_used or not np.array_equal(
            st.offsets[:k], self._store_offsets
        )
        lo = 0 if compacted else self._store_used
        if st.used > lo:
            sink.write_frames(3 * n + lo, st.frames[lo : st.used])
        self._store_used, self._store_offsets = st.used, st.offsets.copy()

    def refs(self) -> tuple[np.ndarray, np.ndarray]:
        """References (N, K) int32 and weights (N, K) float32 of the faces now."""
        w, n = self.world, self.n
        p, st = w.tables.face, w.store
        rows = np.arange(n, dtype=np.int32)
        refs = np.stack([rows, rows + n, rows], axis=1)
        weights = np.zeros((n, K), np.float32)
        weights[:, 0] = 1.0
        motion, state = w.systems["idle"].motion, w.idle
        u = np.minimum(state.t * (1.0 / motion.move_s), 1.0).astype(np.float32)
        weights[:, 1] = u * u * (3.0 - 2.0 * u)
        play = np.union1d(np.flatnonzero(p.state == PLAYING), self._ended)
        if len(play):
            # play_clips (sim/motion/playback.py), written as references
            cid = p.clip_id[play]
            at = p.cursor[play]
            last = st.lengths[cid].astype(np.int64) - 1
            cur = np.clip(at, 0.0, last.astype(np.float32))
            frame = cur.astype(np.int64)
            base = 3 * n + st.offsets[cid] + frame
            warped = getattr(w.systems.get("playback"), "rate", None) is not None
            frac = (cur - frame).astype(np.float32) if warped else np.zeros(len(play), np.float32)
            refs[play, 0] = base
            refs[play, 1] = base + (frame < last)
            refs[play, 2] = 2 * n + play
            weights[play, 0] = 1.0 - frac
            weights[play, 1] = frac
            fade = np.minimum(1.0 - at / BLEND_FRAMES, 1.0)
            weights[play, 2] = np.where(at < BLEND_FRAMES, fade, 0.0)
        return refs, weights

    def life(self) -> np.ndarray | None:
        """Each face's packed composition inputs (N, ``LIFE_WORDS``) uint32 now, for
        ``draw_refs(life=...)``; None for a world without per-character faces."""
        if self.identities is None:
            return None
        looks, life = self.world.face, self.world.life
        life.settle()  # the head the tick left unwritten
        rows = np.arange(self.n, dtype=np.int32)
        return pack_life(rows, looks.amplitude, life.blink, life.gaze, life.head)
