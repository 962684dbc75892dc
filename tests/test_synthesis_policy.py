"""The synthesis policy (issue 15): what a crowd synthesises, and what it makes from
stored frames instead.

Returns to neutral from stored frames (an onset reversed, or the nearest bank onset
restarted from the face's peak), follow-ups of re-peaked versions restarted from their
base's, actions served when due, turns kept while waiting, the version budget and
compaction: through scenes and worlds on the builtin graphs; ``restart`` and
``row_groups`` on numbers; bad values through the loader and ``crowdface run``.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sim.assembly import build_world
from sim.errors import SceneError
from sim.motion.versions import region_progress, restart, restart_fade, restart_many, top_speed
from sim.scene import load_scene
from sim.tables import ClipKind, FaceState
from sim.unique import distinct
from systems.synthesis import NOT_MADE, first_and_inverse, row_groups

ROOT = Path(__file__).resolve().parents[1]

SCENE = """\
seed: {seed}
tick_rate: 10
duration: 6s
face: {{hold: 300ms, variants: 2, burst_variants: 2{extra}}}
life: {{timing: {{latency: 100ms}}}}
mindmaps:
  folk:
    stimuli:
      gift: {{happiness: 0.9}}
      boo: {{surprise: 0.9}}
    actions:
      smile: {{label: happiness, emotion: happiness, weight: 0.9}}
      gasp: {{label: surprise, emotion: surprise, weight: 0.9, then: smile}}
crowds:
  - name: folk
    count: 24
    mindmap: folk
    layout: grid
    center: [0, 0]
    size: [60, 60]
    personality: {{happiness: 0.1}}
"""


def _world(tmp_path, graphs, *, seed=3, extra=""):
    path = tmp_path / "policy.yaml"
    path.write_text(textwrap.dedent(SCENE.format(seed=seed, extra=extra)))
    return build_world(load_scene(path), graphs=graphs)


def _clip(store, cid: int) -> np.ndarray:
    a = int(store.offsets[cid])
    return store.frames[a : a + int(store.lengths[cid])].copy()


def _play(world, stimuli: dict[int, str], seconds: float) -> list[list[tuple]]:
    """Per face, every clip it started: (clip id, kind, frames)."""
    for row, name in stimuli.items():
        world.send_stimulus(row, name)
    f, played = world.tables.face, [[] for _ in range(len(world.names))]
    last = np.full(len(world.names), -1)
    for _ in range(world.ticks_for(seconds)):
        world.step()
        for row in np.flatnonzero((f.clip_id != last) & (f.state == FaceState.PLAYING)).tolist():
            cid = int(f.clip_id[row])
            played[row].append((cid, int(f.kind[row]), _clip(world.store, cid)))
        last = np.where(f.state == FaceState.PLAYING, f.clip_id, last)
    return played


def test_a_return_from_an_onset_is_the_onset_played_backwards(tmp_path, builtin_graphs):
    world = _world(tmp_path, builtin_graphs)
    try:
        played = _play(world, {0: "gift"}, 4.0)[0]
        synthesis = world.systems["synthesis"]
        assert [kind for _, kind, _ in played] == [ClipKind.ACTION, ClipKind.NEUTRAL]
        (_, _, onset), (_, _, back) = played
        np.testing.assert_array_equal(back, onset[::-1])
        assert synthesis.clips_made == 1 and synthesis.clips_reversed == 1
    finally:
        world.close()
    world = _world(tmp_path, builtin_graphs, extra=", returns: synthesised")
    try:
        played = _play(world, {0: "gift"}, 4.0)[0]
        synthesis = world.systems["synthesis"]
        (_, _, onset), (_, _, back) = played
        assert synthesis.clips_made == 2 and synthesis.clips_reversed == 0
        np.testing.assert_allclose(back[0], onset[-1], atol=1e-3)  # the synthesiser's own
        assert not np.array_equal(back, onset[::-1])
    finally:
        world.close()


def test_follow_ups_start_where_the_last_clip_ended_and_returns_end_neutral(
    tmp_path, builtin_graphs
):
    # 12 faces smile (onsets: the bank), 12 gasp then smile (transitions from the
    # gasp's versions' peaks, restarted; their returns: the nearest smile onset of the
    # bank, reversed and restarted from each face's own peak)
    world = _world(tmp_path, builtin_graphs)
    try:
        stimuli = {row: "gift" if row < 12 else "boo" for row in range(24)}
        played = _play(world, stimuli, 5.0)
        synthesis = world.systems["synthesis"]
        neutral = played[0][0][2][0]  # an onset's first frame: the neutral source pose
        for row, clips in enumerate(played):
            kinds = [kind for _, kind, _ in clips]
            assert kinds == [ClipKind.ACTION] * (1 if row < 12 else 2) + [ClipKind.NEUTRAL]
            for (_, _, before), (_, _, after) in zip(clips, clips[1:], strict=False):
                np.testing.assert_allclose(after[0], before[-1], atol=1e-3)
            np.testing.assert_allclose(clips[-1][2][-1], neutral, atol=1e-3)
        assert synthesis.clips_restarted > 0 and synthesis.clips_reversed > 0
        # synthesised: the 2 bank variants of each onset, transitions from their 2 ends
        # (2 variants each), a few from versions whose restart would outrun the speed
        # cap (from their own ends), and no return to neutral at all (24 faces, 12 of
        # them on 2 clips each: 36 clips without the policy)
        assert synthesis.clips_made <= 2 + 2 + 2 * 2 + 2
    finally:
        world.close()


def test_a_face_asked_to_return_from_the_neutral_source_goes_idle_without_a_clip(
    tmp_path, builtin_graphs
):
    # after a hint (which ends where it began) a face returns from the source itself:
    # nothing to play. A face still at its peak is served its return as before.
    from sim.tables import NO_ACTION
    from sim.tick import Requests

    world = _world(tmp_path, builtin_graphs)
    try:
        f, synthesis = world.tables.face, world.systems["synthesis"]
        played = _play(world, {12: "gift"}, 1.0)  # face 12 smiles and holds its peak
        assert [kind for _, kind, _ in played[12]] == [ClipKind.ACTION]
        world.step()
        rows = np.array([3, 12])
        assert (f.anchor[:, 3] == list(synthesis.sources.values())).all()
        assert f.state[3] == FaceState.IDLE and f.state[12] == FaceState.HOLDING
        f.state[rows] = FaceState.WAITING  # what playback does when a hold ends
        zeros = np.zeros(2, np.int16)
        world.queues.requests.append(Requests(rows, ClipKind.NEUTRAL, zeros, zeros + NO_ACTION))
        used, clip_3 = world.store.used, int(f.clip_id[3])
        world.step()
        assert f.state[3] == FaceState.IDLE and f.action[3] == NO_ACTION
        assert f.clip_id[3] == clip_3 and synthesis.requests.kind[3] == ClipKind.NONE
        assert f.state[12] == FaceState.PLAYING and f.kind[12] == ClipKind.NEUTRAL
        assert world.store.used > used  # face 12's return (its onset reversed)
    finally:
        world.close()


def test_same_seed_same_bytes_other_seed_differs(tmp_path, builtin_graphs):
    def run(seed):
        world = _world(tmp_path, builtin_graphs, seed=seed)
        try:
            stimuli = {row: "gift" if row % 2 else "boo" for row in range(24)}
            for row, name in stimuli.items():
                world.send_stimulus(row, name)
            poses = []
            for _ in range(world.ticks_for(4.0)):
                world.step()
                poses.append(world.poses.copy())
            return np.stack(poses)
        finally:
            world.close()

    a = run(3)
    assert np.array_equal(a, run(3))
    assert not np.array_equal(a, run(4))


def test_a_restarted_return_over_budget_waits_and_takes_no_other_clip(tmp_path, builtin_graphs):
    # a transition's return restarts the nearest bank onset reversed; when that onset's
    # own reversal is over this tick's budget, the return waits (it once indexed the
    # store with WAIT, -2: another clip's frames, kept as the return for good)
    world = _world(tmp_path, builtin_graphs)
    try:
        for row in range(24):  # smiles (onsets: the bank); gasps, then smiles (transitions)
            world.send_stimulus(row, "gift" if row < 12 else "boo")
        for _ in range(world.ticks_for(1.5)):
            world.step()
        synthesis, st = world.systems["synthesis"], world.store
        smiles = [
            cid
            for cid in range(len(st.clips))
            if st.clips[cid].label == "happiness" and not synthesis._onset[cid]
        ]
        bank = synthesis._bank("happiness")
        assert smiles and bank
        cid = smiles[0]
        onset = synthesis._nearest(cid, bank)
        synthesis._back[[cid, onset]] = NOT_MADE  # neither return made yet
        synthesis._derived_left = 1  # room for cid's return, none for the onset's reversal
        assert synthesis.return_of(cid) == -2  # WAIT
        assert synthesis._back[cid] == NOT_MADE and synthesis._derived_left == 1
        synthesis._derived_left = 2
        back = synthesis.return_of(cid)
        assert back >= 0 and st.clips[back].label == "neutral"
        np.testing.assert_allclose(_clip(st, back)[0], _clip(st, cid)[-1], atol=1e-3)
    finally:
        world.close()


def test_an_action_is_served_when_due_and_starts_on_time(tmp_path, builtin_graphs):
    path = tmp_path / "late.yaml"
    text = textwrap.dedent(SCENE.format(seed=3, extra="")).replace("latency: 100ms", "latency: 1s")
    path.write_text(text)
    world = build_world(load_scene(path), graphs=builtin_graphs)
    try:
        f = world.tables.face
        world.send_stimulus(0, "gift")
        latency = float(world.tables.life.latency[0])
        assert latency > 0.5
        states, cursors = [], []
        for _ in range(world.ticks_for(latency + 0.5)):
            world.step()
            states.append(int(f.state[0]))
            cursors.append(float(f.cursor[0]))
        served = states.index(FaceState.PLAYING)
        # not served before its latency was nearly over: it kept its idle life
        assert served >= int((latency - 0.2) * world.tick_rate)
        # and its clip starts at its latency (its time warp aside), as when served at once
        started = next(k for k, c in enumerate(cursors) if c >= 0 and states[k] != 0)
        assert abs(started - latency * world.tick_rate) <= 0.25 * latency * world.tick_rate + 1
    finally:
        world.close()


def test_the_version_budget_spreads_versions_and_keeps_every_face_apart(tmp_path, builtin_graphs):
    world = _world(tmp_path, builtin_graphs, extra=", max_versions_per_tick: 3")
    try:
        synthesis = world.systems["synthesis"]
        for row in range(24):
            world.send_stimulus(row, "gift")
        f, made, served = world.tables.face, [], np.full(24, -1)
        for _ in range(world.ticks_for(2.0)):
            before = synthesis.clips_lagged
            world.step()
            made.append(synthesis.clips_lagged - before)
            new = (served < 0) & (f.state == FaceState.PLAYING)
            served[new] = f.clip_id[new]
        assert max(made) <= 3 and sum(made) == 22  # 2 variants, then 22 versions
        assert len(set(served.tolist())) == 24  # turns kept while waiting: no repeats
    finally:
        world.close()


def test_compaction_keeps_what_faces_play_and_hold(tmp_path, builtin_graphs):
    world = _world(tmp_path, builtin_graphs)
    try:
        world.store.max_frames = 64  # compact as soon as the store holds a few clips
        synthesis = world.systems["synthesis"]
        compactions = 0
        f = world.tables.face
        for k in range(world.ticks_for(5.0)):
            if k % 5 == 0:
                world.send_stimulus(k % 24, "gift" if k % 10 else "boo")
            kept = synthesis._kept
            world.step()
            compactions += synthesis._kept != kept
            busy = f.clip_id[(f.state != FaceState.IDLE) & (f.clip_id >= 0)]
            assert (world.store.lengths[busy] > 0).all()
        assert compactions >= 1
        assert world.store.used <= max(world.store.max_frames, 2 * synthesis._kept) + 200
        # the version and stand-in tables name live clips only (compaction forgets the rest)
        lag = synthesis._lag[: len(synthesis._kid)]
        assert (world.store.lengths[lag[lag >= 0]] > 0).all()
        stand = synthesis._stand[: len(world.store.clips)]
        assert (world.store.lengths[stand[stand >= 0]] > 0).all()
    finally:
        world.close()


def test_restart_moves_the_start_and_keeps_the_end():
    t = np.linspace(0.0, 1.0, 6, dtype=np.float32)[:, None, None]
    frames = np.zeros((6, 3, 2), np.float32) + t * np.array([[1, 0], [2, 0], [0, 0]], np.float32)
    region_of, mask = np.array([0, 0, 1]), np.array([[1, 0], [1, 0], [0, 1]], np.float32)
    delta = np.array([[0.5, 0.5], [0.5, 0.5], [0.0, 1.0]], np.float32)
    out = restart(frames, delta, mask, region_of)
    np.testing.assert_allclose(out[0], frames[0] + delta)
    np.testing.assert_array_equal(out[-1], frames[-1])
    # region 0 sheds the difference along its progress; region 1 (still) with time
    np.testing.assert_allclose(out[:, 0] - frames[:, 0], (1 - t[:, 0]) * delta[0], atol=1e-6)
    np.testing.assert_allclose(out[:, 2] - frames[:, 2], (1 - t[:, 0]) * delta[2], atol=1e-6)
    assert restart(frames, delta * 100, mask, region_of, cap=1.0) is None  # too fast


def test_restart_from_a_kept_fade_is_the_same_bits():
    rng = np.random.default_rng(3)
    region_of = np.array([0, 1, 1, 2, 0])
    mask = (region_of[:, None] == np.arange(3)).astype(np.float32)
    for t in (2, 5, 31):
        frames = np.cumsum(rng.normal(size=(t, 5, 2)), axis=0).astype(np.float32)
        delta = rng.normal(size=(5, 2)).astype(np.float32)
        want = (
            frames
            + np.repeat((1.0 - region_progress(frames, mask)[:, region_of])[..., None], 2, 2)
            * delta
        )
        want[-1] = frames[-1]
        fade = restart_fade(region_progress(frames, mask), region_of)
        np.testing.assert_array_equal(restart(frames, delta, mask, region_of), want)
        np.testing.assert_array_equal(restart(frames, delta, mask, region_of, fade=fade), want)
        out = np.full_like(frames, np.nan)  # a frame store's reserve: written in place
        got = restart(frames, delta, mask, region_of, fade=fade, out=out)
        assert got is out
        np.testing.assert_array_equal(out, want)


def test_restart_many_is_restart_clip_by_clip():
    # a tick's restarts made together: the same bits and the same None (over the cap)
    rng = np.random.default_rng(5)
    region_of = np.array([0, 1, 1, 2, 0])
    mask = (region_of[:, None] == np.arange(3)).astype(np.float32)
    clips = [
        np.cumsum(rng.normal(size=(t, 5, 2)), axis=0).astype(np.float32) for t in (2, 7, 31, 3)
    ]
    delta = rng.normal(size=(4, 5, 2)).astype(np.float32)
    delta[2] *= 40  # outruns the cap
    fades = [restart_fade(region_progress(c, mask), region_of) for c in clips]
    fastest = np.array([top_speed(c) for c in clips])
    for cap in (None, 3.0):
        out = np.full((sum(map(len, clips)), 5, 2), np.nan, np.float32)
        ok = restart_many(clips, delta, fades, fastest, cap, out)
        at = 0
        for c, d, good in zip(clips, delta, ok.tolist(), strict=True):
            want = restart(c, d, mask, region_of, cap)
            assert good == (want is not None)
            if want is not None:
                np.testing.assert_array_equal(out[at : at + len(c)], want)
            at += len(c)
        assert cap is None or not ok.all()


def test_merge_folds_batches_as_batch_after_batch():
    # rows in several batches of a tick (and rows already pending): the one-pass fold
    # keeps the sequential rule (a request of at least the row's rank replaces it, the
    # rows asking afresh numbered in batch order) and hands the same rows their turns
    from types import SimpleNamespace

    from sim.tables import RequestTable
    from sim.tick import Requests, TickQueues
    from systems.synthesis import _RANK, SynthesisSystem

    rng = np.random.default_rng(6)
    for _ in range(40):
        n = 30
        rq = RequestTable(n)
        rq.kind[:] = rng.integers(0, 4, n)
        rq.seq[:] = rng.permutation(n)
        batches = [
            Requests(
                rng.choice(n, int(rng.integers(0, 12)), replace=False),
                int(rng.integers(0, 3)),
                rng.integers(0, 7, 12).astype(np.int16),
                rng.integers(0, 50, 12).astype(np.int32),
            )
            for _ in range(int(rng.integers(1, 5)))
        ]
        for b in batches:  # labels and actions as long as the rows
            b.labels, b.actions = b.labels[: len(b.rows)], b.actions[: len(b.rows)]
        want = RequestTable(n)
        for col in ("kind", "label", "action", "seq"):
            getattr(want, col)[:] = getattr(rq, col)
        seq, asked, turned = 5, np.zeros(n, np.int32), []
        for b in batches:  # the rule, request by request
            for i, row in enumerate(b.rows.tolist()):
                if _RANK[b.kind] >= _RANK[want.kind[row]]:
                    if want.kind[row] == ClipKind.NONE:
                        want.seq[row], seq = seq, seq + 1
                    want.kind[row], want.label[row] = b.kind, b.labels[i]
                    want.action[row], asked[row] = b.actions[i], 7
                    turned.append(row)
        turns: list[np.ndarray] = []
        stub = SimpleNamespace(
            requests=rq,
            queues=TickQueues(requests=list(batches)),
            next_seq=5,
            ticks=7,
            _asked=np.zeros(n, np.int32),
            life=None,
            _requests=lambda rows: (rows[None], rows, rows, rows),
            _request_keys=lambda request: request[0],
            _take_turns=lambda rows, key, turns=turns: turns.append(rows),
        )
        SynthesisSystem.merge(stub)
        for col in ("kind", "label", "action", "seq"):
            np.testing.assert_array_equal(getattr(rq, col), getattr(want, col), err_msg=col)
        np.testing.assert_array_equal(stub._asked, asked)
        assert stub.next_seq == seq
        got = turns[0]
        np.testing.assert_array_equal(np.sort(got), distinct(np.array(turned, np.int64)))
        np.testing.assert_array_equal(got, got[np.argsort(rq.seq[got], kind="stable")])


def test_distinct_is_np_unique():
    rng = np.random.default_rng(4)
    for n, hi in ((0, 5), (1, 5), (2, 1), (50, 10), (3000, 100_000)):
        for dtype in (np.int64, np.int32, np.int16):
            x = rng.integers(0, hi, n).astype(dtype)
            got, want = distinct(x), np.unique(x)
            assert got.dtype == want.dtype and got.tobytes() == want.tobytes()
    x = rng.integers(0, 7, (20, 3))  # flattened, as np.unique does
    assert distinct(x).tobytes() == np.unique(x).tobytes()


def test_row_groups_is_unique_along_rows():
    rng = np.random.default_rng(0)
    for rows in (rng.integers(0, 5, (200, 4)), rng.integers(0, 2**40, (50, 3))):
        expected = np.unique(rows, axis=0, return_inverse=True)[1].reshape(-1)
        np.testing.assert_array_equal(row_groups(rows), expected)
        np.testing.assert_array_equal(row_groups(np.ascontiguousarray(rows.T).T), expected)


def test_first_and_inverse_is_np_unique():
    rng = np.random.default_rng(6)
    for n, hi in ((0, 3), (1, 3), (7, 1), (300, 20), (3000, 2**40)):
        x = rng.integers(0, hi, n)
        _, first, inv = np.unique(x, return_index=True, return_inverse=True)
        got_first, got_inv = first_and_inverse(x)
        np.testing.assert_array_equal(got_first, first)
        np.testing.assert_array_equal(got_inv, inv.reshape(-1))
        assert got_inv.dtype == np.int64


@pytest.mark.parametrize(
    "extra,expected",
    [
        (", returns: backwards", r"returns: expected one of reversed, synthesised"),
        (", max_versions_per_tick: 0", r"max_versions_per_tick: expected an integer >= 1"),
    ],
)
def test_bad_policy_values_name_the_line(tmp_path, extra, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(textwrap.dedent(SCENE.format(seed=1, extra=extra)))
    with pytest.raises(SceneError, match=rf"bad.yaml:4:\d+: .*{expected}"):
        load_scene(path)


def test_run_refuses_a_bad_returns_value_with_exit_2(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(textwrap.dedent(SCENE.format(seed=1, extra=", returns: backwards")))
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "sim", "run", str(path), "--render", "none", "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert r.returncode == 2
    assert "bad.yaml:4:" in r.stderr and "returns" in r.stderr
    assert "Traceback" not in r.stderr and not out.exists()
