"""``FaceTable.offset``: clip-start blend offsets, kept only while a face blends.

A clip's first ``BLEND_FRAMES`` fade from the pose the face had when it started
(``play_clips``); afterwards the offset is never read again. A dense (N, L, 2) column
held 544 bytes per face for the few faces in their blend; this holds one int32 slot
per face and a pool row per face in its blend.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Pool rows a fresh pool holds (it doubles when full).
START_SLOTS = 64


class BlendOffsets:
    """Reads as the (N, L, 2) float32 column it replaces: ``offsets[rows]`` and
    ``offsets[rows] = values`` index faces; ``np.asarray(offsets)`` is the dense
    column. A face whose blend is over (``end``, ``release``) reads 0.

    Attributes
    ----------
    slot : (N,) int32 pool row of each face (0: none; pool row 0 stays 0).
    pool : (M, L, 2) float32 offsets of the faces in their blend.
    owner : (M,) int64 face of each pool row (-1: free; a freed row keeps its values).
    """

    def __init__(self, n: int, n_landmarks: int) -> None:
        self.shape = (int(n), int(n_landmarks), 2)
        self.dtype = np.dtype(np.float32)
        self.slot = np.zeros(n, np.int32)
        self.pool = np.zeros((START_SLOTS, n_landmarks, 2), np.float32)
        self.owner = np.full(START_SLOTS, -1, np.int64)
        self._free = np.arange(START_SLOTS - 1, 0, -1, dtype=np.int32)  # a stack; 0 is kept
        self._n_free = START_SLOTS - 1
        self._scratch = np.zeros((2, 0, n_landmarks, 2), np.float32)  # ``start``'s

    def __len__(self) -> int:
        return self.shape[0]

    @property
    def ndim(self) -> int:
        return 3

    @property
    def nbytes(self) -> int:
        """Bytes held (not the dense column's)."""
        held = self.slot, self.pool, self.owner, self._free, self._scratch
        return sum(a.nbytes for a in held)

    def __getitem__(self, rows: Any) -> np.ndarray:
        return self.pool[self.slot[rows]]

    def __setitem__(self, rows: Any, values: Any) -> None:
        """Set the offsets of faces ``rows`` (distinct), giving pool rows to new ones."""
        rows = self._rows(rows)
        slots = self.slot[rows]
        new = np.flatnonzero(slots == 0)
        if new.size:
            if new.size > 1 and not _distinct(rows[new]):
                raise ValueError("BlendOffsets: the rows set at once must be distinct")
            got = self._take(new.size)
            slots[new] = got
            self.slot[rows[new]] = got
            self.owner[got] = rows[new]
        self.pool[slots] = np.broadcast_to(values, (rows.size, *self.shape[1:]))

    def start(self, rows: np.ndarray, pose: np.ndarray, frames: np.ndarray, at: np.ndarray) -> None:
        """Set the offsets of faces ``rows`` (k,) (distinct) to ``pose[rows] -
        frames[at]`` (``pose`` (N, L, 2), ``frames`` (F, L, 2) float32, ``at`` (k,)):
        a clip's start, the same float32 bits as the expression, through reused
        buffers (two (k, L, 2) gathers a tick, fresh, cost page faults at 100k)."""
        k = len(rows)
        if self._scratch.shape[1] < k:
            self._scratch = np.empty(
                (2, max(k, 2 * self._scratch.shape[1]), *self.shape[1:]), np.float32
            )
        p, q = self._scratch[0, :k], self._scratch[1, :k]
        np.take(pose, rows, axis=0, out=p)
        np.take(frames, at, axis=0, out=q)
        np.subtract(p, q, out=p)
        slots = self.claim(rows)  # before ``self.pool`` is read: a claim may grow it
        self.pool[slots] = p

    def claim(self, rows: np.ndarray) -> np.ndarray:
        """Pool rows (k,) int32 of faces ``rows`` (k,) (distinct), giving new faces one:
        ``self[rows] = values`` is ``pool[claim(rows)] = values`` (``start``, and
        ``PlayingPoses.start`` writes them a chunk at a time). Read ``pool`` after the
        call (a claim may grow it)."""
        # without ``__setitem__``'s index normalising; a face named twice is found by
        # its slot (the later write wins) rather than by a sort
        slots = self.slot[rows]
        new = np.flatnonzero(slots == 0)
        if new.size:
            got = self._take(new.size)
            fresh = rows[new]
            self.slot[fresh] = got
            if new.size > 1 and bool((self.slot[fresh] != got).any()):
                self.slot[fresh] = 0
                self._push(got)  # the free stack as it was
                raise ValueError("BlendOffsets: the rows set at once must be distinct")
            slots[new] = got
            self.owner[got] = fresh
        return slots

    def take(self, rows: np.ndarray, out: np.ndarray) -> np.ndarray:
        """``out`` (k, L, 2) = the offsets of faces ``rows`` (k,)."""
        return np.take(self.pool, self.slot[rows], axis=0, out=out)

    def crowded(self) -> bool:
        """Whether under a quarter of the pool is free (time to ``end`` blends: a blend
        that is over is never read, so it can wait until its row is wanted)."""
        return 4 * self._n_free < len(self.pool)

    def end(self, cursor: np.ndarray, blend_frames: float) -> None:
        """Release the faces whose cursor (N,) reached ``blend_frames`` (blend over)."""
        used = np.flatnonzero(self.owner >= 0)
        if used.size:
            rows = self.owner[used]
            self.release(rows[cursor[rows] >= blend_frames])

    def release(self, rows: np.ndarray) -> None:
        """Drop the offsets of faces ``rows`` (they read 0 from now on)."""
        slots = self.slot[self._rows(rows)]
        slots = slots[slots != 0]
        if not slots.size:
            return
        if slots.size > 1:  # a face named twice frees its row once
            freed = np.zeros(len(self.pool), bool)
            freed[slots] = True
            slots = np.flatnonzero(freed).astype(np.int32)
        self.slot[self.owner[slots]] = 0
        self.owner[slots] = -1  # the pool row keeps its values until it is reused
        self._push(slots)

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        dense = self.pool[self.slot]
        return dense if dtype is None else dense.astype(dtype, copy=False)

    def copy(self) -> np.ndarray:
        """The dense (N, L, 2) column."""
        return np.asarray(self)

    def astype(self, dtype: Any, copy: bool = True) -> np.ndarray:
        return np.asarray(self).astype(dtype, copy=False)

    def _rows(self, rows: Any) -> np.ndarray:
        """Face indices (k,) int64 of an index (int, slice, int or bool array)."""
        if isinstance(rows, slice):
            return np.arange(*rows.indices(self.shape[0]))
        rows = np.asarray(rows)
        return np.flatnonzero(rows) if rows.dtype == bool else rows.reshape(-1).astype(np.int64)

    def _take(self, k: int) -> np.ndarray:
        while self._n_free < k:
            self._grow()
        self._n_free -= k
        return self._free[self._n_free : self._n_free + k][::-1].copy()

    def _push(self, slots: np.ndarray) -> None:
        while self._n_free + slots.size > self._free.size:
            self._free = np.concatenate([self._free, np.zeros_like(self._free)])
        self._free[self._n_free : self._n_free + slots.size] = slots[::-1]
        self._n_free += slots.size

    def _grow(self) -> None:
        m = len(self.pool)
        # zeros then a copy of the old rows: the new half's pages are mapped when rows
        # are handed out (a concatenate writes it all, page faults in the tick)
        pool = np.zeros((2 * m, *self.pool.shape[1:]), np.float32)
        pool[:m] = self.pool
        self.pool = pool
        self.owner = np.concatenate([self.owner, np.full(m, -1, np.int64)])
        self._push(np.arange(m, 2 * m, dtype=np.int32))


def _distinct(rows: np.ndarray) -> bool:
    """Whether ``rows`` (k,) holds no row twice: one pass where they are sorted, a sort
    otherwise (``np.unique``'s hash table costs ten times more at a tick's 1k rows)."""
    if bool(np.all(rows[1:] > rows[:-1])):
        return True
    s = np.sort(rows)
    return not bool(np.any(s[1:] == s[:-1]))
