"""Shortest paths through a hand-made region graph, and the shortest-path-tree cache."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse

from sim.data.labels import LABELS
from sim.errors import SynthesisError
from sim.motion.graph import RegionGraph
from sim.motion.paths import RegionPaths

HAPPY = LABELS.index("happiness")
SURPRISE = LABELS.index("surprise")
FEAR = LABELS.index("fear")


def toy_region(name: str = "mouth") -> RegionGraph:
    """0 = source; 0-1-2-3 happiness (3 = peak); 0-4-3 a cheap first hop, dear second;
    5 = a surprise peak; 6 = a node no edge reaches. Reversed edges lead back to 0."""
    n, lr, k = 7, 2, len(LABELS)
    disp = np.zeros((n, lr, 2), np.float32)
    disp[1:4, :, 1] = np.array([1.0, 2.0, 3.0])[:, None]
    disp[4, :, 0] = 1.0
    disp[5, :, 1] = -4.0
    disp[6, :, 0] = 9.0
    labels = np.zeros((n, k), bool)
    labels[[0, 1, 2, 3, 4], HAPPY] = True
    labels[[0, 5], SURPRISE] = True
    peak = np.zeros((n, k), bool)
    peak[3, HAPPY] = peak[5, SURPRISE] = True
    length = np.full((n, k), np.nan, np.float32)
    length[3, HAPPY], length[5, SURPRISE] = 20, 12
    std = np.where(peak, 2.0, np.nan).astype(np.float32)
    w = {
        (0, 1): 1.0,
        (1, 2): 1.0,
        (2, 3): 1.0,
        (0, 4): 0.5,
        (4, 3): 5.0,
        (0, 5): 2.0,
        (3, 2): 1.0,
        (2, 1): 1.0,
        (1, 0): 1.0,
        (5, 0): 2.0,
        (4, 0): 0.5,
    }
    rows, cols = zip(*w, strict=True)
    edges = scipy.sparse.csr_matrix(
        (list(w.values()), (rows, cols)), shape=(n, n), dtype=np.float32
    )
    return RegionGraph(
        name=name,
        landmarks=np.array([48, 49]),
        neutral=np.zeros((lr, 2), np.float32),
        disp=disp,
        vel=np.zeros_like(disp),
        merge_count=np.ones(n, np.float32),
        labels=labels,
        peak=peak,
        peak_len_mean=length,
        peak_len_std=std,
        edges=edges,
    )


def test_shortest_path_minimises_summed_similarity():
    p = RegionPaths(toy_region())
    np.testing.assert_array_equal(p.path(0, 3), [0, 1, 2, 3])  # 3.0 beats 0 -> 4 -> 3 (5.5)
    np.testing.assert_array_equal(p.path(3, 0), [3, 2, 1, 0])  # back through reversed edges
    np.testing.assert_array_equal(p.path(0, 0), [0])
    assert p.nearest_peak(0, HAPPY) == 3 and p.nearest_peak(0, SURPRISE) == 5
    np.testing.assert_array_equal(p.path(3, p.nearest_peak(3, SURPRISE)), [3, 2, 1, 0, 5])


def test_trees_are_cached_per_source():
    p = RegionPaths(toy_region())
    p.path(0, p.nearest_peak(0, HAPPY))
    p.path(0, p.nearest_peak(0, SURPRISE))
    p.path(0, 4)
    assert p.dijkstra_runs == 1
    dist, pred = p.tree(0)
    assert dist[3] == pytest.approx(3.0) and pred[3] == 2
    p.path(3, 0)
    assert p.dijkstra_runs == 2
    assert p.path(0, 3) is p.path(0, 3)  # path objects cached too
    assert not p.path(0, 3).flags.writeable


def test_lru_bound_evicts_old_trees():
    p = RegionPaths(toy_region(), max_trees=2)
    for s in (0, 1, 2, 0):
        p.tree(s)
    assert p.dijkstra_runs == 4 and len(p._trees) == 2
    p.path(2, p.nearest_peak(2, HAPPY))  # cached trees: 0, 2 (most recent last)
    p.tree(0)  # 2, 0
    p.tree(1)  # evicts source 2's tree, and its paths and nearest peaks with it
    assert 2 not in p._paths and 2 not in p._nearest and list(p._trees) == [0, 1]
    np.testing.assert_array_equal(p.path(2, p.nearest_peak(2, HAPPY)), [2, 3])
    assert p.dijkstra_runs == 6


def test_errors_name_region_and_node():
    p = RegionPaths(toy_region())
    with pytest.raises(SynthesisError, match=r"unknown node 7 in region 'mouth' .*0\.\.6"):
        p.path(7, 0)
    with pytest.raises(SynthesisError, match="unknown node -1"):
        p.tree(-1)
    with pytest.raises(SynthesisError, match="no peak node of label 'fear'"):
        p.nearest_peak(0, FEAR)
    with pytest.raises(SynthesisError, match="node 6 cannot be reached from node 0"):
        p.path(0, 6)
    with pytest.raises(SynthesisError, match="no 'happiness' peak is reachable from node 6"):
        p.nearest_peak(6, HAPPY)
