"""Shortest paths through one region graph, with cached shortest-path trees.

Each request runs ``scipy.sparse.csgraph.dijkstra`` once per *source* node and keeps
the tree (distances and predecessors); later requests from the same source, for any
target, are a dictionary lookup. The crowd asks from few sources (the neutral source,
peaks, the nodes idle motion hops between), so a bounded LRU of trees stays small.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
from scipy.sparse.csgraph import dijkstra

from sim.data.labels import LABELS
from sim.errors import SynthesisError

#: Trees kept per region before the least recently used one is dropped.
MAX_TREES = 2048


class RegionPaths:
    """Dijkstra over one ``RegionGraph``'s directed similarity edges.

    Parameters
    ----------
    graph : RegionGraph
        Needs ``name``, ``edges`` (N, N) csr with weights > 0 and ``peak`` (N, K) bool.
    max_trees : int
        Cached shortest-path trees (one per source node) before LRU eviction.
    """

    def __init__(self, graph, max_trees: int = MAX_TREES) -> None:
        self.name: str = graph.name
        # float64 CSR up front: dijkstra would otherwise convert (copy) it on every run.
        self.edges = graph.edges.tocsr().astype(np.float64)
        self.n_nodes = int(self.edges.shape[0])
        self.peak = np.asarray(graph.peak, dtype=bool)
        self.max_trees = max_trees
        self._trees: OrderedDict[int, tuple[np.ndarray, np.ndarray]] = OrderedDict()
        # per source node, so that evicting a tree drops its paths in one step
        self._paths: dict[int, dict[int, np.ndarray]] = {}
        self._nearest: dict[int, dict[int, int]] = {}
        self.dijkstra_runs = 0  # for tests and benchmarks: how often the cache missed

    def check_node(self, node: int) -> int:
        """Return ``node`` as int, or raise ``SynthesisError`` if the graph lacks it."""
        n = int(node)
        if n != node or not 0 <= n < self.n_nodes:
            raise SynthesisError(
                f"unknown node {node!r} in region {self.name!r} "
                f"(the graph has nodes 0..{self.n_nodes - 1})",
                param="start",
            )
        return n

    def tree(self, source: int) -> tuple[np.ndarray, np.ndarray]:
        """Shortest-path tree from ``source``.

        Returns
        -------
        dist : ndarray, shape (N,), float64
            Summed eq. 1 similarity to every node (inf where unreachable).
        pred : ndarray, shape (N,), int32
            Predecessor on the shortest path (-9999 at the source and unreachable nodes).
        """
        source = self.check_node(source)
        hit = self._trees.get(source)
        if hit is not None:
            self._trees.move_to_end(source)
            return hit
        dist, pred = dijkstra(self.edges, directed=True, indices=source, return_predecessors=True)
        self.dijkstra_runs += 1
        self._trees[source] = (dist, pred)
        if len(self._trees) > self.max_trees:
            old, _ = self._trees.popitem(last=False)
            self._paths.pop(old, None)
            self._nearest.pop(old, None)
        return dist, pred

    def path(self, source: int, target: int) -> np.ndarray:
        """Nodes from ``source`` to ``target`` inclusive, shape (P,), int64 (read-only)."""
        source = self.check_node(source)
        target = self.check_node(target)
        hit = self._paths.get(source, {}).get(target)
        if hit is not None:
            return hit
        dist, pred = self.tree(source)
        if not np.isfinite(dist[target]):
            raise SynthesisError(
                f"region {self.name!r}: node {target} cannot be reached from node {source}",
                param="graph",
            )
        nodes = [target]
        while nodes[-1] != source:
            nodes.append(int(pred[nodes[-1]]))
        out = np.array(nodes[::-1], dtype=np.int64)
        out.setflags(write=False)
        self._paths.setdefault(source, {})[target] = out
        return out

    def nearest_peak(self, source: int, label: int) -> int:
        """The reachable peak node of label index ``label`` nearest to ``source``."""
        source = self.check_node(source)
        hit = self._nearest.get(source, {}).get(label)
        if hit is not None:
            return hit
        peaks = np.flatnonzero(self.peak[:, label])
        if peaks.size == 0:
            have = [LABELS[k] for k in np.flatnonzero(self.peak.any(axis=0))]
            raise SynthesisError(
                f"region {self.name!r} has no peak node of label {LABELS[label]!r} "
                f"(labels with peaks: {', '.join(have) or 'none'})",
                param="label",
            )
        dist, _ = self.tree(source)
        d = dist[peaks]
        if not np.isfinite(d).any():
            raise SynthesisError(
                f"region {self.name!r}: no {LABELS[label]!r} peak is reachable from node {source}",
                param="graph",
            )
        best = int(peaks[int(np.argmin(d))])
        self._nearest.setdefault(source, {})[label] = best
        return best
