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


def test_head_rows_given_as_labels_an_array_or_blocks_ease_alike():
    """``step``'s head_row (an array, or a function making it a block at a time) gives
    the bits of ``label``; the blocks cross _HEAD_BLOCK."""
    import sim.face.life as life_mod

    n = life_mod._HEAD_BLOCK + 700
    config = LifeConfig(blink=False, eyes=False)
    tables = [
        LifeTable(n, config, np.random.default_rng(3), np.full(n, 230.0), arousal_weights(EMOTIONS))
        for _ in range(3)
    ]
    gen = np.random.default_rng(4)
    mood = gen.random((n, len(EMOTIONS))).astype(np.float32)
    amp = gen.uniform(0.5, 1.2, n).astype(np.float32)
    seen = []

    def blocks(part: slice, out: np.ndarray) -> np.ndarray:
        seen.append(part)
        return np.add(label[part], 1, out=out)

    for k in range(40):
        label = gen.integers(-1, len(life_mod.LABELS), n).astype(np.intp)
        for table, how in zip(tables, ("label", "array", "blocks"), strict=True):
            rows = {"label": None, "array": label + 1, "blocks": blocks}[how]
            table.step(k / 30, 1 / 30, gen, mood, label, amp, head_row=rows)
            table.settle()
        for other in tables[1:]:
            assert np.array_equal(tables[0].head_expr, other.head_expr)
            assert np.array_equal(tables[0].head, other.head)
    assert seen[0] == slice(0, life_mod._HEAD_BLOCK) and len(seen) == 80
    assert np.abs(tables[0].head_expr).max() > 0
