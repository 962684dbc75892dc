"""Who stands within each character's perception radius: kept, built block by block.

Positions and radii are written once, when the world is built, so each row's
neighbours never change. ``Neighbours.of(rows)`` answers what
``tree.query_ball_point(position[rows], radius[rows], return_sorted=True)`` answers
less each row itself (the same call, made once per block of ``BLOCK`` rows the first
time a row of the block asks), as flat arrays: no Python list or int per neighbour
per tick, where a blast's 10,000 performers cost tens of milliseconds of them.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.spatial import cKDTree

from sim.unique import distinct

#: Rows per block: a block's neighbours are found the first time one of them is asked for.
BLOCK = 4096


class Neighbours:
    """The sorted neighbours (itself left out) of every row, within the row's radius.

    Parameters
    ----------
    tree : the spatial index over ``position`` (float64 copies of it).
    position : ndarray, shape (N, 2), float32
    radius : ndarray, shape (N,), float32

    Memory: 4 bytes per neighbour and 12 per row, for the blocks asked for so far.
    """

    def __init__(self, tree: cKDTree, position: np.ndarray, radius: np.ndarray) -> None:
        self.tree, self.position, self.radius = tree, position, radius
        n = len(radius)
        self.start = np.zeros(n, np.int64)  # into ``flat``
        self.count = np.zeros(n, np.int32)
        self.built = np.zeros((n + BLOCK - 1) // BLOCK, bool)
        self.flat = np.zeros(0, np.int32)
        self.used = 0
        self.complete = False  # every block built: nothing left to look up

    def of(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every row's neighbours, row after row: (lens (k,), neighbours (sum lens,)),
        both int64; ``rows`` (k,) int64."""
        if not self.complete:
            blocks = distinct(rows // BLOCK)
            missing = blocks[~self.built[blocks]]
            for b in missing.tolist():
                self._build(b)
            self.complete = bool(self.built.all())
        lens = self.count.take(rows).astype(np.int64)
        ends = lens.cumsum()
        total = int(ends[-1]) if len(ends) else 0
        # position in ``flat`` of each neighbour: its row's start plus its rank in the row
        at = np.arange(total, dtype=np.int64)
        at += (self.start.take(rows) - (ends - lens)).repeat(lens)
        return lens, self.flat.take(at).astype(np.int64)

    def _build(self, block: int) -> None:
        lo, hi = block * BLOCK, min((block + 1) * BLOCK, len(self.radius))
        near = self.tree.query_ball_point(
            self.position[lo:hi].astype(np.float64), self.radius[lo:hi], return_sorted=True
        )
        lens = np.fromiter(map(len, near), np.int64, len(near))
        got = np.fromiter(itertools.chain.from_iterable(near), np.int32, int(lens.sum()))
        own = np.arange(hi - lo).repeat(lens)  # each answer's row in the block
        itself = got == own + lo
        got = got[~itself]
        lens -= np.bincount(own[itself], minlength=hi - lo)
        need = self.used + len(got)
        if need > len(self.flat):  # grow by doubling: blocks arrive one by one
            grown = np.zeros(max(need, 2 * len(self.flat)), np.int32)
            grown[: self.used] = self.flat[: self.used]
            self.flat = grown
        self.flat[self.used : need] = got
        self.start[lo:hi] = self.used + np.cumsum(lens) - lens
        self.count[lo:hi] = lens
        self.used = need
        self.built[block] = True
