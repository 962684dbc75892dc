"""The clip frame store's room: it grows while it compacts, never inside a tick's clips."""

from __future__ import annotations

import numpy as np

from sim.frames import GROW_SLACK, RESERVE, FrameStore


def _fill(store: FrameStore, rng: np.random.Generator, frames: int) -> list[int]:
    """Clips of 20-40 frames until ``frames`` more are stored; their ids."""
    ids, goal = [], store.used + frames
    while store.used < goal:
        t = int(rng.integers(20, 41))
        ids.append(store.add(rng.normal(size=(t, 3, 2)).astype(np.float32), {"a": 1}, "x"))
    return ids


def test_a_fresh_store_reserves_room_for_a_crowd_that_keeps_more_than_it_compacts_at():
    store = FrameStore(3, ("a",))
    assert len(store.frames) == RESERVE * store.max_frames + GROW_SLACK
    # a compaction that keeps 1.5 x max_frames (a 100k crowd keeps ~1.4x) needs no growth
    assert store.room(3 * store.max_frames // 2) <= len(store.frames)


def test_a_compaction_keeping_much_grows_the_store_and_the_clips_after_it_fit():
    rng = np.random.default_rng(3)
    store = FrameStore(3, ("a",), max_frames=1000)  # room: 4,000 + GROW_SLACK frames
    ids = _fill(store, rng, len(store.frames) - 100)
    before = {
        c: store.frames[store.offsets[c] : store.offsets[c] + store.lengths[c]].copy() for c in ids
    }
    keep = np.array(ids[1::3] + ids[2::3], np.int64)  # two thirds, in gaps
    capacity = len(store.frames)
    store.compact(keep)
    assert store.kept == store.used == sum(len(before[c]) for c in keep.tolist())
    assert len(store.frames) > capacity  # grown now ...
    assert len(store.frames) >= store.room(store.kept)
    for c in keep.tolist():  # ... with the kept clips where their offsets say
        a = int(store.offsets[c])
        assert store.frames[a : a + store.lengths[c]].tobytes() == before[c].tobytes()
    dropped = sorted(set(ids) - set(keep.tolist()))
    assert all(store.clips[c] is None and store.lengths[c] == 0 for c in dropped)
    # ... so the clips until the next compaction is due (and a tick's more) never grow it
    grown = store.frames
    while not store.full():
        _fill(store, rng, 1)  # a clip at a time: full as soon as it is
    _fill(store, rng, GROW_SLACK - 100)
    assert store.frames is grown


def test_a_compaction_with_room_to_spare_moves_clips_in_place():
    rng = np.random.default_rng(4)
    store = FrameStore(3, ("a",), max_frames=1000)
    ids = _fill(store, rng, 3000)
    frames = store.frames
    store.compact(np.array(ids[::4], np.int64))
    assert store.frames is frames and store.kept == store.used
    assert store.full() is False
