"""Decay curves: start, end, midpoint and duration; restarts; hint timing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.behaviour.decay import DecayPool, decay_fraction, decay_mood, hints_due

START = np.array([[1.0, 0.0, 0.5]])
TARGET = np.array([[0.0, 1.0, 0.5]])


def _sig(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


# (curve, f(1/4), f(1/2)): hand-computed
CURVES = [
    ("linear", 0.25, 0.5),
    ("quadratic", 0.0625, 0.25),
    ("sigmoid", (_sig(-2.5) - _sig(-5)) / (_sig(5) - _sig(-5)), 0.5),
]


@pytest.mark.parametrize(("curve", "quarter", "mid"), CURVES)
def test_curve_start_end_midpoint_and_duration(curve, quarter, mid):
    duration = 4.0

    def at(t: float) -> np.ndarray:
        return decay_mood(START, TARGET, np.array([t]), duration, curve)

    np.testing.assert_array_equal(at(0.0), START)  # exactly the start
    np.testing.assert_array_equal(at(duration), TARGET)  # exactly the target, at duration
    np.testing.assert_array_equal(at(duration + 3.0), TARGET)  # and stays there
    np.testing.assert_allclose(at(duration / 2), (1 - mid) * START + mid * TARGET)
    np.testing.assert_allclose(at(duration / 4), (1 - quarter) * START + quarter * TARGET)
    # still moving just before the end: the duration is the whole decay
    assert not np.allclose(at(duration * 0.9), TARGET, atol=1e-3)
    # monotone from start to target
    f = decay_fraction(np.linspace(0, 1, 101), curve)
    assert f[0] == 0.0 and f[-1] == 1.0 and np.all(np.diff(f) > 0)


def test_sigmoid_quarter_value():
    # (s(-2.5) - s(-5)) / (s(5) - s(-5)) with k = 10
    assert decay_fraction(0.25, "sigmoid") == pytest.approx(0.0701037, abs=1e-6)
    assert decay_fraction(0.75, "sigmoid") == pytest.approx(1 - 0.0701037, abs=1e-6)


def test_per_row_curves_durations_and_zero_duration():
    start = np.tile(START, (4, 1))
    target = np.tile(TARGET, (4, 1))
    got = decay_mood(
        start,
        target,
        np.array([1.0, 1.0, 1.0, 1.0]),
        np.array([2.0, 2.0, 4.0, 0.0]),
        ["linear", "quadratic", "sigmoid", "linear"],
    )
    f = [0.5, 0.25, decay_fraction(0.25, "sigmoid"), 1.0]
    for i in range(4):
        np.testing.assert_allclose(got[i], (1 - f[i]) * START[0] + f[i] * TARGET[0])
    np.testing.assert_array_equal(got[3], TARGET[0])  # zero duration: at once


def test_float32_and_in_place():
    s = START.astype(np.float32).copy()
    res = decay_mood(s, TARGET, np.array([2.0]), 4.0, "linear", out=s)
    assert res is s and s.dtype == np.float32
    np.testing.assert_allclose(s, [[0.5, 0.5, 0.5]])


def test_bad_input():
    with pytest.raises(ValueError, match="curve: expected one of linear, quadratic, sigmoid"):
        decay_mood(START, TARGET, np.array([1.0]), 1.0, "cubic")
    with pytest.raises(ValueError, match=r"elapsed: expected shape \(1,\)"):
        decay_mood(START, TARGET, np.array([1.0, 2.0]), 1.0, "linear")
    with pytest.raises(ValueError, match=">= 0"):
        decay_mood(START, TARGET, np.array([1.0]), -1.0, "linear")


def test_new_stimulus_restarts_decay_from_current_mood():
    pool = DecayPool(2, 3, dtype=np.float64)
    pool.configure([0, 1], duration=4.0, curve="linear")
    mood = np.vstack([START, START]).copy()
    personality = np.vstack([TARGET, TARGET])
    pool.restart([0, 1], mood)
    for _ in range(4):  # 2 s of 4: half way
        pool.advance(0.5, mood, personality)
    np.testing.assert_allclose(mood, [[0.5, 0.5, 0.5]] * 2)
    # a new stimulus on row 0 moves its mood; decay restarts from there
    mood[0] = [0.9, 0.1, 0.9]
    pool.restart([0], mood)
    np.testing.assert_array_equal(pool.start[0], [0.9, 0.1, 0.9])
    assert pool.elapsed[0] == 0.0
    pool.advance(2.0, mood, personality)
    np.testing.assert_allclose(mood[0], [0.45, 0.55, 0.7])  # half way from the new start
    np.testing.assert_array_equal(mood[1], TARGET[0])  # row 1 finished on time
    assert pool.active.tolist() == [True, False]
    pool.advance(2.0, mood, personality)
    np.testing.assert_array_equal(mood[0], TARGET[0])
    assert not pool.active.any()
    before = mood.copy()
    assert pool.advance(1.0, mood, personality).size == 0  # nothing decays: untouched
    np.testing.assert_array_equal(mood, before)


def test_hints_every_interval_while_decaying():
    pool = DecayPool(3, 3)
    pool.configure([0, 1], duration=6.0, curve="sigmoid", hint_interval=2.0)
    pool.configure([2], duration=6.0, curve="sigmoid", hint_interval=None)
    mood = np.tile(START, (3, 1)).astype(np.float32)
    personality = np.tile(TARGET, (3, 1)).astype(np.float32)
    pool.restart([0, 1, 2], mood)
    times = {0: [], 1: [], 2: []}
    t = 0.0
    for _ in range(16):  # 8 s in 0.5 s steps
        t += 0.5
        for row in pool.advance(0.5, mood, personality):
            times[int(row)].append(t)
    assert times == {0: [2.0, 4.0], 1: [2.0, 4.0], 2: []}  # none at the end (6 s)


def test_hints_due_direct():
    got = hints_due([0.9, 1.9, 0.5, 0.9], [1.1, 2.1, 0.6, 1.1], [5, 5, 5, 1.0], [1, 1, 1, np.inf])
    assert got.tolist() == [True, True, False, False]
