"""Sec. 4.1 build on hand-made databases, the threshold search, and `builtin`."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from sim.data.labels import EMOTIONS, LABELS
from sim.data.sequence import MotionDB, Sequence
from sim.errors import InputError
from sim.motion.build import EDGE_EPS, BuildInputs, build_from_inputs, build_graphs
from sim.motion.graph import EDGE_BYTES, BuildParams, node_bytes
from sim.motion.thresholds import search_scale

ONE = {"all": (0,)}


def seq(xs, label="happiness", subject="S1", rev=False, ys=None):
    """One landmark moving along x (and y) through ``xs``: frames (T, 1, 2)."""
    xs = np.asarray(xs, dtype=np.float32)
    ys = np.zeros_like(xs) if ys is None else np.asarray(ys, dtype=np.float32)
    return Sequence(np.stack([xs, ys], -1)[:, None], label, subject, f"test:{subject}", rev)


def db_of(*seqs, reversed_copies=False):
    seqs = list(seqs)
    if reversed_copies:
        seqs += [
            Sequence(s.frames[::-1].copy(), s.label, s.subject, s.source + "#r", True) for s in seqs
        ]
    return MotionDB(seqs, {"spec": "test", "mean_neutral": np.zeros((1, 2), np.float32)})


def build(db, a, b=None, regions=ONE, seed=0):
    return build_graphs(db, BuildParams(a, a if b is None else b, seed=seed), regions)


def test_one_sample_merges_frames_below_the_sample_threshold():
    g = build(db_of(seq([0, 0.1, 5, 5.05, 5.1, 10])), 1.0).regions["all"]
    assert g.n_nodes == 3
    np.testing.assert_allclose(g.disp[:, 0, 0], [0.0, 5.05, 10.0], atol=1e-6)
    np.testing.assert_allclose(g.merge_count, [2.0, 3.0, 1.0])
    assert sorted(zip(*g.edges.nonzero(), strict=True)) == [(0, 1), (1, 2)]
    assert g.peak[:, LABELS.index("happiness")].tolist() == [False, False, True]
    assert g.peak_len_mean[2, LABELS.index("happiness")] == 6.0
    assert np.isnan(g.peak_len_mean[:2]).all() and np.isnan(g.peak_len_mean[2, 0])


def test_displacements_are_from_the_sample_neutral_and_source_stays_neutral():
    # Same motion starting from different places: poses coincide after removing frame 0.
    db = db_of(seq([100, 100.2, 104, 108]), seq([-30, -29.8, -26, -22], subject="S2"))
    g = build(db, 1.0).regions["all"]
    assert g.n_nodes == 3
    np.testing.assert_array_equal(g.disp[0], 0.0)
    np.testing.assert_allclose(g.disp[1:, 0, 0], [4.0, 8.0], atol=1e-5)
    assert g.peak_len_std[2, LABELS.index("happiness")] == 0.0


def test_frame_goes_to_the_most_similar_node_not_the_first_below_threshold():
    g = build(db_of(seq([0, 3, 6, 3.9, 3.0])), 2.0).regions["all"]
    # nodes 0 (0), 1 (3, ...), 2 (6); 3.9 is below threshold from 3 (0.9) and from
    # 6 (2.1 > 2): goes to node 1; 3.0 too.
    assert g.n_nodes == 3
    np.testing.assert_allclose(g.disp[1, 0, 0], (3 + 3.9 + 3.0) / 3, atol=1e-5)
    assert g.merge_count[1] == pytest.approx(3 / 2)  # runs: [3] and [3.9, 3.0]


def test_mean_velocities_come_from_the_frames():
    g = build(db_of(seq([0, 2, 4, 6, 8])), 0.5).regions["all"]
    assert g.n_nodes == 5
    np.testing.assert_allclose(g.vel[:, 0, 0], 2.0)  # np.gradient of a straight line
    np.testing.assert_allclose(g.vel[:, 0, 1], 0.0)


def test_merge_threshold_merges_sample_graphs():
    a = seq([0, 5, 10], subject="S1")
    b = seq([0, 5.5, 10.5], label="sadness", subject="S2")
    loose, tight = build(db_of(a, b), 0.1, 1.0), build(db_of(a, b), 0.1, 0.2)
    assert loose.regions["all"].n_nodes == 3
    assert tight.regions["all"].n_nodes == 5
    g = loose.regions["all"]
    h, s = LABELS.index("happiness"), LABELS.index("sadness")
    assert g.labels[2, h] and g.labels[2, s] and g.peak[2, h] and g.peak[2, s]
    np.testing.assert_allclose(g.disp[1:, 0, 0], [5.25, 10.25], atol=1e-5)


def test_peak_lengths_keep_mean_and_std():
    db = db_of(seq([0, 5, 10]), seq([0, 2.5, 5, 7.5, 10], subject="S2"))
    g = build(db, 1.0).regions["all"]
    h = LABELS.index("happiness")
    (p,) = np.flatnonzero(g.peak[:, h])
    assert g.peak_len_mean[p, h] == pytest.approx(4.0)
    assert g.peak_len_std[p, h] == pytest.approx(1.0)


def test_reversed_copies_add_return_edges_but_no_peaks():
    db = db_of(seq([0, 5, 10]), seq([0, 4, 8, 12], subject="S2"), reversed_copies=True)
    g = build(db, 1.0).regions["all"]
    assert g.peak.sum() == 2  # the forward samples only
    back = dijkstra(g.edges.T.tocsr(), indices=0)  # who reaches the source
    assert np.isfinite(back).all()
    fwd = build(db_of(seq([0, 5, 10]), seq([0, 4, 8, 12], subject="S2")), 1.0)
    assert g.n_nodes == fwd.regions["all"].n_nodes  # same poses, no new nodes
    assert g.n_edges == 2 * fwd.regions["all"].n_edges


def test_edges_are_strictly_positive_even_for_equal_poses():
    g = build(db_of(seq([0, 0, 0, 5])), 1e-9, 1e-9).regions["all"]
    assert (g.edges.data >= EDGE_EPS).all()


def test_regions_are_built_from_their_own_landmarks():
    f = np.zeros((4, 2, 2), np.float32)
    f[:, 1, 1] = [0, 5, 10, 15]  # landmark 1 moves, landmark 0 rests
    db = MotionDB([Sequence(f, "surprise", "S1", "t")], {"spec": "t"})
    gs = build(db, 1.0, regions={"still": (0,), "moving": (1,)})
    assert gs.regions["still"].n_nodes == 1 and gs.regions["moving"].n_nodes == 4
    np.testing.assert_array_equal(gs.regions["still"].landmarks, [0])


def test_seeded_and_deterministic():
    rng = np.random.default_rng(3)
    seqs = [
        seq(np.cumsum(rng.uniform(0, 2, 12)), ys=np.cumsum(rng.uniform(0, 2, 12)), subject=f"S{i}")
        for i in range(8)
    ]
    a, b = build(db_of(*seqs), 1.5, seed=4), build(db_of(*seqs), 1.5, seed=4)
    for x, y in zip(a.regions.values(), b.regions.values(), strict=True):
        np.testing.assert_array_equal(x.disp, y.disp)
        assert (x.edges != y.edges).nnz == 0
    # The seed picks the sample graph the final graph starts from: it matters.
    other = build(db_of(*seqs), 1.5, seed=1).regions["all"]
    assert other.disp.shape != a.regions["all"].disp.shape or not np.array_equal(
        other.disp, a.regions["all"].disp
    )


def test_compression_matches_the_documented_layout():
    gs = build(db_of(seq([0, 5, 10]), seq([0, 5, 10], subject="S2")), 1.0)
    g = gs.regions["all"]
    nb = node_bytes(1)
    assert nb == 16 + 4 + 2 * len(LABELS) + 8 * len(LABELS) + 4
    assert gs.nbytes() == g.n_nodes * nb + g.n_edges * EDGE_BYTES
    assert gs.baseline_nbytes() == 6 * nb + 4 * EDGE_BYTES
    assert gs.compression() == pytest.approx(1 - gs.nbytes() / gs.baseline_nbytes())


def test_tiny_thresholds_leave_a_node_per_pose_but_the_shared_source():
    gs = build(db_of(seq([0, 5, 10, 15]), seq([0, -5, -10], subject="S2")), 1e-3)
    assert gs.regions["all"].n_nodes == 6  # 7 poses, both neutrals are the source
    base = 7 * node_bytes(1) + 5 * EDGE_BYTES
    assert gs.compression() == pytest.approx(1 - (6 * node_bytes(1) + 5 * EDGE_BYTES) / base)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"sample_threshold": -1.0, "merge_threshold": 1.0}, "positive threshold"),
        ({"sample_threshold": 1.0, "merge_threshold": 0.0}, "positive threshold"),
        ({"sample_threshold": 1.0}, "both thresholds"),
        ({"compression": 1.0}, r"compression ratio in \(0, 1\)"),
        ({"compression": 0.0}, r"compression ratio in \(0, 1\)"),
        ({"compression": -0.5}, r"compression ratio in \(0, 1\)"),
        ({}, "thresholds or a target compression"),
        ({"compression": 0.5, "lam": -1.0}, "lambda"),
        ({"compression": 0.5, "seed": -1}, "seed: expected a non-negative integer seed"),
        ({"compression": 0.5, "seed": 1.5}, "non-negative integer seed, got 1.5"),
    ],
)
def test_bad_params(kwargs, match):
    with pytest.raises(InputError, match=match):
        BuildParams(**kwargs)


def test_search_scale_finds_a_monotone_target():
    calls = []

    def f(x):
        calls.append(x)
        return 1 - 1 / (1 + x**1.3)

    x, v, n = search_scale(f, 0.9, x0=0.01, tol=1e-4)
    assert abs(v - 0.9) <= 1e-4 and n == len(calls) and n < 25


def test_search_scale_copes_with_steps():
    def f(x):  # a staircase, like node counts
        return np.floor(200 * (1 - np.exp(-x))) / 200

    x, v, _ = search_scale(f, 0.6, x0=5.0, tol=0.003)
    assert abs(v - 0.6) <= 0.003


def test_search_scale_refuses_unreachable_targets():
    with pytest.raises(InputError, match="out of reach"):
        search_scale(lambda x: 0.5 + 0.4 * x / (1 + x), 0.3, x0=1.0)
    with pytest.raises(InputError, match="out of reach"):
        search_scale(lambda x: 0.5 + 0.4 * x / (1 + x), 0.95, x0=1.0)


def test_unreachable_compression_is_input_error():
    db = db_of(seq([0, 5, 10]), seq([0, 4, 8], subject="S2"), reversed_copies=True)
    with pytest.raises(InputError, match="compression: target 0.05 is out of reach"):
        build_graphs(db, BuildParams(compression=0.05), ONE)


# ----------------------------------------------------------------- the built-in database


@pytest.fixture(scope="module")
def builtin_inputs():
    from sim.data.builtin import generate
    from sim.data.prepare import prepare

    return BuildInputs.from_db(prepare(generate("builtin", 0)))


@pytest.fixture(scope="module")
def builtin_09(builtin_inputs):
    return build_from_inputs(builtin_inputs, BuildParams(compression=0.9))


def test_builtin_compression_09_lands_within_001(builtin_09):
    assert abs(builtin_09.compression() - 0.9) <= 0.01
    assert builtin_09.params.compression == 0.9
    assert builtin_09.params.sample_threshold > 0


def test_builtin_every_emotion_peaks_in_every_region(builtin_09):
    for name, g in builtin_09.regions.items():
        missing = [e for e in EMOTIONS if not g.peak_nodes(e).size]
        assert not missing, f"{name}: no peak for {missing}"


def test_builtin_every_peak_reachable_from_the_source_and_back(builtin_09):
    for name, g in builtin_09.regions.items():
        peaks = np.flatnonzero(g.peak.any(axis=1))
        there = dijkstra(g.edges, indices=g.source)
        back = dijkstra(g.edges.T.tocsr(), indices=g.source)
        assert np.isfinite(there[peaks]).all(), name
        assert np.isfinite(back[peaks]).all(), name
        np.testing.assert_array_equal(g.disp[0], 0.0)
        assert (g.merge_count >= 1).all() and (g.edges.data > 0).all()


def test_builtin_node_count_falls_as_the_threshold_grows(builtin_inputs):
    counts = []
    for a in (0.5, 1.0, 2.0, 4.0, 8.0, 16.0):
        gs = build_from_inputs(builtin_inputs, BuildParams(a, a))
        counts.append([g.n_nodes for g in gs.regions.values()])
    counts = np.array(counts)
    assert (np.diff(counts, axis=0) <= 0).all(), counts
    assert (counts[-1] < counts[0]).all()


def test_lock_step_batches_equal_one_sample_at_a_time(monkeypatch):
    import sim.motion.build as build_mod

    rng = np.random.default_rng(5)
    seqs = [
        seq(
            np.cumsum(rng.uniform(0, 2, t)),
            ys=np.cumsum(rng.normal(0, 1, t)),
            subject=f"S{i}",
            label=EMOTIONS[i % 7],
        )
        for i, t in enumerate(rng.integers(3, 30, size=12))
    ]
    db = db_of(*seqs, reversed_copies=True)
    a = build(db, 1.2, 1.8)
    monkeypatch.setattr(build_mod, "_BATCH", 1)
    b = build(db, 1.2, 1.8)
    for x, y in zip(a.regions.values(), b.regions.values(), strict=True):
        for f in ("disp", "vel", "merge_count", "labels", "peak"):
            np.testing.assert_array_equal(getattr(x, f), getattr(y, f), err_msg=f)
        assert (x.edges != y.edges).nnz == 0


@settings(max_examples=25, deadline=None)
@given(
    st.integers(0, 2**31 - 1),
    st.integers(1, 6),
    st.floats(0.05, 20.0),
    st.floats(0.05, 20.0),
    st.booleans(),
)
def test_build_invariants(seed, n, a, b, rev):
    rng = np.random.default_rng(seed)
    seqs = []
    for i in range(n):
        t = int(rng.integers(2, 15))
        f = np.cumsum(rng.normal(0, 2, size=(t, 3, 2)), axis=0).astype(np.float32)
        seqs.append(Sequence(f, EMOTIONS[i % 7], f"S{i}", f"t{i}"))
    db = db_of(*seqs, reversed_copies=rev)
    db.meta.pop("mean_neutral")  # computed from the forward samples' first frames
    gs = build(db, a, b, regions={"p": (0, 1), "q": (2,)}, seed=seed)
    poses = sum(s.n_frames for s in db.sequences)
    for g in gs.regions.values():
        assert 1 <= g.n_nodes <= poses
        np.testing.assert_array_equal(g.disp[0], 0.0)
        assert (g.merge_count >= 1).all() and (g.edges.data > 0).all()
        assert g.edges.diagonal().sum() == 0  # no self loops
        assert g.peak.sum() == n  # one per forward sample (several may share a node)
        there = dijkstra(g.edges, indices=0)
        assert np.isfinite(there).all()  # every node lies on some sample's path
        if rev:
            assert np.isfinite(dijkstra(g.edges.T.tocsr(), indices=0)).all()
    assert 0.0 <= gs.compression() < 1.0
