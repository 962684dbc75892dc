"""Graphs from real tracker output (py-feat on real video, ../shared/data/real)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from sim.motion.build import build_graphs
from sim.motion.graph import BuildParams

CLIPS = {
    "pyfeat_news_008.csv": "happiness",
    "pyfeat_news_010.csv": "happiness",
    "pyfeat_news_011.csv": "happiness",
    "pyfeat_news_012.csv": "sadness",
    "pyfeat_news_016.csv": "surprise",
}


@pytest.fixture(scope="module")
def real_db(real_data):
    from sim.data.prepare import prepare
    from sim.data.spec import load_db

    spec = "openface:" + ",".join(f"{real_data / f}={lab}" for f, lab in CLIPS.items())
    db = load_db(spec)
    assert len(db) == 5 and db.n_landmarks == 68
    return prepare(db)


@pytest.mark.parametrize("params", [BuildParams(compression=0.9), BuildParams(3.0, 3.0)])
def test_real_clips_build_with_their_peaks(real_db, params):
    graphs = build_graphs(real_db, params)
    assert set(graphs.regions) == {"eyebrows", "eyes", "nose", "mouth", "jaw"}
    if params.compression:
        assert abs(graphs.compression() - 0.9) <= 0.01
    for name, g in graphs.regions.items():
        counts = g.peak_counts()
        assert counts.get("happiness", 0) >= 1, (name, counts)
        assert counts.get("sadness", 0) >= 1, (name, counts)
        assert counts.get("surprise", 0) >= 1, (name, counts)
        peaks = np.flatnonzero(g.peak.any(axis=1))
        assert np.isfinite(dijkstra(g.edges, indices=0)[peaks]).all(), name
        assert np.isfinite(dijkstra(g.edges.T.tocsr(), indices=0)[peaks]).all(), name
        assert g.n_nodes > 1 and np.isfinite(g.disp).all()


def test_real_smile_moves_the_mouth_corners_apart(real_db):
    """The happiness peaks widen the mouth (48 and 54 are its corners), as in the video."""
    g = build_graphs(real_db, BuildParams(1.0, 1.0)).regions["mouth"]
    lm = list(g.landmarks)
    i, j = lm.index(48), lm.index(54)
    poses = g.poses()
    width = np.linalg.norm(poses[:, i] - poses[:, j], axis=-1)
    smile = g.peak_nodes("happiness")
    assert (width[smile] > width[g.source]).all()
