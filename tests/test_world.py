"""The World on the real pieces: builtin graphs, Synthesizer, IdleMotion, mind maps."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from fakes import graph_cache

from sim.assembly import build_world
from sim.scene import load_scene
from sim.tables import FaceState

SCENE = """\
seed: 2
tick_rate: 30
duration: 20s
perception: {radius: 2}
world_stimuli:
  explosion: {fear: 0.95, surprise: 0.4}
mindmaps:
  folk:
    stimuli:
      gift: {happiness: 0.9}
    actions:
      smile: {label: happiness, emotion: happiness, weight: 0.4}
      beam: {label: happiness, emotion: happiness, weight: 0.7}
      cower: {label: fear, emotion: fear, weight: 0.4}
      gasp: {label: surprise, emotion: surprise, weight: 0.4}
    mood: {alpha: 0.8, beta: 0.7, lambda: 0.2}
    decay: {duration: 3s, curve: sigmoid}
characters:
  - {name: ann, position: [0, 0], mindmap: folk, personality: {happiness: 0.3}}
  - {name: ben, position: [5, 0], mindmap: folk, personality: {happiness: 0.3}}
crowds:
  - {name: ring, count: 12, mindmap: folk, layout: ring, center: [20, 0], radius: 3,
     personality: {happiness: [0.1, 0.3]}}
"""


@pytest.fixture(scope="module")
def graphs(tmp_path_factory):
    from sim.motion.cache import graphs_for

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CROWDFACE_CACHE", str(graph_cache(tmp_path_factory)))
        yield graphs_for("builtin", compression=0.9)


@pytest.fixture
def world(tmp_path, graphs):
    path = tmp_path / "scene.yaml"
    path.write_text(textwrap.dedent(SCENE))
    with build_world(load_scene(path), graphs=graphs) as w:
        yield w


def _until_served(world, rows, seconds: float = 2.0) -> None:
    """Step until every face of ``rows`` plays a clip (served when its latency is due)."""
    for _ in range(world.ticks_for(seconds)):
        if (world.tables.face.state[rows] == FaceState.PLAYING).all():
            return
        world.step()


def test_gift_makes_the_receiver_smile(world):
    ann = world.row_of("ann")
    h = world.emotions.index("happiness")
    neutral = world.poses[ann].copy()
    before = world.moods[ann, h]
    world.send_stimulus(ann, "gift", source=world.row_of("ben"))
    world.step()
    assert world.moods[ann, h] > before
    _until_served(world, [ann])  # a clip is made when the face's latency is nearly over
    assert world.tables.face.state[ann] == FaceState.PLAYING
    clip = world.store.clips[world.tables.face.clip_id[ann]]
    assert clip.label == "happiness" and world.current_action(ann) in ("smile", "beam")
    for _ in range(clip.length // 2 + 2):
        world.step()
    mouth = slice(48, 68)
    assert np.abs(world.poses[ann, mouth] - neutral[mouth]).max() > 1.0  # the mouth moved


def test_explosion_frightens_inside_only(world):
    f = world.emotions.index("fear")
    before = world.moods[:, f].copy()
    world.world_stimulus("explosion", (20.0, 0.0), 4.0)
    world.step()
    ring = [i for i, n in enumerate(world.names) if n.startswith("ring")]
    outside = [world.row_of("ann"), world.row_of("ben")]
    assert np.all(world.moods[ring, f] > before[ring] + 0.3)
    np.testing.assert_array_equal(world.moods[outside, f], before[outside])
    _until_served(world, ring)
    assert {world.store.clips[world.tables.face.clip_id[i]].label for i in ring} == {"fear"}


def test_faces_move_without_jumps(world, graphs):
    """Clip -> hold -> return -> idle keeps every landmark's per-tick step small.

    The eyelids are left out: a blink closes them in about 100 ms, by design.
    """
    lids = np.setdiff1d(np.arange(68), [37, 38, 40, 41, 43, 44, 46, 47])
    for i in range(len(world.names)):
        world.send_stimulus(i, "gift")
    prev, worst = world.poses.copy(), 0.0
    for k in range(240):
        if k == 60:
            world.world_stimulus("explosion", (20.0, 0.0), 4.0)
        world.step()
        worst = max(worst, float(np.abs(world.poses[:, lids] - prev[:, lids]).max()))
        prev = world.poses.copy()
    assert worst < 6.0, worst  # px per tick at 30 ticks/s, faces ~200 px wide


def test_without_idle_or_variation_faces_still_react(tmp_path, graphs):
    path = tmp_path / "scene.yaml"
    text = SCENE + "idle: {enabled: false}\nface: {variation: false, hold: 100ms}\n"
    path.write_text(textwrap.dedent(text))
    with build_world(load_scene(path), graphs=graphs) as w:
        assert w.idle is None and "idle" not in w.systems
        ann = w.row_of("ann")
        w.send_stimulus(ann, "gift")
        start = w.poses[ann].copy()
        for _ in range(10):
            w.step()
        assert np.abs(w.poses[ann] - start).max() > 1.0
        for _ in range(150):
            w.step()
        assert w.current_action(ann) is None and w.tables.face.state[ann] == FaceState.IDLE
        assert np.isfinite(w.poses).all()
