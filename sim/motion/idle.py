"""Idle motion for whole crowds (paper sec. 5: hops between same-label neighbours).

Columnar: the state of n characters is a few (R, n) arrays (R regions), and a tick is
a handful of numpy passes over them, never a loop over characters.

Per region a face is *anchored* at the node it was left on (the neutral source, or
the peak a clip ended in). Every hop it moves to a random graph neighbour of the
anchor that shares a label with it and lies within ``max_offset_px`` (mean landmark
distance) of it, or back to the anchor: a walk that never drifts from the pose the
face is meant to hold. All regions of a face hop at the same time (each
to its own neighbour). A hop takes ``hop_interval_s - hold_s`` (at least two frames)
with a smoothstep blend, then the pose holds; the next hop starts after an interval
drawn uniformly in [0.5, 1.5] x ``hop_interval_s`` per character, so a crowd does not
twitch in step.

Speed: a face's pose is ``base + w * delta`` of its current hop, where the hop's
start pose and change are gathered from per-region node pose tables (``IdleTables``):
the state keeps only node indices and weights per face, never pose rows. A tick
decides which faces are rewritten (a moving face once it has moved ``precision_px``
since its last write; faces that hold not at all) and records the hop and weight of
each write (``mark_poses``); the landmarks are blended into the output when they are
read (``flush``), so idle faces cost a few numbers per tick and nothing when they hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.errors import SynthesisError
from sim.motion.variation import Neighbours
from sim.unique import distinct

#: Idle neighbours farther than this from the anchor (mean landmark px) are not used.
MAX_OFFSET_PX = 1.5
#: A moving face's pose is rewritten once it is this far (px, any coordinate) from
#: the pose last written: far below tracker precision (~1 px), and it halves the rows
#: a tick writes.
PRECISION_PX = 0.1
#: Rows ``write_poses`` blends per chunk (its buffers stay in cache).
_CHUNK = 1024
#: Regions with at most this many nodes keep a pair table of hop reaches (4 MB).
_REACH_TABLE_NODES = 1024


@dataclass(slots=True)
class IdleState:
    """Columnar idle state of n characters (R regions, in the graphs' order).

    The anchors (the node each face hops around, per region) are not part of it: the
    caller owns them (the crowd's ``FaceTable.anchor``) and passes them to ``advance``.

    Attributes
    ----------
    prev, cur : ndarray, shape (R, n), int64
        Node the current hop left, node it goes to (``start`` makes them views of one
        face-major (n, 2, R) array: a face's whole hop in one or two cache lines, read
        and written as one item, ``_halves``).
    t : ndarray, shape (n,), float64
        Seconds since the current hop started.
    interval : ndarray, shape (n,), float64
        Seconds from the current hop's start to the next hop.
    reach : ndarray, shape (n,), float32
        Largest coordinate change of the current hop (px).
    written : ndarray, shape (n,), float32
        Blend weight of the pose last written to the output.
    dirty : ndarray, shape (n,), bool
        Pose must be written even if not moving (just started or re-anchored).
    pose_prev, pose_cur : ndarray, shape (n, R), int32
        The hop of the last write (its nodes), until ``flush`` blends it into the output;
        face-major, the halves of one (n, 2, R) array (``start``), so a face's hop shares
        a cache line (writes and flushes touch scattered faces: one miss a face, not one
        a region or a half).
    pose_w : ndarray, shape (n,), float32
        The blend weight of the last write.
    stale : ndarray, shape (n,), bool
        Written (``mark_poses``) but not yet blended into the output (``flush``).
    marked : ndarray, shape (n,), bool
        ``pose_prev``/``pose_cur`` hold the current hop (a write copies the nodes only
        of faces whose hop started since their last write).
    last_dt : float
        The ``dt`` of the last ``advance`` (faces that moved during it are written).
    last_rows, last_w : ndarray, shape (k,)
        Rows the last ``write_poses`` wrote and their blend weights (what a bake records).
    """

    prev: np.ndarray
    cur: np.ndarray
    t: np.ndarray
    interval: np.ndarray
    reach: np.ndarray
    written: np.ndarray
    dirty: np.ndarray
    pose_prev: np.ndarray
    pose_cur: np.ndarray
    pose_w: np.ndarray
    stale: np.ndarray
    marked: np.ndarray
    last_dt: float = 0.0
    last_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    last_w: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))

    @property
    def n(self) -> int:
        return int(self.cur.shape[1])


class IdleMotion:
    """Random same-label neighbour hops for many characters at once.

    Parameters
    ----------
    graphs : MotionGraphs
    hop_interval_s : float
        Mean seconds between hop starts (> 0).
    hold_s : float
        Seconds a reached pose is held before the next hop (>= 0).
    fps : float
        Frame rate of the simulation (sets the shortest move: two frames).
    max_offset_px : float
        Farthest (mean landmark px) an idle pose may be from the anchor.
    precision_px : float
        Largest error (px, any coordinate) ``write_poses`` leaves in the output to save
        writes; 0 writes every moving face every tick.
    """

    def __init__(
        self,
        graphs,
        *,
        hop_interval_s: float,
        hold_s: float,
        fps: float,
        max_offset_px: float = MAX_OFFSET_PX,
        precision_px: float = PRECISION_PX,
    ) -> None:
        for name, v, lo in (("hop_interval_s", hop_interval_s, 0), ("fps", fps, 0)):
            if not (math.isfinite(v) and v > lo):
                raise SynthesisError(f"{name} must be a positive number, got {v!r}", param=name)
        if not (math.isfinite(hold_s) and hold_s >= 0):
            raise SynthesisError(f"hold_s must be >= 0, got {hold_s!r}", param="hold_s")
        if not (math.isfinite(max_offset_px) and max_offset_px > 0):
            raise SynthesisError(
                f"max_offset_px must be positive, got {max_offset_px!r}", param="max_offset_px"
            )
        if not (math.isfinite(precision_px) and precision_px >= 0):
            raise SynthesisError(
                f"precision_px must be >= 0, got {precision_px!r}", param="precision_px"
            )
        self.precision_px = float(precision_px)
        self.hop_interval_s = float(hop_interval_s)
        self.hold_s = float(hold_s)
        self.move_s = max(self.hop_interval_s - self.hold_s, 2.0 / fps)
        self.n_landmarks = int(graphs.n_landmarks)
        neutral = np.asarray(graphs.neutral, dtype=np.float32)
        self._neutral = neutral.reshape(-1)
        self.names: list[str] = []
        self.n_nodes: list[int] = []
        self._cols: list[slice | np.ndarray] = []  # per region: its columns of a flat pose
        self._poses: list[np.ndarray] = []  # (N, Lr * 2) absolute node poses
        self._cand: list[tuple[np.ndarray, np.ndarray]] = []
        for name, g in graphs.regions.items():
            lm = np.asarray(g.landmarks, dtype=np.int64)
            self._cols.append(column_index(np.stack([2 * lm, 2 * lm + 1], axis=1).ravel()))
            disp = np.asarray(g.disp, dtype=np.float32)
            self._poses.append((neutral[lm][None] + disp).reshape(len(disp), -1))
            self._cand.append(_candidates(Neighbours(g), disp, max_offset_px))
            self.names.append(name)
            self.n_nodes.append(len(disp))
        # per region, the reach of each node pair a hop has taken (-1: not yet), where
        # a dense pair table is small: views into one flat table, so a hop's regions
        # are looked up at once
        small = [k for k in self.n_nodes if k <= _REACH_TABLE_NODES]
        pairs = np.full(sum(k * k for k in small), -1.0, np.float32)
        self._reach: list[np.ndarray | None] = []
        self._pair_off = np.zeros(len(self.n_nodes), np.int64)
        at = 0
        for r, k in enumerate(self.n_nodes):
            if k > _REACH_TABLE_NODES:
                self._reach.append(None)
                continue
            self._pair_off[r] = at
            self._reach.append(pairs[at : at + k * k].reshape(k, k))
            at += k * k
        self._pairs = pairs if len(small) == len(self.n_nodes) and small else None
        # the candidate lists of every region as one CSR over global node ids
        # (region r's node a is node_off[r] + a), so a hop draws all regions at once
        self._node_off = np.cumsum([0, *self.n_nodes[:-1]]).astype(np.int64)
        self._n_nodes = np.asarray(self.n_nodes, np.int64)
        ind_off = np.cumsum([0] + [len(ind) for _, ind in self._cand]).astype(np.int64)
        parts = [ptr[:-1] + ind_off[r] for r, (ptr, _) in enumerate(self._cand)]
        self._indptr = np.concatenate([*parts, ind_off[-1:]]).astype(np.int64)
        self._indices = np.concatenate(
            [np.zeros(0, np.int64)] + [np.asarray(ind, np.int64) for _, ind in self._cand]
        )
        self._regions = np.arange(len(self.names), dtype=np.int64)[:, None]  # (R, 1)
        covered = np.zeros(self._neutral.size, bool)
        for cols in self._cols:
            covered[cols] = True
        self._uncovered = np.flatnonzero(~covered)  # flat pose columns of no region
        self._buf, self._flags = np.empty(0), np.empty(0, bool)  # per-tick scratch
        self._flush_buf = np.empty((0, 0), np.float32)  # flush's rows

    # -- state ---------------------------------------------------------------------

    def start(self, nodes: dict[str, np.ndarray], rng: np.random.Generator) -> IdleState:
        """Idle state for characters at rest on ``nodes`` (region -> (n,) node)."""
        cur = self.node_array(nodes)
        n = cur.shape[1]
        interval = self._draw_intervals(rng, n)
        # (R, n) views of face-major (n, 2, R) storage: a hop reads and writes a face's
        # prev and cur nodes as one item, not 2 R scattered values (see _halves); the
        # last write's hop likewise
        hops = np.empty((n, 2, len(cur)), np.int64)
        hops[:, 0] = hops[:, 1] = cur.T
        last = hops.astype(np.int32)
        state = IdleState(
            prev=hops[:, 0].T,
            cur=hops[:, 1].T,
            t=rng.random(n) * interval,
            interval=interval,
            reach=np.zeros(n, dtype=np.float32),
            written=np.zeros(n, dtype=np.float32),
            dirty=np.ones(n, dtype=bool),
            pose_prev=last[:, 0],
            pose_cur=last[:, 1],
            pose_w=np.zeros(n, dtype=np.float32),
            stale=np.zeros(n, dtype=bool),
            marked=np.ones(n, dtype=bool),
        )
        state.t = np.maximum(state.t, self.move_s)  # everyone starts at rest on its anchor
        # no _rebase: prev == cur, so every hop's reach is 0, as reach and written start
        return state

    def set_nodes(self, state: IdleState, rows: np.ndarray, nodes: dict[str, np.ndarray]) -> None:
        """Put characters ``rows`` at rest on ``nodes`` (the end nodes of a clip, their
        new anchors)."""
        rows = np.asarray(rows, dtype=np.int64)
        if len(nodes) == len(self.names) and all(name in nodes for name in self.names):
            array = [np.asarray(nodes[name], dtype=np.int64).reshape(-1) for name in self.names]
            self.set_node_array(state, rows, np.stack(array) if array else np.zeros((0, 0)))
            return
        for name, v in nodes.items():
            r = self._region_index(name)
            v = self._check_nodes(r, np.asarray(v, dtype=np.int64).reshape(-1))
            state.prev[r][rows] = v
            state.cur[r][rows] = v
        state.t[rows] = np.maximum(state.t[rows], self.move_s)  # at rest; the hold runs on
        self._rebase(state, rows)
        state.dirty[rows] = True

    def set_node_array(self, state: IdleState, rows: np.ndarray, nodes: np.ndarray) -> None:
        """``set_nodes`` with every region's nodes at once: ``nodes`` (R, k) int64 in the
        graphs' region order for the distinct faces ``rows`` (k,)."""
        rows = np.asarray(rows, dtype=np.int64)
        nodes = np.asarray(nodes, dtype=np.int64)
        if nodes.shape != (len(self.names), rows.size):
            raise SynthesisError(
                f"expected nodes of shape {(len(self.names), rows.size)}, got {nodes.shape}",
                param="nodes",
            )
        if rows.size and (nodes.min() < 0 or (nodes.max(axis=1) >= self._n_nodes).any()):
            for r in range(len(self.names)):
                self._check_nodes(r, nodes[r])  # raises for the first bad region
        hops = _halves(state.prev.T, state.cur.T)
        if hops is not None:  # (k, 2 R): a face's hop (to itself), one item
            put_rows(hops, rows, np.concatenate([nodes.T, nodes.T], axis=1))
        elif state.prev.T.flags.c_contiguous and state.cur.T.flags.c_contiguous:
            face_major = np.ascontiguousarray(nodes.T)  # (k, R): a face's regions, one item
            put_rows(state.prev.T, rows, face_major)
            put_rows(state.cur.T, rows, face_major)
        else:
            flat = rows + state.n * self._regions
            _scatter(state.prev, rows, flat, nodes)
            _scatter(state.cur, rows, flat, nodes)
        t = state.t[rows]
        state.t[rows] = np.maximum(t, self.move_s, out=t)  # at rest; the hold runs on
        # _rebase of a hop from each node to itself: its reach is 0 (what the pair
        # table or _hop_reach give such a pair), the hop starts unwritten
        state.reach[rows] = 0.0
        state.written[rows] = 0.0
        state.marked[rows] = False
        state.dirty[rows] = True

    def nodes(self, state: IdleState) -> dict[str, np.ndarray]:
        """Region -> (n,) node each face is nearest to now (the next clip's source)."""
        near = np.where(state.t[None] < 0.5 * self.move_s, state.prev, state.cur)
        return {name: near[r].copy() for r, name in enumerate(self.names)}

    # -- per tick ------------------------------------------------------------------

    def advance(
        self,
        state: IdleState,
        mask: np.ndarray,
        dt: float,
        rng: np.random.Generator,
        *,
        anchor: np.ndarray,
    ) -> None:
        """Move the clock of the idling characters (``mask`` (n,) bool) by ``dt`` s.

        ``anchor`` (R, n) int64 is the node each face hops around (``node_array``).
        """
        mask = np.asarray(mask, dtype=bool)
        # t + dt * mask through a reused buffer: t + 0.0 is t, bit for bit, and two
        # plain passes are ~9x faster than np.add(..., where=mask)
        step = self._scratch(state.n)
        np.multiply(mask, dt, out=step)
        state.t += step
        state.last_dt = float(dt)
        due = np.greater_equal(state.t, state.interval, out=self._flags)
        rows = np.flatnonzero(np.logical_and(due, mask, out=due))
        if rows.size == 0:
            return
        # every region at once, (R, k): the draws are region by region, as
        # rng.random((R, k)) gives them (R calls of rng.random(k) gave the same)
        flat = rows + state.n * self._regions  # (R, k) into the flattened (R, n) columns
        a = _gather(anchor, rows, flat)
        hops = _halves(state.prev.T, state.cur.T)
        if hops is not None:  # the whole hop of a face, one item (its cur half used)
            cur = hops.take(rows, axis=0)[:, len(a) :].T
        else:
            cur = _gather(state.cur, rows, flat)
        g = a + self._node_off[:, None]  # global node ids
        lo = self._indptr[g]
        deg = self._indptr[g + 1] - lo
        home = cur == a  # at the anchor: go to a neighbour; away: a neighbour or home
        span = np.where(home, deg, deg + 1)
        j = np.minimum((rng.random(flat.shape) * span).astype(np.int64), np.maximum(span - 1, 0))
        pick = j < deg
        indices = self._indices
        target = np.where(pick, indices[np.where(pick, lo + j, 0)], a) if indices.size else a
        nxt = np.where(target == cur, a, target)
        if hops is not None:  # prev <- cur, cur <- nxt: one item a face
            put_rows(hops, rows, np.concatenate([cur.T, nxt.T], axis=1))
        else:
            _scatter(state.prev, rows, flat, cur)
            _scatter(state.cur, rows, flat, nxt)
        state.t[rows] -= state.interval[rows]
        state.interval[rows] = self._draw_intervals(rng, rows.size)
        self._rebase(state, rows, (cur, nxt))

    def write_poses(
        self, state: IdleState, out: np.ndarray, mask: np.ndarray, *, all_rows: bool = False
    ) -> None:
        """Write the idle poses of ``mask`` (n,) characters into ``out`` (n, L, 2) now.

        Only faces whose pose moved by ``precision_px`` or more since they were last
        written are written (``all_rows`` writes every masked face exactly):
        ``mark_poses`` then ``flush``.
        """
        self._check_out(state, out)
        self.mark_poses(state, mask, all_rows=all_rows)
        self.flush(state, out)

    def mark_poses(self, state: IdleState, mask: np.ndarray, *, all_rows: bool = False) -> None:
        """Decide which of the ``mask`` (n,) faces ``write_poses`` would write, and record
        their hop and weight; ``flush`` blends them into the output when it is read."""
        mask = np.asarray(mask, dtype=bool)
        if all_rows:
            rows = np.flatnonzero(mask)
            w = self._weights(state, rows)
        else:
            moving = np.less(state.t, self.move_s + state.last_dt, out=self._scratch_flags(state.n))
            moving |= state.dirty
            rows = np.flatnonzero(np.logical_and(moving, mask, out=moving))
            w = self._weights(state, rows)
            # Rewrite a face only once its pose has moved by precision_px since the last
            # write (or it arrives, or was re-anchored): the output is never further
            # than that from the exact pose, and far fewer rows are written per tick.
            written = state.written[rows]
            keep = state.reach[rows] * np.abs(w - written) >= self.precision_px
            keep |= (w >= 1.0) & (written < 1.0)
            keep |= state.dirty[rows]
            kept = np.flatnonzero(keep)  # then gathers: ~2x boolean indexing, twice
            rows, w = rows.take(kept), w.take(kept)
        if rows.size:
            hop = rows[~state.marked[rows]]  # a new hop since the face's last write
            if hop.size:
                src = _halves(state.prev.T, state.cur.T)
                dst = _halves(state.pose_prev, state.pose_cur)
                if src is not None and dst is not None:  # the hop copied as one item a face
                    put_rows(dst, hop, src.take(hop, axis=0))
                else:
                    flat = hop + state.n * self._regions  # (R, k) into the flat (R, n)
                    put_rows(state.pose_prev, hop, _gather(state.prev, hop, flat).T)
                    put_rows(state.pose_cur, hop, _gather(state.cur, hop, flat).T)
                state.marked[hop] = True
            state.pose_w[rows] = w
            state.stale[rows] = True
            state.written[rows] = w
        state.last_rows, state.last_w = rows, w
        np.greater(state.dirty, mask, out=state.dirty)  # dirty & ~mask in one pass

    def flush(self, state: IdleState, out: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Blend the faces written but not yet blended (of ``rows`` (k,), or all) into
        ``out`` (n, L, 2): ``blend(base, delta, w)`` of the hop each was written in.

        Chunk by chunk through reused buffers (fresh (k, 2 L) temporaries cost page
        faults at 100k faces); a pose depends only on its own row, so any batching
        gives the same bits.
        """
        todo = np.flatnonzero(state.stale) if rows is None else rows[state.stale[rows]]
        if not todo.size:
            return
        self._check_out(state, out)
        flat = out.reshape(state.n, -1)
        last = _halves(state.pose_prev, state.pose_cur)  # (n, 2 R) or None
        for i in range(0, todo.size, _CHUNK):
            r = todo[i : i + _CHUNK]
            # whole rows assembled in a reused buffer, then put one row an item: a
            # face's row is written once, not a piece per region
            row = self.blend_rows(state, r, last)
            put_rows(flat, r, row)
        state.stale[todo] = False

    def blend_rows(self, state: IdleState, rows: np.ndarray, last: np.ndarray | None) -> np.ndarray:
        """The flat poses (k, 2 L) float32 of the last writes of faces ``rows`` (k,)
        (k <= ``_CHUNK``), what ``flush`` puts: a view of a reused buffer, valid until the
        next call. ``last``: ``_halves(state.pose_prev, state.pose_cur)``."""
        width = self._neutral.size
        if self._flush_buf.shape[1] != width:
            self._flush_buf = np.empty((_CHUNK, width), np.float32)
        row = self._flush_buf[: rows.size]
        if self._uncovered.size:  # columns no region moves: base neutral, change 0
            row[:, self._uncovered] = self._neutral[self._uncovered]
        w = state.pose_w[rows][:, None]
        if last is not None:  # (k, 2 R): a face's hop, one item
            both = last.take(rows, axis=0)
            hop_prev, hop_cur = both[:, : len(self._poses)], both[:, len(self._poses) :]
        else:
            hop_prev = state.pose_prev.take(rows, axis=0)  # (k, R)
            hop_cur = state.pose_cur.take(rows, axis=0)
        # region by region, blend(base, delta, w) as IdleTables.hop builds them:
        # the same float32 operations per value, without whole-face rows
        for j, (cols, poses) in enumerate(zip(self._cols, self._poses, strict=True)):
            a = poses.take(hop_prev[:, j], axis=0)
            d = poses.take(hop_cur[:, j], axis=0)
            d -= a
            d *= w
            d += a
            row[:, cols] = d
        return row

    def _check_out(self, state: IdleState, out: np.ndarray) -> None:
        n = state.n
        if out.shape != (n, self.n_landmarks, 2) or not out.flags.c_contiguous:
            raise SynthesisError(
                f"expected a C-contiguous pose array of shape {(n, self.n_landmarks, 2)}, "
                f"got {out.shape}",
                param="out",
            )

    def tables(self) -> IdleTables:
        """The node pose tables idle poses are made from (what a bake's face pass needs)."""
        return IdleTables(self._neutral, tuple(self._cols), tuple(self._poses))

    # -- helpers -------------------------------------------------------------------

    def _scratch(self, n: int) -> np.ndarray:
        """A reused (n,) float64 buffer and (``_flags``) an (n,) bool one: no fresh
        pages per tick."""
        if self._buf.shape != (n,):
            self._buf, self._flags = np.empty(n), np.empty(n, bool)
        return self._buf

    def _scratch_flags(self, n: int) -> np.ndarray:
        self._scratch(n)
        return self._flags

    def _weights(self, state: IdleState, rows: np.ndarray) -> np.ndarray:
        """Smoothstep blend weights (float32) of the current hops of ``rows``."""
        # in place through the gathered rows (38k moving faces at 100k: no fresh
        # temporaries), the same operations as u * u * (3.0 - 2.0 * u)
        t = state.t[rows]
        t *= 1.0 / self.move_s
        u = np.minimum(t, 1.0, out=t).astype(np.float32)
        w = np.multiply(u, u)
        u *= 2.0
        np.subtract(3.0, u, out=u)
        w *= u
        return w

    def _rebase(
        self, state: IdleState, rows: np.ndarray, hop: tuple[np.ndarray, np.ndarray] | None = None
    ) -> None:
        """Start the current hop of ``rows``: its reach (largest coordinate change).
        ``hop``: its (prev, cur) nodes (R, k), if the caller has them."""
        if self._pairs is not None and rows.size:  # every region's pairs in one table
            self._state_reach(state, rows, hop)
        else:
            self._region_reach(state, rows)
        state.written[rows] = 0.0  # the hop starts where the last one was written to end
        state.marked[rows] = False  # pose_prev/pose_cur still hold the last write's hop

    def _state_reach(
        self, state: IdleState, rows: np.ndarray, hop: tuple[np.ndarray, np.ndarray] | None
    ) -> None:
        """``_rebase``'s reach, every region's pairs looked up at once (R, k)."""
        if hop is None:
            hops = _halves(state.prev.T, state.cur.T)
            if hops is not None:
                both = hops.take(rows, axis=0).T  # (2 R, k)
                prev, cur = both[: len(both) // 2], both[len(both) // 2 :]
            else:
                flat = rows + state.n * self._regions
                prev, cur = _gather(state.prev, rows, flat), _gather(state.cur, rows, flat)
        else:
            prev, cur = hop
        pair = prev * self._n_nodes[:, None]
        pair += cur
        pair += self._pair_off[:, None]
        got = self._pairs.take(pair)
        miss = np.flatnonzero(got < 0)
        if miss.size:  # a pair's reach is its own: computed once, the same bits
            mr, mk = np.divmod(miss, rows.size)
            for r in distinct(mr).tolist():
                m = mk[mr == r]
                got[r, m] = self._pairs[pair[r, m]] = _hop_reach(
                    self._poses[r], prev[r, m], cur[r, m]
                )
        # max over regions (>= 0): what np.maximum from zeros region by region gives
        state.reach[rows] = got.max(axis=0)

    def _region_reach(self, state: IdleState, rows: np.ndarray) -> None:
        reach = np.zeros(rows.size, np.float32)
        for r, poses in enumerate(self._poses):
            prev, cur = state.prev[r][rows], state.cur[r][rows]
            known = self._reach[r]
            if known is None:
                np.maximum(reach, _hop_reach(poses, prev, cur), out=reach)
                continue
            got = known[prev, cur]
            miss = np.flatnonzero(got < 0)
            if miss.size:  # a pair's reach is its own: computed once, the same bits
                got[miss] = known[prev[miss], cur[miss]] = _hop_reach(poses, prev[miss], cur[miss])
            np.maximum(reach, got, out=reach)
        state.reach[rows] = reach

    def _draw_intervals(self, rng: np.random.Generator, shape) -> np.ndarray:
        return np.maximum(rng.uniform(0.5, 1.5, shape) * self.hop_interval_s, self.move_s)

    def _region_index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise SynthesisError(
                f"unknown region {name!r} (known: {', '.join(self.names)})", param="nodes"
            ) from None

    def _check_nodes(self, r: int, v: np.ndarray) -> np.ndarray:
        bad = (v < 0) | (v >= self.n_nodes[r])
        if bad.any():
            raise SynthesisError(
                f"unknown node {int(v[bad][0])} in region {self.names[r]!r} "
                f"(the graph has nodes 0..{self.n_nodes[r] - 1})",
                param="nodes",
            )
        return v

    def node_array(self, nodes: dict[str, np.ndarray]) -> np.ndarray:
        """(R, n) int64 nodes in the graphs' region order from region -> (n,) nodes."""
        missing = [name for name in self.names if name not in nodes]
        if missing:
            raise SynthesisError(
                f"no start nodes for region(s) {', '.join(missing)}", param="nodes"
            )
        for name in nodes:
            self._region_index(name)
        rows = [np.asarray(nodes[name], dtype=np.int64).reshape(-1) for name in self.names]
        if len({len(v) for v in rows}) != 1:
            raise SynthesisError("start nodes of different lengths per region", param="nodes")
        return np.stack([self._check_nodes(r, v) for r, v in enumerate(rows)])


@dataclass(frozen=True, slots=True)
class IdleTables:
    """Absolute node poses per region: all an idle pose is made of.

    Attributes
    ----------
    neutral : ndarray, shape (2 L,), float32
        The mean neutral face, flattened (x, y per landmark).
    cols : tuple of slice or ndarray, shape (2 Lr,), int64
        Per region, its columns of a flat pose (``column_index``).
    poses : tuple of ndarray, shape (N_r, 2 Lr), float32
        Per region, the absolute pose of each of its graph nodes.
    """

    neutral: np.ndarray
    cols: tuple[slice | np.ndarray, ...]
    poses: tuple[np.ndarray, ...]

    def hop(self, prev: np.ndarray, cur: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Start pose and pose change (k, 2 L) of hops ``prev`` -> ``cur`` (R, k) nodes."""
        k = prev.shape[1]
        base = np.empty((k, self.neutral.size), np.float32)
        delta = np.empty_like(base)
        self.hop_into(prev, cur, base, delta)
        return base, delta

    def hop_into(
        self, prev: np.ndarray, cur: np.ndarray, base: np.ndarray, delta: np.ndarray
    ) -> None:
        """``hop`` written into ``base`` and ``delta`` (k, 2 L) float32."""
        base[:] = self.neutral
        delta[:] = 0.0
        for r, (cols, poses) in enumerate(zip(self.cols, self.poses, strict=True)):
            a = poses.take(prev[r], axis=0)
            base[:, cols] = a
            delta[:, cols] = poses.take(cur[r], axis=0) - a


def _halves(first: np.ndarray, second: np.ndarray) -> np.ndarray | None:
    """The (n, 2 m) array whose row i is ``first[i]`` then ``second[i]``, when the two
    (n, m) arrays are the halves ``[:, 0]`` and ``[:, 1]`` of one C-contiguous (n, 2, m)
    array (``IdleMotion.start`` makes them so); else None (the separate paths).

    A face's two halves are then gathered and put as one item (``take``/``put_rows``),
    one cache miss a face instead of one a half; a half's own ``take`` would copy the
    whole strided half first.
    """
    base = first.base
    if base is None or second.base is not base or base.ndim != 3 or base.shape[1] != 2:
        return None
    if not base.flags.c_contiguous or base.shape[2] == 0:
        return None
    if first.shape != (base.shape[0], base.shape[2]) or first.strides != base.strides[::2]:
        return None
    if second.shape != first.shape or second.strides != first.strides:
        return None
    at = base.__array_interface__["data"][0]
    if first.__array_interface__["data"][0] != at:
        return None
    if second.__array_interface__["data"][0] != at + base.strides[1]:
        return None
    return base.reshape(base.shape[0], -1)


def _gather(col: np.ndarray, rows: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """(R, k) ``col[:, rows]`` of an (R, n) column; ``flat`` (R, k) is ``rows + n r``.

    A view of face-major storage (``IdleMotion.start`` makes them) gathers whole
    faces, one cache line each; a C-ordered column through its flat index (take on a
    strided array would copy it whole first).
    """
    fm = col.T
    if fm.flags.c_contiguous:
        return fm.take(rows, axis=0).T  # take: ~5x fancy indexing on (k, R) rows
    if col.flags.c_contiguous:
        return col.take(flat)
    return np.take(col, rows, axis=1)


def _scatter(col: np.ndarray, rows: np.ndarray, flat: np.ndarray, values: np.ndarray) -> None:
    """``col[:, rows] = values`` (R, k), as ``_gather`` reads."""
    fm = col.T
    if fm.flags.c_contiguous:
        put_rows(fm, rows, values.T)
    elif col.flags.c_contiguous:
        col.put(flat, values)
    else:
        col[:, rows] = values


def put_rows(table: np.ndarray, rows: np.ndarray, values: np.ndarray) -> None:
    """``table[rows] = values`` for a C-contiguous (n, m) ``table``, ``values`` (k, m):
    each row put as one item (~3x the fancy assignment of short rows)."""
    if not table.flags.c_contiguous or table.ndim != 2:
        table[rows] = values
        return
    item = np.dtype((np.void, table.dtype.itemsize * table.shape[1]))
    src = np.ascontiguousarray(values, dtype=table.dtype)
    np.put(table.view(item).reshape(-1), rows, src.view(item).reshape(-1))


def _hop_reach(poses: np.ndarray, prev: np.ndarray, cur: np.ndarray) -> np.ndarray:
    """(k,) float32 largest coordinate change of hops ``prev`` -> ``cur`` (k,) nodes of
    a region whose node poses are ``poses`` (N_r, 2 Lr)."""
    a, b = poses.take(prev, axis=0), poses.take(cur, axis=0)
    b -= a  # as IdleTables.hop computes the change
    return np.abs(b).max(axis=1, initial=0.0)


def column_index(cols: np.ndarray) -> slice | np.ndarray:
    """``cols`` (m,) as a slice when contiguous (assignments through a slice are faster)."""
    cols = np.asarray(cols, dtype=np.int64)
    if cols.size and bool(np.all(np.diff(cols) == 1)):
        return slice(int(cols[0]), int(cols[-1]) + 1)
    return cols


def blend(base: np.ndarray, delta: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Idle poses ``base + w * delta``: base, delta (k, 2 L) float32 (delta reused), w (k,)."""
    delta *= w[:, None]
    delta += base
    return delta


def _candidates(nb: Neighbours, disp: np.ndarray, max_px: float) -> tuple[np.ndarray, np.ndarray]:
    """CSR of each node's neighbours sharing a label with it, within ``max_px`` of it."""
    n = len(nb.indptr) - 1
    rows = np.repeat(np.arange(n), np.diff(nb.indptr))
    cols = nb.indices
    share = (nb.labels[rows] & nb.labels[cols]).any(axis=1)
    dist = np.linalg.norm(disp[rows] - disp[cols], axis=-1).mean(axis=1)
    keep = share & (dist <= max_px)
    counts = np.bincount(rows[keep], minlength=n)
    return np.concatenate([[0], np.cumsum(counts)]).astype(np.int64), cols[keep]
