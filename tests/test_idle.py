"""Columnar idle motion: same-label neighbour hops for many characters at once."""

from __future__ import annotations

import numpy as np
import pytest
from test_paths import toy_region

import sim.motion.idle as im
from sim.errors import SynthesisError
from sim.motion.graph import BuildParams, MotionGraphs
from sim.motion.idle import IdleMotion


def toy_graphs() -> MotionGraphs:
    g = toy_region()
    g.disp[1] *= 0.5  # node 1 within the idle reach of the source; node 4 too (1 px)
    return MotionGraphs(
        regions={"mouth": g},
        neutral=np.full((68, 2), 100.0, np.float32),
        n_landmarks=68,
        params=BuildParams(compression=0.5),
        db_hash="x",
    )


def _run(motion, n=200, ticks=240, seed=0):
    rng = np.random.default_rng(seed)
    state = motion.start({"mouth": np.zeros(n, np.int64)}, rng)
    anchor = np.zeros((1, n), np.int64)  # the caller owns the anchors: all on the source
    out = np.zeros((n, 68, 2), np.float32)
    mask = np.ones(n, bool)
    mask[::4] = False  # a quarter of the crowd plays clips: idle leaves them alone
    seen = []
    for _ in range(ticks):
        motion.advance(state, mask, 1 / 30, rng, anchor=anchor)
        motion.write_poses(state, out, mask)
        seen.append(motion.nodes(state)["mouth"].copy())
    return state, out, mask, np.array(seen)


def test_hops_stay_among_same_label_neighbours_of_the_anchor():
    motion = IdleMotion(toy_graphs(), hop_interval_s=0.5, hold_s=0.2, fps=30)
    state, out, mask, seen = _run(motion)
    visited = set(np.unique(seen[:, mask]).tolist())
    assert visited == {0, 1, 4}  # 2, 3 too far from the source, 5 far, 6 unconnected
    assert set(np.unique(seen[:, ~mask]).tolist()) == {0}
    assert np.all(out[~mask] == 0)  # never written
    # idle poses lie on the segment between anchor and a neighbour's pose
    off = np.abs(out[mask][:, 48:50] - 100.0)
    assert off.max() <= 1.0 + 1e-5 and off.max() > 0.1
    assert np.all(out[mask][:, :48] == 100.0)


def test_same_seed_same_motion_and_desynchronised_crowd():
    motion = IdleMotion(toy_graphs(), hop_interval_s=0.5, hold_s=0.2, fps=30)
    a = _run(motion, seed=3)[1]
    b = _run(motion, seed=3)[1]
    assert np.array_equal(a, b)
    seen = _run(motion, seed=3)[3]
    changes = (np.diff(seen, axis=0) != 0).sum(axis=1)
    assert changes.max() < 0.5 * 150  # hops spread over time, not all in one tick


def test_set_nodes_reanchors_and_moves_write_only_changed_rows():
    graphs = toy_graphs()
    motion = IdleMotion(graphs, hop_interval_s=1.0, hold_s=0.5, fps=30)
    rng = np.random.default_rng(0)
    state = motion.start({"mouth": np.zeros(3, np.int64)}, rng)
    out = np.zeros((3, 68, 2), np.float32)
    motion.write_poses(state, out, np.ones(3, bool))
    assert np.all(out == 100.0)  # at rest on the source
    motion.set_nodes(state, np.array([1]), {"mouth": np.array([3])})
    assert motion.nodes(state)["mouth"].tolist() == [0, 3, 0]
    out[:] = -1
    motion.write_poses(state, out, np.ones(3, bool))
    np.testing.assert_allclose(out[1, 48:50], 100.0 + graphs.regions["mouth"].disp[3])
    assert np.all(out[[0, 2]] == -1)  # held faces were not rewritten
    motion.write_poses(state, out, np.ones(3, bool), all_rows=True)
    assert np.all(out[[0, 2]] == 100.0)


def test_bad_input():
    graphs = toy_graphs()
    with pytest.raises(SynthesisError, match="hop_interval_s must be a positive"):
        IdleMotion(graphs, hop_interval_s=0, hold_s=0.1, fps=30)
    with pytest.raises(SynthesisError, match="hold_s must be >= 0"):
        IdleMotion(graphs, hop_interval_s=1, hold_s=-1, fps=30)
    motion = IdleMotion(graphs, hop_interval_s=1, hold_s=0.1, fps=30)
    rng = np.random.default_rng(0)
    with pytest.raises(SynthesisError, match="unknown node 9 in region 'mouth'"):
        motion.start({"mouth": np.array([0, 9])}, rng)
    with pytest.raises(SynthesisError, match="unknown region 'lips'"):
        motion.start({"mouth": np.zeros(2, np.int64), "lips": np.zeros(2, np.int64)}, rng)
    state = motion.start({"mouth": np.zeros(2, np.int64)}, rng)
    with pytest.raises(SynthesisError, match="pose array of shape"):
        motion.write_poses(state, np.zeros((3, 68, 2), np.float32), np.ones(2, bool))


def test_precision_bound_on_skipped_writes():
    graphs = toy_graphs()
    exact = IdleMotion(graphs, hop_interval_s=0.5, hold_s=0.1, fps=60, precision_px=0.0)
    lazy = IdleMotion(graphs, hop_interval_s=0.5, hold_s=0.1, fps=60, precision_px=0.1)
    n = 50
    ra, rb = np.random.default_rng(1), np.random.default_rng(1)
    sa = exact.start({"mouth": np.zeros(n, np.int64)}, ra)
    sb = lazy.start({"mouth": np.zeros(n, np.int64)}, rb)
    oa, ob = np.zeros((n, 68, 2), np.float32), np.zeros((n, 68, 2), np.float32)
    mask, anchor = np.ones(n, bool), np.zeros((1, n), np.int64)
    worst = 0.0
    for _ in range(200):
        exact.advance(sa, mask, 1 / 60, ra, anchor=anchor)
        lazy.advance(sb, mask, 1 / 60, rb, anchor=anchor)
        exact.write_poses(sa, oa, mask)
        lazy.write_poses(sb, ob, mask)
        worst = max(worst, float(np.abs(oa - ob).max()))
    assert 0.0 < worst <= 0.1 + 1e-5


def test_face_major_and_c_ordered_node_columns_move_alike():
    """start() keeps prev/cur face-major (views read as (R, n)); a state whose columns
    are plain C-ordered arrays (a test's, a bake's) takes the other paths, same bits."""
    import dataclasses

    g = toy_graphs()
    brows = toy_region("brows")
    brows.landmarks = np.array([20, 21])
    g = dataclasses.replace(g, regions={"mouth": g.regions["mouth"], "brows": brows})
    motion = IdleMotion(g, hop_interval_s=0.5, hold_s=0.2, fps=30)
    n = 300
    start = {"mouth": np.zeros(n, np.int64), "brows": np.zeros(n, np.int64)}
    fast = motion.start(start, np.random.default_rng(4))
    assert fast.prev.shape == (2, n) and im._halves(fast.prev.T, fast.cur.T) is not None
    assert im._halves(fast.pose_prev, fast.pose_cur) is not None

    def copied():
        return dataclasses.replace(
            fast,
            **{f.name: np.array(getattr(fast, f.name), copy=True) for f in dataclasses.fields(fast)
               if isinstance(getattr(fast, f.name), np.ndarray)},
        )  # fmt: skip

    plain = copied()
    plain.prev, plain.cur = np.ascontiguousarray(fast.prev), np.ascontiguousarray(fast.cur)
    assert plain.prev.flags.c_contiguous
    # face-major columns of their own (not the halves of one array): the third path
    sep = copied()
    sep.prev, sep.cur = (np.ascontiguousarray(c.T).T for c in (fast.prev, fast.cur))
    assert im._halves(sep.prev.T, sep.cur.T) is None and sep.prev.T.flags.c_contiguous
    assert im._halves(plain.pose_prev, plain.pose_cur) is None
    anchor = np.zeros((2, n), np.int64)
    states = (fast, plain, sep)
    outs = [np.zeros((n, 68, 2), np.float32) for _ in states]
    rngs = [np.random.default_rng(8) for _ in states]
    mask = np.ones(n, bool)
    mask[::5] = False
    for k in range(120):
        for state, out, rng in zip(states, outs, rngs, strict=True):
            motion.advance(state, mask, 1 / 30, rng, anchor=anchor)
            if k == 60:
                motion.set_nodes(state, np.arange(0, n, 7), {"mouth": np.full(43, 3)})
            if k == 90:  # every region at once (set_node_array)
                some = np.arange(1, n, 9)
                motion.set_nodes(state, some, {"mouth": some % 4, "brows": some % 3})
            motion.write_poses(state, out, mask)
            if k % 17 == 0:  # a write left pending over later hops, then flushed
                motion.mark_poses(state, mask)
        for other, out in zip(states[1:], outs[1:], strict=True):
            np.testing.assert_array_equal(fast.prev, other.prev)
            np.testing.assert_array_equal(fast.cur, other.cur)
            np.testing.assert_array_equal(fast.pose_prev, other.pose_prev)
            np.testing.assert_array_equal(outs[0], out)
    assert (fast.cur != 0).any()  # they moved
