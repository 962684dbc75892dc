"""The tick's systems in Bevy's test shape: a minimal world, fake input, one step, assert.

The face side uses the shared fakes of ``tests/fakes.py`` (exact, tiny clips) so each
test sees only the behaviour of the systems under test.
"""

from __future__ import annotations

import collections
import textwrap

import esper
import numpy as np
import pytest
from fakes import fake_parts

from sim.assembly import build_world
from sim.data.labels import LABELS
from sim.scene import load_scene
from sim.tables import FaceState
from sim.world import World

SCENE = """\
seed: 1
tick_rate: 10
duration: 30s
perception: {radius: 2, refractory: 5s, max_hops: 1}
face: {hold: 200ms}
world_stimuli:
  explosion: {fear: 0.95, surprise: 0.9}
mindmaps:
  folk:
    stimuli:
      gift: {happiness: 0.9}
      insult: {anger: 0.8}
      explosion: {happiness: 0.6}  # what the word means to folk; the world's blast differs
    actions:
      smile: {label: happiness, emotion: happiness, weight: 0.4, then: grin}
      grin: {label: happiness, emotion: happiness, weight: 0.7}
      frown: {label: anger, emotion: anger, weight: 0.4}
      cower: {label: fear, emotion: fear, weight: 0.5}
      gasp: {label: surprise, emotion: surprise, weight: 0.5}
    representative: {happiness: smile}
    mood: {alpha: 0.6, beta: 0.5, lambda: 0.5}
    decay: {duration: 2s, curve: linear, hint_interval: 500ms}
  jester:
    stimuli:
      joke: {happiness: 0.9}
    actions:
      cackle: {label: happiness, emotion: happiness, weight: 0.6}
characters:
  - {name: ann, position: [0, 0], mindmap: folk, personality: {happiness: 0.2}}
  - name: ben
    position: [1, 0]
    mindmap: folk
    personality: {happiness: 0.2}
    affection: {ann: {happiness: 1.0}, cat: {anger: 1.0}}
  - {name: cat, position: [10, 0], mindmap: folk, personality: {happiness: 0.2}}
  - {name: jo, position: [1, 1], mindmap: jester, personality: {happiness: 0.3}}
"""


def make_world(tmp_path, text: str = SCENE, **kw) -> World:
    path = tmp_path / "scene.yaml"
    path.write_text(textwrap.dedent(text))
    return build_world(load_scene(path), **fake_parts(), **kw)


@pytest.fixture
def world(tmp_path):
    w = make_world(tmp_path)
    yield w
    w.close()


def col(world: World, emotion: str) -> int:
    return world.emotions.index(emotion)


def test_gift_raises_happiness_and_plays_a_happiness_clip(world):
    ben, h = world.row_of("ben"), col(world, "happiness")
    before = world.moods[ben, h]
    world.send_stimulus(ben, "gift", source=world.row_of("ann"))
    world.step()
    assert world.moods[ben, h] > before + 0.1
    label = world.store.clips[world.tables.face.clip_id[ben]].label
    assert label == "happiness" and world.current_action(ben) in ("smile", "grin")
    assert world.tables.face.state[ben] == FaceState.PLAYING
    assert world.synth.calls[-1] == ("clip", "happiness")
    # the face moves along the clip: the fake's happiness clip runs x from 0 to k
    k = LABELS.index("happiness")
    assert 0 < world.poses[ben, 0, 0] <= k
    rec = world.events[-1]
    assert rec["target"] == "ben" and rec["how"] == "known"
    assert rec["action"] == world.current_action(ben)


def test_clip_ends_holds_then_chains_and_returns_to_neutral(world):
    ann = world.row_of("ann")
    world.send_stimulus(ann, "gift")
    world.step()
    assert world.current_action(ann) == "smile"  # mood ~0.4 picks smile; chain: grin
    for _ in range(3):
        world.step()
    assert world.current_action(ann) == "grin"  # the then: chain played next
    for _ in range(60):
        world.step()
    assert world.tables.face.state[ann] == FaceState.IDLE and world.current_action(ann) is None
    assert [c[0] for c in world.synth.calls].count("neutral") >= 1
    assert world.poses[ann, 0, 0] == pytest.approx(0.0)  # back on the neutral node


def test_affection_friend_and_foe_differ(world):
    ben, h, a = world.row_of("ben"), col(world, "happiness"), col(world, "anger")
    world.send_stimulus(ben, "gift", source=world.row_of("ann"))  # a friend
    world.step()
    from_friend = world.moods[ben].copy()
    world.tables.mood.mood[ben] = world.tables.mood.personality[ben]
    world.send_stimulus(ben, "gift", source=world.row_of("cat"))  # a foe
    world.step()
    from_foe = world.moods[ben].copy()
    assert from_friend[h] > from_foe[h] + 0.1
    assert from_foe[a] > from_friend[a]


def test_unknown_stimulus_is_copied_from_the_source_and_kept(world):
    ann, jo = world.row_of("ann"), world.row_of("jo")
    world.send_stimulus(ann, "joke", source=jo)
    world.step()
    rec = world.events[-1]
    assert rec["how"] == "copied" and rec["copied_from"] == "jo"
    assert rec["mood_after"]["happiness"] > rec["mood_before"]["happiness"]
    world.send_stimulus(ann, "joke", source=jo)
    world.step()
    mine = [e for e in world.events if e["target"] == "ann" and e["stimulus"] == "joke"]
    assert mine[-1]["how"] == "learned"  # the copy persists


def test_nobody_knows_it_is_reported(world):
    world.send_stimulus(world.row_of("ann"), "joke")  # no source, ann does not know it
    world.step()
    rec = world.events[-1]
    assert rec["how"] == "unknown" and rec["action"] is None and "mood_after" not in rec


def test_perception_reaches_neighbours_in_radius_only(world):
    jo = world.row_of("jo")
    world.send_stimulus(jo, "joke")
    world.step()  # jo cackles
    assert world.current_action(jo) == "cackle"
    world.step()  # neighbours perceive it
    got = {e["target"]: e for e in world.events if e["stimulus"] == "cackle"}
    assert set(got) == {"ann", "ben"}  # cat stands 9 m away
    assert all(e["how"] == "copied" and e["copied_from"] == "jo" for e in got.values())
    assert all(e["hop"] == 1 for e in got.values())
    n = len(world.events)
    for _ in range(5):
        world.step()
    # max_hops 1: ann and ben's reactions are not perceived in turn
    assert all(e["hop"] <= 1 for e in world.events[n:] if "hop" in e)


@pytest.mark.parametrize(("refractory", "most"), [("5s", 1), ("0s", 4)])
def test_refractory_and_max_hops_bound_the_echo(tmp_path, refractory, most):
    text = SCENE.replace("refractory: 5s, max_hops: 1", f"refractory: {refractory}, max_hops: 4")
    with make_world(tmp_path, text) as w:
        w.send_stimulus(w.row_of("jo"), "joke")
        w.run(3.0)
        perceived = collections.Counter(e["target"] for e in w.events if e.get("hop"))
        hops = {e["hop"] for e in w.events if e.get("hop")}
    # with a refractory time ann and ben perceive jo once and the echo dies out; without
    # one, neighbours keep answering each other until max_hops stops the wave
    assert max(perceived.values()) == most and max(hops) == most
    assert set(perceived) <= {"ann", "ben", "jo"}  # cat stands 9 m away


def test_explosion_frightens_inside_its_radius_only(world):
    f = col(world, "fear")
    before = world.moods[:, f].copy()
    world.world_stimulus("explosion", (0.5, 0.0), 1.5)
    world.step()
    inside = [world.row_of(n) for n in ("ann", "ben", "jo")]
    assert np.all(world.moods[inside, f] > before[inside] + 0.1)
    assert world.moods[world.row_of("cat"), f] == before[world.row_of("cat")]
    # folk know a meaning of `explosion`; the world's own weights win (how: world)
    assert all(e["how"] == "world" for e in world.events)
    assert {e["target"] for e in world.events} == {"ann", "ben", "jo"}
    folk = [world.row_of("ann"), world.row_of("ben")]
    assert {world.current_action(r) for r in folk} == {"cower"}


def test_moods_decay_back_to_personality(world):
    ann = world.row_of("ann")
    world.send_stimulus(ann, "insult")
    world.step()
    assert not np.allclose(world.moods[ann], world.tables.mood.personality[ann])
    mid = None
    for i in range(25):  # linear over 2 s at 10 ticks/s
        world.step()
        if i == 9:
            mid = world.moods[ann].copy()
    np.testing.assert_array_equal(world.moods[ann], world.tables.mood.personality[ann])
    start, home = world.tables.decay.start[ann], world.tables.mood.personality[ann]
    np.testing.assert_allclose(mid, start + (home - start) * 0.5, atol=1e-5)
    assert not world.tables.decay.active[ann]


def test_a_new_stimulus_restarts_the_decay_from_the_current_mood(world):
    ann = world.row_of("ann")
    world.send_stimulus(ann, "insult")
    for _ in range(10):  # 0.9 s into a 2 s decay
        world.step()
    assert not np.allclose(world.moods[ann], world.tables.mood.personality[ann])
    world.send_stimulus(ann, "gift")
    world.step()
    rec = world.events[-1]
    # the tick a stimulus lands keeps the mood it left; the decay starts from there
    np.testing.assert_allclose(list(rec["mood_after"].values()), world.moods[ann], atol=1e-6)
    np.testing.assert_array_equal(world.tables.decay.start[ann], world.moods[ann])
    for _ in range(19):  # 1.9 s after the restart: the first decay would be over
        world.step()
    assert world.tables.decay.active[ann]
    assert not np.allclose(world.moods[ann], world.tables.mood.personality[ann])
    for _ in range(2):
        world.step()
    np.testing.assert_array_equal(world.moods[ann], world.tables.mood.personality[ann])


def test_decay_plays_representative_hints(world):
    ann = world.row_of("ann")
    world.tables.mood.mood[ann, col(world, "happiness")] = 0.9
    world.send_stimulus(ann, "gift")
    for _ in range(25):
        world.step()
    assert ("hint", "happiness") in world.synth.calls


def test_scripted_events_fire_at_their_time(tmp_path):
    text = SCENE + "events:\n  - {at: 500ms, stimulus: gift, from: ann, to: ben}\n"
    with make_world(tmp_path, text) as w:
        for _ in range(5):
            w.step()
        assert not w.events
        w.step()  # tick 5 = 0.5 s
        assert w.events[0]["tick"] == 5 and w.events[0]["source"] == "ann"


def test_playback_is_one_gather_from_the_shared_store(world):
    rows = [world.row_of("ann"), world.row_of("ben")]
    for r in rows:
        world.send_stimulus(r, "gift")
    world.step()
    p = world.tables.face
    assert p.clip_id[rows[0]] == p.clip_id[rows[1]] or len(world.store.clips) == 2
    cid = p.clip_id[rows]
    frame = p.cursor[rows].astype(int)
    expect = world.store.frames[world.store.offsets[cid] + frame]
    np.testing.assert_array_equal(world.poses[rows], expect)


def test_same_seed_same_tracks_other_seed_differs(tmp_path):
    text = SCENE + textwrap.dedent("""\
        crowds:
          - {name: many, count: 30, mindmap: folk, layout: random, size: [4, 4],
             personality: {happiness: [0.1, 0.6]}}
        events:
          - {at: 200ms, stimulus: gift, from: ann, to: many}
        """)

    def run(seed):
        with make_world(tmp_path, text, seed=seed, record=True) as w:
            w.run(3.0)
            return w.tracks.arrays(w), w.events

    a, ea = run(5)
    b, eb = run(5)
    c, _ = run(6)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert ea == eb
    assert not np.array_equal(a["moods"], c["moods"])


def test_each_world_has_its_own_esper_context(tmp_path):
    a, b = make_world(tmp_path), make_world(tmp_path)
    a.send_stimulus(0, "gift")
    a.step()
    b.step()
    assert len(a.events) == 1 and not b.events
    name = a._ctx
    a.close()
    assert name not in esper.list_worlds()
    b.step()
    name = b._ctx
    del b  # a world nobody holds drops its context too (the viewer's reloads)
    import gc

    gc.collect()
    assert name not in esper.list_worlds()


def test_holding_state_after_the_clip(world):
    ann = world.row_of("ann")
    world.send_stimulus(ann, "insult")
    for _ in range(4):
        world.step()
    assert world.tables.face.state[ann] == FaceState.HOLDING
    np.testing.assert_array_equal(world.poses[ann, :, 0], LABELS.index("anger"))  # at the peak


def test_decay_pool_dense_and_gathered_steps_agree():
    """Most rows decaying takes the whole-column path; it must match the gathered one."""
    from sim.behaviour.decay import DecayPool

    rng = np.random.default_rng(3)
    n, e = 40, 4
    start, target = rng.random((n, e), np.float32), rng.random((n, e), np.float32)
    duration = rng.uniform(0.5, 2.0, n)
    results = []
    for decaying in (np.arange(n) < 35, np.arange(n) < 5):  # dense, then gathered
        pool = DecayPool(n, e, np.float32)
        pool.configure(slice(None), duration=duration, curve="sigmoid")
        pool.configure(slice(0, n, 3), duration=1.0, curve="quadratic", hint_interval=0.3)
        mood = start.copy()
        pool.restart(decaying, mood, lag=0.1)
        hints = [pool.advance(0.1, mood, target).tolist() for _ in range(25)]
        np.testing.assert_array_equal(mood[~decaying], start[~decaying])  # at rest: untouched
        np.testing.assert_array_equal(mood[decaying], target[decaying])  # all came home
        results.append((hints, pool.elapsed[:5].copy()))
        assert not pool.active.any()
    (dense_hints, dense_t), (gathered_hints, gathered_t) = results
    # rows 0-4 decay in both runs: same hint ticks and elapsed times on either path
    assert [[r for r in h if r < 5] for h in dense_hints] == gathered_hints
    np.testing.assert_array_equal(dense_t, gathered_t)
