"""Eq. 1: distance plus velocity influence, vectorised; the zero-velocity rule."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sim.motion.similarity import (
    VEL_EPS,
    prepare_velocity,
    similarity,
)


def reference(pa, va, pb, vb, lam, eps=VEL_EPS):
    """Eq. 1 written out landmark by landmark, straight from the paper."""
    total = 0.0
    for l in range(pa.shape[0]):
        d = float(np.hypot(*(pa[l] - pb[l])))
        na, nb = float(np.hypot(*va[l])), float(np.hypot(*vb[l]))
        still = na < eps or nb < eps  # no direction: only the distance counts
        infl = 0.0 if still else 1.0 - abs(float(np.dot(va[l] / na, vb[l] / nb)))
        total += d + lam * infl * d
    return total


def test_identical_poses_are_zero_whatever_the_velocities():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(7, 2))
    assert similarity(p, rng.normal(size=(7, 2)), p, rng.normal(size=(7, 2))) == 0.0


def test_parallel_and_opposite_velocities_add_nothing():
    pa, pb = np.zeros((1, 2)), np.array([[3.0, 4.0]])
    v = np.array([[1.0, 2.0]])
    assert similarity(pa, v, pb, 3 * v, lam=2.0) == pytest.approx(5.0)
    assert similarity(pa, v, pb, -v, lam=2.0) == pytest.approx(5.0)


def test_perpendicular_velocities_weigh_lambda_more():
    pa, pb = np.zeros((1, 2)), np.array([[3.0, 4.0]])
    s = similarity(pa, np.array([[1.0, 0.0]]), pb, np.array([[0.0, 2.0]]), lam=0.5)
    assert s == pytest.approx(5.0 * 1.5)


def test_45_degrees_is_in_between():
    pa, pb = np.zeros((1, 2)), np.array([[1.0, 0.0]])
    s = similarity(pa, np.array([[1.0, 0.0]]), pb, np.array([[1.0, 1.0]]), lam=1.0)
    assert s == pytest.approx(1.0 + (1.0 - np.sqrt(0.5)))


@pytest.mark.parametrize("speed", [0.0, VEL_EPS / 10])
def test_zero_velocity_in_either_pose_counts_distance_only(speed):
    pa, pb = np.zeros((2, 2)), np.array([[3.0, 4.0], [0.0, 1.0]])
    still = np.array([[speed, 0.0], [0.0, speed]])
    moving = np.array([[0.0, 1.0], [1.0, 0.0]])  # perpendicular to `still`'s axis
    assert similarity(pa, still, pb, moving, lam=5.0) == pytest.approx(6.0)
    assert similarity(pa, moving, pb, still, lam=5.0) == pytest.approx(6.0)
    assert similarity(pa, still, pb, still, lam=5.0) == pytest.approx(6.0)


def test_zero_velocity_is_per_landmark():
    pa, pb = np.zeros((2, 2)), np.array([[1.0, 0.0], [1.0, 0.0]])
    va = np.array([[0.0, 0.0], [1.0, 0.0]])
    vb = np.array([[0.0, 1.0], [0.0, 1.0]])
    # landmark 0: still in a -> 1; landmark 1: perpendicular -> 1 + lam
    assert similarity(pa, va, pb, vb, lam=1.0) == pytest.approx(1.0 + 2.0)


def test_prepare_velocity_units_and_mask():
    u = prepare_velocity(np.array([[3.0, 4.0], [0.0, 0.0], [VEL_EPS / 2, 0.0]]))
    np.testing.assert_allclose(u[0], [0.6, 0.8, 1.0])
    np.testing.assert_array_equal(u[1], [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(u[2], [0.0, 0.0, 0.0])


def test_one_pose_against_many_matches_the_reference():
    rng = np.random.default_rng(1)
    n, lr = 40, 9
    p, v = rng.normal(size=(lr, 2)), rng.normal(size=(lr, 2))
    nodes, nv = rng.normal(size=(n, lr, 2)), rng.normal(size=(n, lr, 2))
    nv[3] = 0.0  # a resting node
    s = similarity(p, v, nodes, nv, lam=0.7)
    assert s.shape == (n,)
    np.testing.assert_allclose(s, [reference(p, v, nodes[j], nv[j], 0.7) for j in range(n)])


def test_all_pairs_block_matches_the_reference_and_is_symmetric():
    rng = np.random.default_rng(2)
    a, va = rng.normal(size=(6, 5, 2)), rng.normal(size=(6, 5, 2))
    b, vb = rng.normal(size=(8, 5, 2)), rng.normal(size=(8, 5, 2))
    s = similarity(a[:, None], va[:, None], b[None], vb[None], lam=0.3)
    assert s.shape == (6, 8)
    want = [[reference(a[i], va[i], b[j], vb[j], 0.3) for j in range(8)] for i in range(6)]
    np.testing.assert_allclose(s, want)
    np.testing.assert_allclose(similarity(b[:, None], vb[:, None], a[None], va[None], lam=0.3), s.T)


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match=r"\(\.\.\., Lr, 2\)"):
        similarity(np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)))


coords = arrays(np.float64, (4, 2), elements=st.floats(-50, 50, allow_nan=False))


@settings(max_examples=60, deadline=None)
@given(coords, coords, coords, coords, st.floats(0, 3))
def test_properties(pa, va, pb, vb, lam):
    s = float(similarity(pa, va, pb, vb, lam))
    d = float(np.hypot(*(pa - pb).T).sum())
    assert s == pytest.approx(reference(pa, va, pb, vb, lam), rel=1e-9, abs=1e-9)
    assert d - 1e-9 <= s <= (1 + lam) * d + 1e-9  # influence lies in [0, 1]
    assert s == pytest.approx(float(similarity(pb, vb, pa, va, lam)), rel=1e-12, abs=1e-12)
    # Frobenius distance is a lower bound (the build's candidate filter relies on it)
    assert np.sqrt(((pa - pb) ** 2).sum()) <= s + 1e-9
