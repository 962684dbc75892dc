"""The pure face package: identity sampling, retargeting, life curves, composition."""

from __future__ import annotations

import numpy as np
import pytest

from sim.data import face_model as fm
from sim.data.procrustes import fit_similarity
from sim.face import identity as fid
from sim.face import measure
from sim.face.compose import amplitude_from_mood, compose
from sim.face.life import LifeConfig, LifeTable, arousal_weights, blink_count

MEAN = (fm.neutral_face(fm.default_params()[None])[0] * 230 + [320, 240]).astype(np.float32)


def _still(n: int) -> dict:
    return {
        "amplitude": np.ones(n, np.float32),
        "blink": np.zeros(n, np.float32),
        "gaze": np.zeros((n, 2), np.float32),
        "head": np.zeros((n, 4), np.float32),
    }


@pytest.fixture(scope="module")
def bank():
    return fid.sample_bank(np.random.default_rng(3), 300, MEAN)


def test_sampled_identities_vary_and_are_asymmetric_like_real_faces(bank):
    assert measure.pairwise_spread(bank.neutral) >= 0.06
    assert 0.025 <= np.median(measure.mirror_asymmetry(bank.neutral)) <= 0.06
    assert 0.3 <= np.median(measure.brow_height(bank.neutral)) <= 0.41
    # same seed, same faces; another seed, others
    again = fid.sample_bank(np.random.default_rng(3), 300, MEAN)
    np.testing.assert_array_equal(again.neutral, bank.neutral)
    other = fid.sample_bank(np.random.default_rng(4), 300, MEAN)
    assert np.abs(other.neutral - bank.neutral).max() > 1.0


def test_compose_without_expression_or_life_is_the_neutral(bank):
    n = len(bank)
    zero = np.zeros_like(bank.neutral)
    out = compose(bank.neutral, bank.retarget, bank.regions, zero, **_still(n))
    np.testing.assert_allclose(out, bank.neutral, atol=1e-4)


def test_head_motion_is_a_separate_similarity(bank):
    n = len(bank)
    rng = np.random.default_rng(0)
    disp = rng.normal(0, 2, bank.neutral.shape).astype(np.float32)
    still = _still(n)
    flat = compose(bank.neutral, bank.retarget, bank.regions, disp, **still)
    head = np.stack([rng.normal(0, 0.03, n), rng.normal(0, 0.02, n), *rng.normal(0, 3, (2, n))], 1)
    moved = compose(
        bank.neutral, bank.retarget, bank.regions, disp, **(still | {"head": head.astype("f4")})
    )
    sim = fit_similarity(flat, moved)
    np.testing.assert_allclose(sim.rotation, head[:, 0], atol=1e-4)
    np.testing.assert_allclose(np.log(sim.scale), head[:, 1], atol=1e-4)


def test_a_smile_is_wider_on_a_wide_mouth():
    params = np.tile(fm.default_params(), (2, 1))
    params[1, fm.PARAM_NAMES.index("mouth_width")] *= 1.25
    faces = fm.neutral_face(params) * 230 + [320, 240]
    b = fid.bank_from_faces(faces, MEAN)
    smile = np.zeros((2, 68, 2), np.float32)
    smile[:, fm.MOUTH_CORNERS, 0] = [-6.0, 6.0]
    smile[:, fm.MOUTH_CORNERS, 1] = -5.0
    out = compose(b.neutral, b.retarget, b.regions, smile, **_still(2)) - b.neutral
    narrow, wide = (np.ptp(out[k, fm.MOUTH_CORNERS, 0]) for k in range(2))
    assert wide > 1.15 * narrow
    # the lift is kept: retargeting scales and rotates, it does not invent motion
    assert out[1, fm.MOUTH_CORNERS, 1].mean() == pytest.approx(-5.0, abs=1.0)


def test_blink_closes_the_lids(bank):
    n = len(bank)
    zero = np.zeros_like(bank.neutral)
    shut = compose(
        bank.neutral, bank.retarget, bank.regions, zero, **(_still(n) | {"blink": np.ones(n)})
    )
    open_gap = bank.neutral[:, fm.EYE_LOWER, 1] - bank.neutral[:, fm.EYE_UPPER, 1]
    shut_gap = shut[:, fm.EYE_LOWER, 1] - shut[:, fm.EYE_UPPER, 1]
    assert (shut_gap < 0.1 * open_gap).all()


def test_amplitude_follows_mood_intensity():
    mood = np.array([[0.3, 0.0], [0.9, 0.1]], np.float32)
    low, high = amplitude_from_mood(mood, np.ones(2, np.float32))
    assert 0.6 < low < 0.8 < 1.0 < high  # weak still reads; strong shows more


def test_held_expressions_wobble_per_character():
    rng = np.random.default_rng(3)
    table = LifeTable(500, LifeConfig(), rng, np.full(500, 230.0), np.zeros(2, np.float32))
    out = np.empty(500, np.float32)
    w = np.stack([table.wobble(t, out).copy() for t in np.arange(0, 4, 1 / 30)])  # (T, n)
    assert w.min() >= 0.9 - 1e-6 and w.max() <= 1.1 + 1e-6  # life.wobble 0.1
    assert np.ptp(w, axis=0).min() > 0.1  # every face drifts within 4 s
    assert np.abs(np.corrcoef(w.T)).mean() < 0.5  # and not in step
    late = table.wobble(3600 * 24 * 30 + 1.0, out).copy()  # a month in: the phase holds
    assert np.allclose(late, table.wobble(1.0, out), atol=1e-4)
    steady = LifeTable(5, LifeConfig(wobble=0.0), rng, np.full(5, 230.0), np.zeros(2))
    assert (steady.wobble(1.7, np.empty(5, np.float32)) == 1).all()


def _run_life(config: LifeConfig, n: int, seconds: float, mood_value: float = 0.0):
    rng = np.random.default_rng(1)
    emotions = ("happiness", "fear")
    table = LifeTable(n, config, rng, np.full(n, 230.0), arousal_weights(emotions))
    mood = np.zeros((n, 2), np.float32)
    mood[:, 1] = mood_value
    dt, closure, heads = 1 / 30, [], []
    for k in range(int(seconds * 30)):
        table.step(k * dt, dt, rng, mood, np.full(n, -1), np.ones(n, np.float32))
        closure.append(table.blink.copy())
        table.settle()  # the head is written where it is read
        heads.append(table.head.copy())
    return table, np.stack(closure), np.stack(heads)


def test_blinks_in_the_human_range_and_faster_in_fear():
    table, closure, heads = _run_life(LifeConfig(), 300, 30.0)
    per_min = blink_count(closure) * 2.0
    assert 8 <= np.median(per_min) <= 25
    assert ((table.blink_len >= 0.1) & (table.blink_len <= 0.4)).all()
    assert len(np.unique(per_min)) > 5  # seeded per character, not one rate
    _, afraid, _ = _run_life(LifeConfig(), 300, 30.0, mood_value=1.0)
    assert blink_count(afraid).sum() > 1.3 * blink_count(closure).sum()
    # the head moves a little: degrees of roll, a few pixels
    assert 0.002 < np.abs(heads[:, :, 0]).max() < np.deg2rad(3)
    assert 0.2 < np.abs(heads[:, :, 2:]).max() < 8.0


def test_life_parts_switch_off():
    off = LifeConfig(blink=False, head=False, eyes=False)
    table, closure, heads = _run_life(off, 20, 5.0)
    assert closure.max() == 0 and np.abs(heads).max() == 0 and np.abs(table.gaze).max() == 0


def test_an_idle_head_never_eases_into_denormals():
    """A face that showed an expression and then stayed idle ~40 s would ease its head
    offset into float32 denormals (every later pass ~3x slower); they are set to 0."""
    rng = np.random.default_rng(2)
    n = 6
    table = LifeTable(n, LifeConfig(), rng, np.full(n, 230.0), np.zeros(2, np.float32))
    mood, label, strength = np.zeros((n, 2), np.float32), np.full(n, -1), np.ones(n, np.float32)
    table.head_expr[:] = np.float32(0.01)
    table.head_expr[0] = np.float32(-0.02)
    table.head_expr[1] = 0.0
    dt = 1 / 60
    for k in range(60 * 60):  # a minute: ~37 s to reach the denormals from 0.01
        table.step(k * dt, dt, rng, mood, label, strength)
        e = np.abs(table.head_expr)
        assert ((e == 0) | (e >= np.finfo(np.float32).tiny)).all() or k % 60, k
    assert (table.head_expr == 0).all()  # all eased out, exactly
    table.head_expr[2] = np.float32(0.5)  # normal values are eased, never zeroed
    table.step(3600 * dt, dt, rng, mood, label, strength)
    assert (table.head_expr[2] > 0.45).all()
