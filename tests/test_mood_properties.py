"""Property tests: the mood stays a mood; decay always comes home."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sim.behaviour.choose import choose_action, dominant_emotion
from sim.behaviour.decay import DecayPool, decay_mood
from sim.behaviour.mindmap import CURVES, Action, MindMap
from sim.behaviour.mood import ptraits, stimulus_vector, update_mood

unit = st.floats(0.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def crowd(draw):
    n = draw(st.integers(1, 12))
    e = draw(st.integers(1, 8))
    dtype = draw(st.sampled_from([np.float32, np.float64]))

    def grid():
        return draw(arrays(dtype, (n, e), elements=st.floats(0, 1, width=32)))

    def param():
        if draw(st.booleans()):
            return draw(unit)
        return draw(arrays(np.float64, (n,), elements=unit))

    return {
        "mood": grid(),
        "weights": grid(),
        "affect": grid() if draw(st.booleans()) else None,
        "personality": grid(),
        "context": grid() if draw(st.booleans()) else None,
        "alpha": param(),
        "beta": param(),
        "lam": param(),
    }


@settings(max_examples=200, deadline=None)
@given(crowd(), st.integers(1, 5))
def test_blend_keeps_mood_in_unit_range_and_finite(c, steps):
    mood = c["mood"]
    traits = ptraits(c["personality"], c["context"])
    for _ in range(steps):
        s = stimulus_vector(c["weights"], c["affect"], c["lam"])
        mood = update_mood(mood, s, traits, alpha=c["alpha"], beta=c["beta"], form="blend")
        assert mood.shape == c["mood"].shape and mood.dtype == c["mood"].dtype
        assert np.all(np.isfinite(mood))
        assert np.all((mood >= 0.0) & (mood <= 1.0))


@settings(max_examples=100, deadline=None)
@given(crowd())
def test_paper_form_also_stays_in_unit_range_for_inputs_in_range(c):
    s = stimulus_vector(c["weights"], c["affect"], c["lam"])
    traits = ptraits(c["personality"], c["context"])
    mood = update_mood(c["mood"], s, traits, alpha=c["alpha"], beta=c["beta"], form="paper")
    assert np.all(np.isfinite(mood)) and np.all((mood >= 0.0) & (mood <= 1.0))


@settings(max_examples=200, deadline=None)
@given(
    crowd(),
    st.floats(0.0, 100.0),
    st.floats(0.0, 50.0),
    st.sampled_from(CURVES),
    st.floats(0.0, 1.0),
)
def test_decay_ends_exactly_at_personality_and_stays_between(c, duration, extra, curve, frac):
    start, target = c["mood"], c["personality"]
    n = start.shape[0]
    end = decay_mood(start, target, np.full(n, duration + extra), duration, curve)
    np.testing.assert_array_equal(end, target)
    mid = decay_mood(start, target, np.full(n, duration * frac), duration, curve)
    lo, hi = np.minimum(start, target), np.maximum(start, target)
    tol = 1e-6
    assert np.all((mid >= lo - tol) & (mid <= hi + tol))


@settings(max_examples=100, deadline=None)
@given(
    crowd(),
    st.lists(st.floats(0.001, 2.0), min_size=1, max_size=30),
    st.floats(0.0, 5.0),
    st.sampled_from(CURVES),
)
def test_decay_pool_always_comes_home(c, dts, duration, curve):
    mood, personality = c["mood"].copy(), c["personality"]
    n, e = mood.shape
    pool = DecayPool(n, e, dtype=mood.dtype)
    pool.configure(slice(None), duration=duration, curve=curve, hint_interval=0.5)
    pool.restart(slice(None), mood)
    for dt in dts:
        pool.advance(dt, mood, personality)
    pool.advance(duration + 1e-3, mood, personality)  # past the end, whatever came before
    np.testing.assert_array_equal(mood, personality)
    assert not pool.active.any()


EMO = ("a", "b", "c")


@settings(max_examples=200, deadline=None)
@given(
    arrays(np.float64, (3,), elements=unit),
    st.lists(st.tuples(st.sampled_from(EMO), unit), max_size=6),
    st.integers(0, 2**32 - 1),
    st.floats(0.0, 0.5),
)
def test_choice_is_an_action_of_the_dominant_emotion(mood, specs, seed, fuzz):
    actions = {f"x{i}": Action(f"x{i}", "neutral", e, w) for i, (e, w) in enumerate(specs)}
    mm = MindMap("p", EMO, actions=actions)
    got = choose_action(mm, mood, np.random.default_rng(seed), fuzziness=fuzz)
    dom = dominant_emotion(mm, mood)
    own = mm.actions_of(dom)
    if not own:
        assert got is None
        return
    assert got in own
    best = min(abs(a.weight - mood.max()) for a in own)
    assert abs(got.weight - mood.max()) <= best + fuzz + 1e-9
