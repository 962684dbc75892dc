"""Big crowds' identities are built block by block: the same bits as the one-shot code."""

from __future__ import annotations

import numpy as np
import pytest

from sim.data import face_model as fm
from sim.face import identity as fid

MEAN = (fm.mean_neutral() * 180 + [320, 200]).astype(np.float32)


def _svd_route(a: np.ndarray) -> np.ndarray:
    """The clip as it was written before ``clip_gain``: an SVD per map."""
    u, sv, vt = np.linalg.svd(a)
    return u @ (np.clip(sv, *fid.RETARGET_GAIN)[..., None] * vt)


def _one_shot(rng, n, mean, given):
    """``crowd_identities`` as the world built it before: all faces at once, float64."""
    faces = np.array(fid.sample_faces(rng, n, mean), np.float64)
    rows = np.array(sorted(given))
    faces[rows] = fid.align_to(np.stack([given[r] for r in rows]), mean)
    neutral = faces.astype(np.float32)
    regions = fid.region_list(68)
    x64, m64 = neutral.astype(np.float64), mean.astype(np.float64)
    out = np.zeros((n, len(regions), 2, 2))
    for r, idx in enumerate(regions):
        x = m64[idx] - m64[idx].mean(0)
        y = x64[:, idx] - x64[:, idx].mean(1, keepdims=True)
        s = np.sqrt((y**2).sum((1, 2)) / (x**2).sum())
        ridge = 0.05 * (x**2).sum() / len(idx)
        gram = x.T @ x + ridge * np.eye(2)
        rhs = np.einsum("li,klj->kij", x, y) + ridge * s[:, None, None] * np.eye(2)
        out[:, r] = _svd_route(np.linalg.solve(gram[None], rhs).transpose(0, 2, 1))
    return neutral, out.astype(np.float32)


@pytest.mark.parametrize("block", [1, 333, fid.BLOCK])
def test_blocks_give_the_one_shot_bits(monkeypatch, block):
    given = {3: fm.sample_neutrals(np.random.default_rng(9), 1)[0] * 90 + 40}
    want = _one_shot(np.random.default_rng(4), 1000, MEAN, given)
    monkeypatch.setattr(fid, "BLOCK", block)
    rng = np.random.default_rng(4)
    got = fid.crowd_identities(rng, 1000, MEAN, given)
    for w, g in zip(want, got, strict=True):
        assert g.dtype == np.float32 and np.array_equal(w.view(np.int32), g.view(np.int32))
    # and the generator is left where the one-shot code left it (later draws agree)
    ref = np.random.default_rng(4)
    _one_shot(ref, 1000, MEAN, given)
    assert rng.random() == ref.random()


def test_clip_gain_is_the_svd_route_in_float32():
    rng = np.random.default_rng(0)
    a = rng.normal(0, 0.3, (50_000, 2, 2)) + np.eye(2)  # a third are clipped
    a[:10] = np.eye(2) * fid.RETARGET_GAIN[1]  # on a bound
    a[10:20] = 0.0  # collapsed
    want = _svd_route(a).astype(np.float32)
    got = fid.clip_gain(a).astype(np.float32)
    assert np.array_equal(want.view(np.int32), got.view(np.int32))


def test_other_layouts_rest_on_the_mean():
    mean = np.arange(20, dtype=np.float32).reshape(10, 2)
    neutral, retarget = fid.crowd_identities(np.random.default_rng(0), 5, mean)
    assert np.array_equal(neutral, np.broadcast_to(mean, (5, 10, 2)))
    assert retarget.shape == (5, 1, 2, 2) and retarget.dtype == np.float32


def test_replayed_draws_are_the_one_shot_draws_and_leave_the_generator_alike():
    from sim.data.replay import ReplayedNormals

    draws = (("a", 0.5, (3, 2)), ("b", 1.0, ()), ("c", 0.01, (4,)))
    rng = np.random.default_rng(12)
    replay = ReplayedNormals(rng, 1001, draws, 64)
    ref = np.random.default_rng(12)
    whole = {name: ref.normal(0.0, sd, (1001, *shape)) for name, sd, shape in draws}
    assert rng.bit_generator.state == ref.bit_generator.state
    for k in reversed(range(replay.blocks)):  # any order
        got = replay.block(k)
        for name in whole:
            assert np.array_equal(got[name], whole[name][replay.rows(k)])
