"""Timing recovery (sec. 5 steps 1-3) and the smoothing helpers."""

from __future__ import annotations

import numpy as np
import pytest
from test_paths import toy_region

from sim.motion.smoothing import pin_ends, savgol, smooth
from sim.motion.timing import RegionTiming, resample


def _spread_region():
    g = toy_region()
    g.merge_count[:] = [1, 3, 2, 5, 1, 1, 1]
    g.vel[:, :, 1] = 0.25  # samples moved +y (neutral-to-peak direction)
    return g


def test_poses_per_node_follow_merge_counts_and_velocity():
    tm = RegionTiming(_spread_region())
    seq = tm.sequence(np.array([0, 1, 2, 3]))
    # node 0: 1 pose; node 1: 3 poses; node 2: 2; node 3 (last): half of 5 -> 3 poses.
    assert seq.shape == (1 + 3 + 2 + 3, 2, 2) == (tm.n_poses(np.array([0, 1, 2, 3])), 2, 2)
    np.testing.assert_allclose(seq[1:4, 0, 1], [0.75, 1.0, 1.25])  # spread along +vel
    np.testing.assert_allclose(seq[4:6, 0, 1], [1.875, 2.125])
    np.testing.assert_array_equal(seq[0], tm.disp[0])  # starts and ends on the node poses
    np.testing.assert_array_equal(seq[-1], tm.disp[3])


def test_walking_backwards_flips_the_velocity():
    tm = RegionTiming(_spread_region())
    seq = tm.sequence(np.array([3, 2, 1, 0]))
    np.testing.assert_allclose(seq[3:5, 0, 1], [2.125, 1.875])  # still monotone
    assert np.all(np.diff(seq[:, 0, 1]) <= 1e-6)


def test_single_node_walk():
    tm = RegionTiming(_spread_region())
    assert tm.sequence(np.array([3])).shape == (1, 2, 2)


def test_resample_keeps_ends_and_is_linear():
    seq = np.arange(4, dtype=np.float32)[:, None] * np.array([[1.0, 2.0]], np.float32)
    out = resample(seq, 7)
    np.testing.assert_allclose(out[:, 0], np.linspace(0, 3, 7), atol=1e-6)
    assert resample(seq, 4) is seq
    np.testing.assert_array_equal(resample(seq[:1], 3), np.repeat(seq[:1], 3, axis=0))


def test_transition_length_weighs_by_the_node_closest_to_neutral():
    tm = RegionTiming(_spread_region())
    # through the source (norm 0): whole way out of 3 and whole way into 5
    assert tm.transition_length(np.array([3, 2, 1, 0, 5]), 20, 12) == pytest.approx(32)
    # closest node 1 (|d| = 1/3 of 3's): undo 2/3 of the source, build 3/4 of the target
    n1, n3, n5 = tm.norm[1], tm.norm[3], tm.norm[5]
    want = (1 - n1 / n3) * 20 + (1 - n1 / n5) * 12
    assert tm.transition_length(np.array([3, 2, 1, 5]), 20, 12) == pytest.approx(want)
    # back to neutral: only the source's length counts
    assert tm.transition_length(np.array([3, 2, 1, 0]), 20, 0) == pytest.approx(20)


def test_peak_lengths_and_borrowed_spread():
    g = toy_region()
    g.peak_len_std[:] = np.nan  # single-sample peaks: no spread of their own
    tm = RegionTiming(g)
    assert tm.node_len[3] == 20 and np.isnan(tm.node_len[1])
    assert tm.neutral_to(1, 7.0) == 7.0 and tm.neutral_to(5, 7.0) == 12
    assert tm.len_std[3, 5] == 0.0  # one happiness peak in the region: nothing to borrow


def test_smoothing_pins_ends_and_removes_steps():
    t = np.arange(30)
    clean = 10 / (1 + np.exp(-(t - 15) / 3))
    steps = np.floor(clean)  # a staircase, as a walk over merged nodes gives
    frames = np.repeat(steps[:, None, None], 4, axis=1).repeat(2, axis=2).astype(np.float32)
    out = smooth(frames, sigmoid=True)
    np.testing.assert_array_equal(out[0], frames[0])
    np.testing.assert_array_equal(out[-1], frames[-1])
    assert np.abs(out[:, 0, 0] - clean).max() < np.abs(steps - clean).max()
    sg = smooth(frames, sigmoid=False)
    assert np.abs(np.diff(sg[:, 0, 0], 2)).max() < np.abs(np.diff(steps, 2)).max()
    y = np.ones((2, 2), np.float32)
    np.testing.assert_array_equal(savgol(y), y)  # too short to filter
    z = pin_ends(np.zeros((5, 2), np.float32), np.ones(2), 3 * np.ones(2))
    np.testing.assert_allclose(z[:, 0], [1, 1.5, 2, 2.5, 3])


@pytest.mark.parametrize("mode", ["interp", "nearest"])
def test_savgol_is_scipys_filter_with_cached_coefficients(mode):
    from scipy.signal import savgol_filter

    rng = np.random.default_rng(0)
    for t in range(4, 30):
        y = rng.normal(size=(t, 3, 2)).astype(np.float32)
        w = min(7, t if t % 2 else t - 1)
        want = savgol_filter(y, w, 2, axis=0, mode=mode)
        np.testing.assert_allclose(savgol(y, mode=mode), want, atol=2e-5)
