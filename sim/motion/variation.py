"""Variation (paper sec. 5.1): neighbour tables and the random choices of one clip.

Two kinds of node swap, both through the caller's ``np.random.Generator``:

- an interior node of a walk may be swapped for a graph neighbour (an edge either
  way) that carries the clip's label: a slightly different pose on the way;
- the peak a walk ends in may be swapped for one of the nearest peaks (in pose) of the
  same label: another sample's version of the expression. Graph edges rarely join two
  peaks (samples end there), so "neighbour" means nearest in pose for peaks.

Durations are drawn from the peak's normal distribution (``draw_z`` gives the shared
standard-normal draw; each region scales it by its own peak's spread).
"""

from __future__ import annotations

import numpy as np

#: Standard-normal duration draws are clipped to this many standard deviations, so a
#: rare draw cannot make a clip implausibly fast (or slow).
Z_CLIP = 2.0
#: Nearest same-label peaks a peak may be swapped for.
PEAK_ALTERNATIVES = 64


def draw_z(rng: np.random.Generator) -> float:
    """One standard-normal draw, clipped to ``[-Z_CLIP, Z_CLIP]``."""
    return min(max(float(rng.standard_normal()), -Z_CLIP), Z_CLIP)  # np.clip on a float


class Neighbours:
    """Undirected neighbour lists of one region graph, filtered by label on demand.

    Parameters
    ----------
    graph : RegionGraph
        Uses ``edges`` (N, N), ``labels`` (N, K), ``peak`` (N, K) and ``disp``.
    """

    def __init__(self, graph) -> None:
        adj = graph.edges.tocsr()
        adj = (adj + adj.T).tocsr()
        adj.setdiag(0)
        adj.eliminate_zeros()
        adj.sort_indices()
        self.indptr = adj.indptr.astype(np.int64)
        self.indices = adj.indices.astype(np.int64)
        self.labels = np.asarray(graph.labels, dtype=bool)
        self.peak = np.asarray(graph.peak, dtype=bool)
        self.disp = np.asarray(graph.disp, dtype=np.float32)
        self._by_label: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._lists: dict[int, list[list[int]]] = {}
        self._peak_alt: dict[int, dict[int, np.ndarray]] = {}
        self._peak_alt_lists: dict[tuple[int, int], list[int]] = {}

    def with_label(self, label: int) -> tuple[np.ndarray, np.ndarray]:
        """CSR ``(indptr, indices)`` of the neighbours that carry label index ``label``."""
        hit = self._by_label.get(label)
        if hit is None:
            keep = self.labels[self.indices, label]
            n = len(self.indptr) - 1
            rows = np.repeat(np.arange(n), np.diff(self.indptr))
            counts = np.bincount(rows[keep], minlength=n)
            indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
            hit = (indptr, self.indices[keep])
            self._by_label[label] = hit
        return hit

    def label_lists(self, label: int) -> list[list[int]]:
        """``with_label``'s neighbours as one Python list per node (read them only):
        what ``Synthesizer`` picks swaps from, built once per label."""
        hit = self._lists.get(label)
        if hit is None:
            indptr, indices = self.with_label(label)
            flat, bounds = indices.tolist(), indptr.tolist()
            hit = [flat[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
            self._lists[label] = hit
        return hit

    def pick(
        self, table: tuple[np.ndarray, np.ndarray], nodes: np.ndarray, u: np.ndarray
    ) -> np.ndarray:
        """A neighbour of each of ``nodes`` chosen by ``u`` in [0, 1); no neighbour: kept.

        Parameters
        ----------
        table : (indptr, indices) from ``with_label`` (or the unfiltered lists)
        nodes : ndarray, shape (m,), int
        u : ndarray, shape (m,), float in [0, 1)
        """
        indptr, indices = table
        lo = indptr[nodes]
        deg = indptr[nodes + 1] - lo
        has = deg > 0
        j = lo + np.minimum((u * deg).astype(np.int64), np.maximum(deg - 1, 0))
        return np.where(has, indices[np.where(has, j, 0)] if indices.size else nodes, nodes)

    def peak_alternatives(self, node: int, label: int) -> np.ndarray:
        """The nearest (in pose) other peaks of ``label``, shape (<= PEAK_ALTERNATIVES,)."""
        table = self._peak_alt.get(label)
        if table is None:
            peaks = np.flatnonzero(self.peak[:, label])
            d = self.disp[peaks].reshape(len(peaks), -1)
            dist = np.sqrt(((d[:, None] - d[None]) ** 2).sum(-1))
            np.fill_diagonal(dist, np.inf)
            order = np.argsort(dist, axis=1)[:, :PEAK_ALTERNATIVES]
            table = {
                int(p): peaks[o[np.isfinite(dist[i, o])]]
                for i, (p, o) in enumerate(zip(peaks, order, strict=True))
            }
            self._peak_alt[label] = table
        return table.get(int(node), np.empty(0, dtype=np.int64))

    def peak_alternative_list(self, node: int, label: int) -> list[int]:
        """``peak_alternatives`` as a Python list (read it only), kept per (node, label):
        what ``Synthesizer`` picks a peak swap from, once per base otherwise."""
        key = (int(node), label)
        hit = self._peak_alt_lists.get(key)
        if hit is None:
            hit = self._peak_alt_lists[key] = self.peak_alternatives(*key).tolist()
        return hit
