"""Timing recovery (paper sec. 5, steps 1-3) for one region graph.

Step 1: a node stands for ``merge_count`` consecutive sample frames, so a walked node
becomes that many poses, spread about the node's pose along its mean velocity
(oriented along the walk: a node that merges forward and reversed frames has its
velocity flipped to point where the path goes). Step 2: the walk is stretched to the
neutral-to-peak length the peak node remembers (or, between two expressions, a length
estimated from both). Step 3 lives in the synthesiser: every region is resampled to
one common length so region peaks coincide (the paper takes the longest region's;
``Synthesizer`` defaults to a precision-weighted mean, see its ``length_rule``).
"""

from __future__ import annotations

import warnings
from functools import lru_cache

import numpy as np


class RegionTiming:
    """Per-node pose runs and lengths of one ``RegionGraph``, precomputed once.

    Parameters
    ----------
    graph : RegionGraph
        Uses ``disp`` (N, Lr, 2), ``vel`` (N, Lr, 2), ``merge_count`` (N,), ``peak``
        (N, K), ``peak_len_mean`` and ``peak_len_std`` (N, K).
    """

    def __init__(self, graph) -> None:
        disp = np.asarray(graph.disp, dtype=np.float32)
        vel = np.asarray(graph.vel, dtype=np.float32)
        self.disp = disp
        self.vel = vel
        self.counts = np.maximum(1, np.rint(np.asarray(graph.merge_count))).astype(np.int64)
        self.starts = np.concatenate([[0], np.cumsum(self.counts)[:-1]]).astype(np.int64)
        total = int(self.counts.sum())
        node_of = np.repeat(np.arange(len(self.counts)), self.counts)
        j = np.arange(total) - self.starts[node_of]
        offset = (j - (self.counts[node_of] - 1) / 2.0).astype(np.float32)[:, None, None]
        # rows 0..M-1: spread along +vel; rows M..2M-1: along -vel (walked backwards).
        self.runs = np.concatenate(
            [disp[node_of] + vel[node_of] * offset, disp[node_of] - vel[node_of] * offset]
        )
        self.n_run = total
        self.counts_list = self.counts.tolist()  # for ``sequence``'s index lists
        self.starts_list = self.starts.tolist()
        self.norm = np.sqrt((disp.astype(np.float64) ** 2).sum(axis=(1, 2)))
        self.mean_disp = np.linalg.norm(disp, axis=-1).mean(axis=1)  # (N,) mean landmark px
        peak = np.asarray(graph.peak, dtype=bool)
        self.peak = peak
        self.len_mean = np.where(peak, np.asarray(graph.peak_len_mean, np.float64), np.nan)
        std = np.where(peak, np.asarray(graph.peak_len_std, np.float64), np.nan)
        # A peak met by one sample has no spread of its own: borrow the spread of the
        # label's peak lengths in this region (sec. 5.1 draws durations from it).
        with warnings.catch_warnings():  # all-nan columns/rows: no peak of that label
            warnings.simplefilter("ignore", RuntimeWarning)
            label_std = np.nan_to_num(np.nanstd(self.len_mean, axis=0))
            self.node_len = np.nanmean(self.len_mean, axis=1)  # (N,) nan where no peak
        self.len_std_own = np.nan_to_num(std)  # (N, K) the peak's own spread (0 if 1 sample)
        self.len_std = np.where(peak & ~(std > 0), label_std[None, :], self.len_std_own)

    def sequence(self, path: np.ndarray) -> np.ndarray:
        """Step 1: the poses of a walk, shape (n, Lr, 2) float32.

        The first and last nodes contribute only the half of their run that lies
        inside the walk, and the walk starts and ends exactly on their poses, so
        consecutive clips join without a jump.
        """
        path = np.asarray(path, dtype=np.int64)
        if path.size == 1:
            return self.disp[path]
        nodes = path.tolist()
        # each node's direction of travel: the next pose less the previous one (the
        # ends: their neighbour less themselves), as two takes of the node poses
        # (take: the rows of [] at a third of the cost) and one difference
        ahead = self.disp.take(nodes[1:] + nodes[-1:], axis=0)
        ahead -= self.disp.take(nodes[:1] + nodes[:-1], axis=0)
        backwards = ((self.vel.take(nodes, axis=0) * ahead).sum(axis=(1, 2)) < 0).tolist()
        # the run rows of each node (its own run, or the reversed copy when walked
        # backwards), as Python ints: a walk is a few nodes, so this is cheaper than
        # the numpy calls (cumsum, repeat, arange) that give the same indices
        counts = self.counts_list
        starts = self.starts_list
        idx = []
        for v, back in zip(nodes, backwards, strict=True):
            first = starts[v] + (self.n_run if back else 0)
            idx.extend(range(first, first + counts[v]))
        head = (counts[nodes[0]] - 1) // 2
        tail = (counts[nodes[-1]] - 1) // 2
        seq = self.runs.take(idx[head : len(idx) - tail], axis=0)
        seq[0] = self.disp[nodes[0]]
        seq[-1] = self.disp[nodes[-1]]
        return seq

    def n_poses(self, path: np.ndarray) -> int:
        """Length of ``sequence(path)`` without building it."""
        counts = self.counts[np.asarray(path, dtype=np.int64)]
        if counts.size == 1:
            return 1
        return int(counts.sum() - (counts[0] - 1) // 2 - (counts[-1] - 1) // 2)

    def neutral_to(self, node: int, fallback: float) -> float:
        """Frames from neutral to ``node``: its mean peak length, else ``fallback``."""
        v = self.node_len[node]
        return float(v) if np.isfinite(v) else float(fallback)

    def transition_length(self, path: np.ndarray, len_source: float, len_target: float) -> float:
        """Step 2 for a walk between two expressions (peak-to-peak, back to neutral).

        The node of the walk closest to neutral says how much of each expression the
        walk passes through: ``a_s`` of the source is undone and ``a_t`` of the target
        built up (1 when the walk goes through neutral, 0 at the expression's own pose),
        and the length is ``a_s * len_source + a_t * len_target``.
        """
        norms = self.norm[np.asarray(path, dtype=np.int64)]
        closest = norms.min()
        a_s = 1.0 - min(closest / norms[0], 1.0) if norms[0] > 0 else 0.0
        a_t = 1.0 - min(closest / norms[-1], 1.0) if norms[-1] > 0 else 0.0
        return a_s * len_source + a_t * len_target


#: A region whose mean landmark displacement never reaches this (px) has no peak.
STILL_PX = 0.25
#: Displacements within this share of a region's largest, or within ``PEAK_TOL_PX``
#: (far below tracker precision, ~1 px), count as its peak.
PEAK_TOL = 0.01
PEAK_TOL_PX = 0.05


def peak_frame(mag: np.ndarray) -> int | None:
    """Peak frame of a region's displacement curve ``mag`` (T,): the last frame at its top.

    The last frame within ``PEAK_TOL`` (relative) or ``PEAK_TOL_PX`` of the largest
    value, so a region that reaches its pose early and holds it peaks at the end, while
    one that overshoots and comes back peaks where it overshot. None for a region that
    stays still (below ``STILL_PX``).
    """
    top = float(mag.max())
    if top < STILL_PX:
        return None
    return int(np.flatnonzero(mag >= top - max(top * PEAK_TOL, PEAK_TOL_PX))[-1])


def peak_frames(mag: np.ndarray) -> np.ndarray:
    """``peak_frame`` of every column of ``mag`` (T, R) at once: (R,) int, -1 if still."""
    top = mag.max(axis=0)
    hit = mag >= (top - np.maximum(top * PEAK_TOL, PEAK_TOL_PX))
    last = mag.shape[0] - 1 - np.argmax(hit[::-1], axis=0)
    return np.where(top < STILL_PX, -1, last)


def resample(seq: np.ndarray, n: int) -> np.ndarray:
    """Linear resampling in time of (m, ...) to (n, ...), keeping both ends."""
    m = seq.shape[0]
    if m == n:
        return seq
    if m == 1:
        return np.repeat(seq, n, axis=0)
    i0, i1, w = resample_index(m, n)
    a = seq.take(i0, axis=0)  # the rows seq[i0] gives, with less indexing overhead
    return a + (seq.take(i1, axis=0) - a) * w.reshape((n,) + (1,) * (seq.ndim - 1))


@lru_cache(maxsize=4096)
def resample_index(m: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``resample``'s frames and weights from m to n frames (m >= 2), cached per (m, n):
    the two source frames (n,) int64 and the float32 weight (n,) of the second.
    Clips come in a few dozen lengths, so the table stays small."""
    pos = np.linspace(0.0, m - 1, n)
    i0 = np.minimum(pos.astype(np.int64), m - 2)
    w = (pos - i0).astype(np.float32)
    out = (i0, i0 + 1, w)
    for a in out:
        a.setflags(write=False)
    return out
