"""Eq. 2-4 against hand-computed numbers, vectorised, in place, both forms."""

from __future__ import annotations

import numpy as np
import pytest

from sim.behaviour.mood import ptraits, stimulus_vector, update_mood


def test_eq2_stimulus_hand_computed():
    a = np.array([[0.8, 0.2, 0.0]])
    aff = np.array([[0.5, 0.0, 1.0]])
    # (1 - 0.3) * a + 0.3 * aff = [0.56 + 0.15, 0.14, 0.30]
    np.testing.assert_allclose(stimulus_vector(a, aff, 0.3), [[0.71, 0.14, 0.30]])
    # no affection: zero, so only (1 - lambda) ActionEmot is left
    np.testing.assert_allclose(stimulus_vector(a, None, 0.3), [[0.56, 0.14, 0.0]])


def test_eq2_per_row_lambda():
    a = np.array([[0.8, 0.2], [0.8, 0.2], [0.8, 0.2]])
    aff = np.array([[0.1, 0.9], [0.1, 0.9], [0.1, 0.9]])
    got = stimulus_vector(a, aff, np.array([0.0, 1.0, 0.5]))
    np.testing.assert_allclose(got, [[0.8, 0.2], [0.1, 0.9], [0.45, 0.55]])


def test_eq3_ptraits_hand_computed():
    np.testing.assert_allclose(ptraits([[0.4, 0.6]], [[0.2, 0.0]]), [[0.3, 0.3]])
    # no background context: zero
    np.testing.assert_allclose(ptraits([[0.4, 0.6]]), [[0.2, 0.3]])


def test_eq4_blend_and_paper_hand_computed():
    mood = np.array([[0.2, 0.8]])
    s = np.array([[1.0, 0.0]])
    p = np.array([[0.4, 0.6]])
    # 0.75 * mood + 0.25 * (0.6 s + 0.4 p) = [0.15 + 0.19, 0.60 + 0.06]
    blend = update_mood(mood, s, p, alpha=0.6, beta=0.25)
    np.testing.assert_allclose(blend, [[0.34, 0.66]])
    # |0.75 * mood - 0.25 * (0.6 s + 0.4 p)| = [|0.15 - 0.19|, |0.60 - 0.06|]
    paper = update_mood(mood, s, p, alpha=0.6, beta=0.25, form="paper")
    np.testing.assert_allclose(paper, [[0.04, 0.54]])


def test_paper_form_lowers_a_high_mood_under_a_strong_positive_stimulus():
    mood = np.array([[0.9]])  # already very happy
    strong = np.array([[1.0]])  # the strongest happy stimulus
    traits = np.array([[1.0]])
    paper = update_mood(mood, strong, traits, alpha=0.5, beta=0.5, form="paper")
    blend = update_mood(mood, strong, traits, alpha=0.5, beta=0.5, form="blend")
    # as printed: |0.45 - 0.5| = 0.05, happiness collapses
    np.testing.assert_allclose(paper, [[0.05]])
    assert paper[0, 0] < mood[0, 0]
    # blend: 0.45 + 0.5 = 0.95, happier still
    np.testing.assert_allclose(blend, [[0.95]])
    assert blend[0, 0] > mood[0, 0]


def test_blend_clips_inputs_outside_unit_range():
    got = update_mood([[0.9, 0.1]], [[3.0, -2.0]], [[1.0, 0.0]], alpha=1.0, beta=1.0)
    np.testing.assert_array_equal(got, [[1.0, 0.0]])


def test_per_row_parameters_match_row_by_row():
    rng = np.random.default_rng(1)
    m, s, p = rng.random((3, 50, 7))
    alpha, beta = rng.random(50), rng.random(50)
    for form in ("blend", "paper"):
        got = update_mood(m, s, p, alpha=alpha, beta=beta, form=form)
        rows = [
            update_mood(m[i], s[i], p[i], alpha=alpha[i], beta=beta[i], form=form)
            for i in range(50)
        ]
        np.testing.assert_allclose(got, np.stack(rows), rtol=1e-12)
        np.testing.assert_allclose(
            update_mood(m, s, p, alpha=alpha[:, None], beta=beta[:, None], form=form), got
        )


def test_float32_pool_updated_in_place_and_with_aliases():
    rng = np.random.default_rng(2)
    m, s, p = rng.random((3, 100, 7), dtype=np.float32)
    want = update_mood(m, s, p, alpha=0.3, beta=0.7)
    assert want.dtype == np.float32
    pool = m.copy()
    res = update_mood(pool, s, p, alpha=0.3, beta=0.7, out=pool)
    assert res is pool
    np.testing.assert_array_equal(pool, want)
    s2 = s.copy()  # out aliasing an input that is read later
    update_mood(m, s2, p, alpha=0.3, beta=0.7, out=s2)
    np.testing.assert_allclose(s2, want, rtol=1e-6)
    assert stimulus_vector(s, p, 0.2).dtype == np.float32
    assert ptraits(p).dtype == np.float32


def test_broadcast_shared_rows():
    m = np.zeros((4, 2))
    got = update_mood(m, [1.0, 0.0], [0.0, 0.0], alpha=1.0, beta=0.5)
    np.testing.assert_allclose(got, np.tile([0.5, 0.0], (4, 1)))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"alpha": 1.5}, r"alpha must be in \[0, 1\], got 1.5"),
        ({"beta": -0.1}, r"beta must be in \[0, 1\]"),
        ({"alpha": np.ones(3)}, r"alpha: expected a scalar or shape \(4,\)"),
        ({"form": "plus"}, r"form: expected one of blend, paper, got 'plus'"),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        update_mood(np.zeros((4, 2)), np.zeros((4, 2)), np.zeros((4, 2)), **kwargs)


def test_per_row_parameters_need_rows():
    with pytest.raises(ValueError, match=r"alpha: expected a scalar for arrays of shape \(2,\)"):
        update_mood(np.zeros(2), np.zeros(2), np.zeros(2), alpha=np.ones(2))


def test_bad_shapes():
    with pytest.raises(ValueError, match=r"stimulus: expected shape \(4, 2\).*got \(4, 3\)"):
        update_mood(np.zeros((4, 2)), np.zeros((4, 3)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"lam must be in \[0, 1\]"):
        stimulus_vector(np.zeros((2, 2)), None, 2.0)
