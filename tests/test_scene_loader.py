"""Scene YAML -> Scene: the schema, and every bad input as one file:line:col error."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from sim.errors import SceneError
from sim.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]

BASE = """\
seed: 3
tick_rate: 10
duration: 5s
mindmaps:
  folk:
    stimuli:
      gift: {happiness: 0.8}
      insult: {anger: 0.7}
    actions:
      smile: {label: happiness, emotion: happiness, weight: 0.4}
      frown: {label: anger, emotion: anger, weight: 0.4}
characters:
  - name: ann
    position: [0, 0]
    mindmap: folk
    personality: {happiness: 0.3}
  - name: ben
    position: [1, 0]
    mindmap: folk
    personality: {anger: 0.2}
    affection: {ann: {happiness: 0.5}}
crowds:
  - name: folks
    count: 4
    mindmap: folk
    layout: ring
    radius: 3
    personality: {happiness: [0.1, 0.2]}
events:
  - {at: 1s, stimulus: gift, from: ann, to: ben}
"""


def write(tmp_path: Path, text: str, name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_plaza_loads_with_its_includes():
    scene = load_scene(ROOT / "scenes" / "plaza.yaml")
    assert scene.name == "plaza" and scene.tick_rate == 30 and scene.duration == 20
    assert {"villager", "merchant", "guard", "child", "gossip"} <= set(scene.mindmaps)
    assert scene.n_characters == 5 + 200
    assert [e.at for e in scene.events] == sorted(e.at for e in scene.events)
    world = [e for e in scene.events if e.world]
    assert world and world[0].weights[scene.emotions.index("fear")] > 0.9


def test_base_scene_typed(tmp_path):
    scene = load_scene(write(tmp_path, BASE))
    ann, ben = scene.characters
    h = scene.emotions.index("happiness")
    assert ann.personality[h] == pytest.approx(0.3)
    np.testing.assert_array_equal(ann.mood, ann.personality)  # mood defaults to personality
    assert ben.affection["ann"][h] == pytest.approx(0.5)
    crowd = scene.crowds[0]
    assert crowd.layout == "ring" and crowd.count == 4
    assert crowd.personality_lo[h] == pytest.approx(0.1) and crowd.personality_hi[
        h
    ] == pytest.approx(0.2)
    assert scene.events[0].source == "ann" and scene.events[0].target.names == ("ben",)


BAD = [
    # (replace this, with that, expected message, expected line)
    (
        "stimulus: gift, from",
        "stimulus: gfit, from",
        r"stimulus 'gfit' is not in ann's mind map \(known: frown, gift",
        30,
    ),
    (
        "    mindmap: folk\n    personality: {anger",
        "    mindmap: flok\n    personality: {anger",
        r"unknown mind map 'flok' \(known: folk\)",
        19,
    ),
    ("at: 1s", "at: -1s", r"event time '-1s' is in the past", 30),
    ("at: 1s", "at: 9s", r"after the scene ends \(duration 5s\)", 30),
    ("at: 1s", "at: soon", r"expected a time like 2s", 30),
    ("radius: 3", "radius: -3", r"radius: expected a number >= 0, got -3", 27),
    ("count: 4", "count: 0", r"count: expected an integer >= 1, got 0", 24),
    ("count: 4", "count: -1", r"count: expected an integer >= 1, got -1", 24),
    ("{happiness: 0.3}", "{happiness: -0.3}", r"personality.happiness: expected a number >= 0", 16),
    ("{happiness: 0.3}", "{hapiness: 0.3}", r"unknown emotion 'hapiness'", 16),
    ("    layout: ring", "    layuot: ring", r"unknown key 'layuot'", 26),
    ("to: ben}", "to: bem}", r"to: no character or crowd named 'bem'", 30),
    ("seed: 3", "seed: 3\nseed: 4", r"duplicate key 'seed' \(first at line 1\)", 2),
]


@pytest.mark.parametrize(("old", "new", "message", "line"), BAD)
def test_bad_scene_is_one_positioned_error(tmp_path, old, new, message, line):
    assert old in BASE
    path = write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(SceneError, match=message) as info:
        load_scene(path)
    loc = info.value.where
    assert str(loc).startswith(f"{path}:{line}:"), str(info.value)


def test_missing_include_names_the_scene_line(tmp_path):
    text = BASE.replace("  folk:\n", "  other: {include: mindmaps/nope.yaml}\n  folk:\n", 1)
    path = write(tmp_path, text)
    with pytest.raises(SceneError, match=r"include: file not found: .*nope\.yaml") as info:
        load_scene(path)
    assert str(info.value).startswith(f"{path}:5:20: "), str(info.value)


def test_include_is_relative_to_the_scene(tmp_path):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "folk.yaml").write_text(
        "stimuli: {gift: {happiness: 0.8}}\n"
        "actions: {smile: {label: happiness, emotion: happiness, weight: 0.4}}\n"
    )
    text = BASE.replace(
        BASE[BASE.index("  folk:\n") : BASE.index("characters:")],
        "  folk: {include: maps/folk.yaml}\n",
    ).replace("events:\n  - {at: 1s, stimulus: gift, from: ann, to: ben}\n", "")
    scene = load_scene(write(tmp_path / "maps" / "..", text))
    assert "gift" in scene.mindmaps["folk"].stimuli


def test_world_events_need_known_weights(tmp_path):
    text = BASE + "  - {at: 2s, world: quake, center: [0, 0], radius: 2}\n"
    with pytest.raises(SceneError, match=r"unknown world stimulus 'quake'"):
        load_scene(write(tmp_path, text))
    ok = BASE + "  - {at: 2s, world: quake, center: [0, 0], radius: 2, weights: {fear: 0.9}}\n"
    scene = load_scene(write(tmp_path, ok))
    assert scene.events[-1].world and scene.events[-1].weights.max() == pytest.approx(0.9)


def test_sourceless_stimulus_must_be_known_by_its_targets(tmp_path):
    text = BASE + "  - {at: 2s, stimulus: rumour, to: folks}\n"
    with pytest.raises(SceneError, match=r"'rumour' is not in mind map 'folk' \(known: "):
        load_scene(write(tmp_path, text))


def test_duplicate_names_and_unknown_affection(tmp_path):
    with pytest.raises(SceneError, match=r"name 'ann' is used twice"):
        load_scene(write(tmp_path, BASE.replace("name: ben", "name: ann")))
    with pytest.raises(SceneError, match=r"affection towards 'zed'"):
        load_scene(write(tmp_path, BASE.replace("affection: {ann:", "affection: {zed:")))
