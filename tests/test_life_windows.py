"""LifeTable's event windows (blinks, saccades) give the bits of a pass over every face."""

from __future__ import annotations

import numpy as np

from sim.face.life import LifeConfig, LifeTable, arousal_weights

EMOTIONS = ("happiness", "fear", "surprise")


def _plain_step(table: LifeTable, t: float, rng: np.random.Generator, mood: np.ndarray) -> None:
    """Blinks and saccades as a scan of every row (the rule the windows must keep)."""
    c = table.config
    u = (t - table.blink_start) / table.blink_len
    shut = (u > 0) & (u < 1)
    table.blink[:] = 0.0
    table.blink[shut] = np.sin(np.pi * u[shut]) ** 0.6
    done = np.nonzero(u >= 1)[0]
    if len(done):
        speed = 1.0 + 0.6 * np.clip(mood[done] @ table.arousal, 0.0, 1.0)
        mean = 60.0 / (table.blink_rate[done] * speed)
        gap = rng.gamma(3.0, mean / 3.0)
        table.blink_start[done] += table.blink_len[done] + np.maximum(gap, 0.25)
    due = np.nonzero(table.next_saccade <= t)[0]
    if len(due):
        g = rng.normal(0.0, [0.022, 0.008], (len(due), 2))
        table.gaze[due] = np.clip(g, [-0.05, -0.02], [0.05, 0.02])
        fix = rng.lognormal(np.log(c.saccade_interval * 0.8), 0.5, len(due))
        table.next_saccade[due] = t + np.clip(fix, 0.15, 4.0)


def _pair(n: int):
    config = LifeConfig(head=False)
    tables = [
        LifeTable(n, config, np.random.default_rng(3), np.full(n, 230.0), arousal_weights(EMOTIONS))
        for _ in range(2)
    ]
    return tables, [np.random.default_rng(9), np.random.default_rng(9)]


def test_windows_match_a_scan_of_every_face_even_when_the_clock_jumps():
    n = 3000
    (fast, plain), (rng_a, rng_b) = _pair(n)
    mood = np.random.default_rng(1).random((n, len(EMOTIONS))).astype(np.float32)
    label = np.full(n, -1, np.intp)
    amp = np.ones(n, np.float32)
    # steady ticks, a repeated time, a jump past the window, a clock that goes back
    times = [k / 30 for k in range(200)] + [200 / 30, 9.0, 9.0 + 1 / 30, 4.0, 4.5]
    times += [4.5 + k / 60 for k in range(1, 90)]
    for t in times:
        fast.step(t, 1 / 30, rng_a, mood, label, amp)
        _plain_step(plain, t, rng_b, mood)
        assert np.array_equal(fast.blink, plain.blink)
        assert np.array_equal(fast.blink_start, plain.blink_start)
        assert np.array_equal(fast.next_saccade, plain.next_saccade)
        assert np.array_equal(fast.gaze, plain.gaze)
    assert rng_a.random() == rng_b.random()  # the same draws, in the same order
