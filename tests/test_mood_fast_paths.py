"""The mood part's fast paths give the checked, general paths' bits.

- ``DecayPool``'s step table (one set of decay parameters) and its compact set of
  running rows against the computed path (the same rows with parameters that vary by
  row), including a lag off the table, a change of ``dt`` and a ``configure``;
- ``mood_after_stimuli`` against eq. 2-4 composed from the checked functions;
- ``choose_actions``' one bounded draw against the row-by-row scalar draws (same
  stream, same generator state after);
- ``put_rows`` against fancy assignment;
- a ``StimulusBatch`` against the same stimuli queued one ``Stimulus`` at a time.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_choose import MAP, mindmap
from test_systems import make_world

from sim.behaviour.choose import ActionChoice, choose_action, choose_actions
from sim.behaviour.columns import put_rows
from sim.behaviour.decay import DecayPool
from sim.behaviour.mood import mood_after_stimuli, ptraits, stimulus_vector, update_mood
from sim.tick import Stimulus, StimulusBatch

DT = 1 / 30


def _run_pool(n_extra: int, lags: list[float], seed: int = 4, dts: tuple = (DT,), steps=120):
    """A pool of 60 decaying rows (+ ``n_extra`` idle rows with another duration, which
    takes the table away), restarted at random ticks; moods, hints, ends and elapsed
    times per step (``dts`` in turn, 40 steps each)."""
    rng = np.random.default_rng(seed)
    n, e = 60 + n_extra, 5
    pool = DecayPool(n, e, np.float32)
    pool.configure(slice(None), duration=1.5, curve="sigmoid", hint_interval=0.4)
    if n_extra:
        pool.configure(slice(60, None), duration=9.0, curve="linear")
    target = np.vstack([rng.random((60, e), dtype=np.float32), np.zeros((n_extra, e), np.float32)])
    mood = target.copy()
    out = []
    for step in range(steps):
        if step % 7 == 0:
            rows = rng.choice(60, 9, replace=False)
            mood[rows] = rng.random((9, e), dtype=np.float32)
            pool.restart(rows, mood, lag=lags[step % len(lags)])
        due = pool.advance(dts[step // 40 % len(dts)], mood, target)
        out.append((mood[:60].tobytes(), due.tolist(), pool.active[:60].tolist()))
        if step % 5 == 0:  # reading ``elapsed`` brings the running rows' up to date
            out.append(pool.elapsed[:60].tobytes())
    return out, pool


@pytest.mark.parametrize("lags", [[DT, 0.0], [DT, 0.0, 0.07]])
def test_decay_step_table_gives_the_computed_bits(lags):
    fast, pool = _run_pool(0, lags)
    assert pool._steps[DT] is not None  # one set of parameters: the table exists
    assert (pool._running is None) == (0.07 in lags)  # an odd lag leaves the running set
    slow, other = _run_pool(1, lags)
    assert other._steps[DT] is None  # parameters vary by row: computed
    assert fast == slow
    assert any(due for _, due, _ in fast[::2])  # hints were due along the way


def test_running_rows_in_chunks_give_the_same_bits(monkeypatch):
    from sim.behaviour import decay

    whole, _ = _run_pool(0, [DT, 0.0])
    monkeypatch.setattr(decay, "CHUNK", 7)  # 60 rows: several chunks and a short one
    chunked, pool = _run_pool(0, [DT, 0.0])
    assert pool._running is not None and chunked == whole


def test_running_set_survives_dt_changes_and_reconfiguring():
    dts = (DT, 0.05, DT, DT, DT)
    fast, pool = _run_pool(0, [DT, 0.0, DT], dts=dts, steps=200)
    assert pool._running is not None  # back on the table after the change
    slow, _ = _run_pool(1, [DT, 0.0, DT], dts=dts, steps=200)
    assert fast == slow
    # parameters change while rows run: the set goes, the computed path takes over
    mood = np.random.default_rng(1).random((60, 5), dtype=np.float32)
    target = np.zeros_like(mood)
    pool.restart(np.arange(60), mood, lag=DT)
    pool.advance(DT, mood, target)
    assert pool._running is not None
    pool.configure(slice(0, 30), duration=0.5, curve="linear")
    assert pool._running is None
    for _ in range(20):
        pool.advance(DT, mood, target)
    assert not pool.active[:30].any() and pool.active[30:].all()
    np.testing.assert_array_equal(mood[:30], 0.0)


def test_mood_kernel_is_eq_2_to_4_bit_for_bit():
    rng = np.random.default_rng(2)
    k, e = 257, 7
    mood, emot, affect, pers, ctx = (rng.random((k, e), dtype=np.float32) for _ in range(5))
    lam = np.where(rng.random(k) < 0.5, np.float32(0.3), np.float32(0.0))
    for form in ("blend", "paper"):
        want = update_mood(
            mood,
            stimulus_vector(emot, affect, lam=lam),
            ptraits(pers, ctx),
            alpha=0.6,
            beta=0.5,
            form=form,
        )
        got = mood_after_stimuli(mood, emot, affect, lam, pers, ctx, alpha=0.6, beta=0.5, form=form)
        assert got.dtype == np.float32 and got.tobytes() == want.tobytes()


# the same actions declared out of weight order (candidates not consecutive), and a
# wide fuzziness (all three happiness actions can tie)
UNORDERED = MAP.replace("laugh: {emotion: happiness, weight: 0.8}", "").replace(
    "  smile:", "  laugh: {emotion: happiness, weight: 0.8}\n  smile:"
)


@pytest.mark.parametrize("which", ["ordered", "pairs", "unordered", "wide", "two maps"])
def test_batched_draws_are_the_scalar_draws(which):
    maps = {
        "ordered": [mindmap()],
        # grin 0.15 from smile and 0.35 from laugh, fuzziness 0.05: ties of two only
        "pairs": [mindmap(MAP.replace("weight: 0.34", "weight: 0.45"))],
        "unordered": [mindmap(UNORDERED)],
        "wide": [mindmap(UNORDERED.replace("fuzziness: 0.05", "fuzziness: 0.6"))],
        "two maps": [mindmap(), mindmap(UNORDERED.replace("fuzziness: 0.05", "fuzziness: 0.3"))],
    }[which]
    codes = {name: k for k, name in enumerate(maps[0].actions)}
    choices = [ActionChoice(mm, codes) for mm in maps]
    ordered = {"ordered": [True], "pairs": [True], "two maps": [True, False]}.get(which, [False])
    assert [c.ordered for c in choices] == ordered
    assert [c.pairs for c in choices] == [which == "pairs"] * len(maps)
    moods = np.random.default_rng(1).random((300, 3)).astype(np.float32)
    moods[::3] = (0.32, 0.1, 0.1)  # inside the smile/grin tie: drawn
    moods[1::7] = (0.37, 0.1, 0.1)  # the "pairs" map's smile/grin tie
    mids = np.random.default_rng(2).integers(0, len(maps), 300).astype(np.int16)
    a, b = np.random.default_rng(7), np.random.default_rng(7)
    got = choose_actions(choices, mids, moods, a)
    want = [choose_action(maps[i], m, b) for i, m in zip(mids.tolist(), moods, strict=True)]
    assert got.dtype == np.int32
    assert got.tolist() == [-1 if w is None else codes[w.name] for w in want]
    assert a.bit_generator.state == b.bit_generator.state
    assert -1 in got.tolist()  # sadness has no action


def test_put_rows_is_fancy_assignment():
    rng = np.random.default_rng(0)
    pool = rng.random((50, 7), dtype=np.float32)
    rows = rng.choice(50, 20, replace=False)
    values = rng.random((20, 7), dtype=np.float32)
    want = pool.copy()
    want[rows] = values
    put_rows(pool, rows, values)
    np.testing.assert_array_equal(pool, want)
    mixed = pool.astype(np.float64)  # another dtype: the plain path
    put_rows(mixed, rows, values)
    np.testing.assert_array_equal(mixed[rows], values.astype(np.float64))


def test_a_batch_is_its_stimuli_one_by_one(tmp_path):
    """The same mixed queue (known, copied, unknown, world weights, a receiver twice)
    as objects and as batches: the same moods, events and performers."""
    results = []
    for batched in (False, True):
        w = make_world(tmp_path)
        ann, ben, cat, jo = (w.row_of(x) for x in ("ann", "ben", "cat", "jo"))
        blast = np.array([0.0] * len(w.emotions), np.float32)
        blast[w.emotions.index("fear")] = 0.9
        items = [
            (ben, "gift", ann, 0, None, None),  # known, with affection towards ann
            (jo, "smile", ann, 1, None, None),  # jester copies smile from ann
            (cat, "nonsense", -1, 0, None, None),  # nobody knows it
            (ben, "insult", cat, 0, None, None),  # ben again: a second round
            (ann, "explosion", -1, 0, blast, (0.5, 0.0)),  # world weights, an origin
            (cat, "explosion", -1, 0, blast, (0.5, 0.0)),
        ]
        if batched:
            for t, name, src, hop, weights, origin in items:
                one = np.array([t])
                w.queues.stimuli.append(
                    StimulusBatch(
                        one, [name], one * 0, one * 0 + src, one * 0 + hop, weights, origin
                    )
                )
        else:
            for t, name, src, hop, weights, origin in items:
                w.queues.stimuli.append(Stimulus(t, name, src, weights, hop, origin))
        w.step()
        results.append((w.moods.tobytes(), w.events, sorted(w.queues.performed)))
        w.close()
    assert results[0] == results[1]
    events = results[0][1]
    assert {e["how"] for e in events} == {"known", "copied", "unknown", "world"}
    assert [e["target"] for e in events].count("ben") == 2


def test_kept_neighbours_are_the_trees_answers():
    """The tree's answers less the row itself. Across blocks, on a grid whose radii
    hit neighbours exactly (1 and 2 m), with rows asked for in any order and more than
    once."""
    from scipy.spatial import cKDTree

    from sim.behaviour import neighbours as nb

    side = 90  # 8,100 rows: two blocks
    k = np.arange(side * side)
    position = np.stack([k % side, k // side], axis=1).astype(np.float32)
    radius = np.random.default_rng(3).choice([1.0, 1.6, 2.0], len(k)).astype(np.float32)
    tree = cKDTree(position.astype(np.float64))
    kept = nb.Neighbours(tree, position, radius)
    rows = np.random.default_rng(4).choice(len(k), 300)
    lens, flat = kept.of(rows)
    want = tree.query_ball_point(
        position[rows].astype(np.float64), radius[rows], return_sorted=True
    )
    want = [[j for j in w if j != row] for w, row in zip(want, rows.tolist(), strict=True)]
    assert lens.tolist() == [len(w) for w in want]
    assert flat.tolist() == [j for w in want for j in w]
    assert kept.built.all() and kept.of(rows[:0])[1].size == 0


def test_event_log_blocks_read_from_any_record():
    """``EventLog`` keeps a batch as one block; its records, read from any record on
    (mid-block too), are the per-record tuples in order."""
    from sim.eventlog import EventLog

    log = EventLog()
    before = np.arange(6, dtype=np.float32).reshape(3, 2)
    after = before + 1
    cols = np.array([[4, 5, 6], [1, 0, 1], [-1, 2, -1], [0, 1, 0]], np.int64)
    names = np.array(["smile", "frown", None], object)
    log.add(
        3,
        0.1,
        cols,
        ["gift", "smile"],
        ["known", "copied"],
        np.array([0, 1, 0]),
        before,
        after,
        names,
        np.array([1, -1, 0], np.int32),
    )
    log.add(4, 0.2, np.zeros((4, 0), np.int64), [], None, None, None, None, None, None)
    log.add(
        4,
        0.2,
        np.array([[4], [0], [-1], [0]], np.int64),
        ["nonsense"],
        None,
        None,
        None,
        None,
        None,
        None,
    )
    assert len(log) == 4
    want = [
        (3, 0.1, 4, -1, "smile", "known", 0, before, after, 0, "frown"),
        (3, 0.1, 5, 2, "gift", "copied", 1, before, after, 1, None),
        (3, 0.1, 6, -1, "smile", "known", 0, before, after, 2, "smile"),
        (4, 0.2, 4, -1, "nonsense", None, 0, None, None, 0, None),
    ]
    assert list(log) == want
    for start in range(6):
        assert list(log.records(start)) == want[start:]


def test_first_claims_are_the_sorted_first_claims():
    """``PerceptionSystem.first_claims`` (a blast's path) marks the claims the sort
    path (a tick's few) keeps: each receiver's first, in pair order."""
    from types import SimpleNamespace

    from systems.perception import PerceptionSystem

    rng = np.random.default_rng(3)
    proc = PerceptionSystem.__new__(PerceptionSystem)
    proc.placement, proc._first = SimpleNamespace(radius=np.zeros(500)), None
    for k in (1, 7, 3000):
        claim = rng.integers(0, 500, k)
        order = claim.argsort(kind="stable")
        keep = np.ones(k, bool)
        keep[1:] = claim[order][1:] != claim[order][:-1]
        want = np.sort(order[keep])
        np.testing.assert_array_equal(np.flatnonzero(proc.first_claims(claim)), want)
