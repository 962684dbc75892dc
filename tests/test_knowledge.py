"""Resolving stimuli: known, learned, world, copied from the source, unknown."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim.behaviour.knowledge import resolve_stimulus
from sim.behaviour.mindmap import Action, MindMap
from sim.behaviour.mindmap_yaml import load_mindmap_file
from sim.data.labels import EMOTIONS

MINDMAPS = Path(__file__).resolve().parents[1] / "scenes" / "mindmaps"
H = EMOTIONS.index("happiness")


@pytest.fixture(scope="module")
def guard() -> MindMap:
    return load_mindmap_file(MINDMAPS / "guard.yaml")


@pytest.fixture(scope="module")
def villager() -> MindMap:
    return load_mindmap_file(MINDMAPS / "villager.yaml")


def test_lookup_order(guard, villager):
    w, how = resolve_stimulus("insult", guard, {}, villager, None, None)
    assert how == "known" and w is guard.stimuli["insult"]
    own_action, how = resolve_stimulus("bark", guard, {}, None, None, None)
    assert how == "known" and own_action[EMOTIONS.index("anger")] == 0.7
    mine = np.full(7, 0.1)
    w, how = resolve_stimulus("laugh", guard, {"laugh": mine}, villager, None, None)
    assert how == "learned"
    np.testing.assert_array_equal(w, mine)
    world = np.zeros(7)
    world[EMOTIONS.index("fear")] = 1.0
    w, how = resolve_stimulus("meteor", guard, {}, None, None, world)
    assert how == "world"
    np.testing.assert_array_equal(w, world)
    # a world event is felt alike by everyone: its weights win over a known meaning
    w, how = resolve_stimulus("insult", guard, {}, None, None, world)
    assert how == "world"
    np.testing.assert_array_equal(w, world)


def test_copy_from_the_source_stimuli_learned_and_actions(guard, villager):
    w, how = resolve_stimulus("joke", guard, {}, villager, None, None)  # villager stimulus
    assert how == "copied"
    np.testing.assert_array_equal(w, villager.stimuli["joke"])
    assert w is not villager.stimuli["joke"]  # a copy, safe to keep
    w, how = resolve_stimulus("riddle", guard, {}, villager, {"riddle": np.full(7, 0.2)}, None)
    assert how == "copied"
    np.testing.assert_array_equal(w, np.full(7, 0.2))
    w, how = resolve_stimulus("laugh", guard, {}, villager, None, None)  # villager action
    want = np.zeros(7)
    want[H] = 0.6  # one-hot on its emotion times its weight
    assert how == "copied"
    np.testing.assert_array_equal(w, want)


def test_unknown_to_everyone_is_reported(guard, villager):
    assert resolve_stimulus("zzz", guard, {}, villager, {}, None) == (None, None)
    assert resolve_stimulus("zzz", guard, {}, None, None, None) == (None, None)


def test_copy_maps_emotions_by_name():
    src = MindMap(
        "src",
        ("surprise", "happiness"),
        actions={"laugh": Action("laugh", "happiness", "happiness", 0.6)},
    )
    dst = MindMap("dst", ("happiness", "fear", "surprise"))
    w, how = resolve_stimulus("laugh", dst, {}, src, None, None)
    assert how == "copied"
    np.testing.assert_array_equal(w, [0.6, 0.0, 0.0])


def test_bad_world_weights(guard):
    with pytest.raises(ValueError, match=r"world stimulus 'x': expected shape \(7,\)"):
        resolve_stimulus("x", guard, {}, None, None, np.zeros(3))
    with pytest.raises(ValueError, match=r"weights must be in \[0, 1\]"):
        resolve_stimulus("x", guard, {}, None, None, np.full(7, 2.0))


# -- the same through a world: StimulusSystem resolves, copies and reacts -------------

TOWN = """\
seed: 0
tick_rate: 10
perception: {enabled: false}
mindmaps:
  guard: {include: mindmaps/guard.yaml}
  villager: {include: mindmaps/villager.yaml}
characters:
  - {name: gus, position: [0, 0], mindmap: guard, personality: %(p)s, mood: %(p)s}
  - {name: gil, position: [9, 0], mindmap: guard, personality: %(p)s, mood: %(p)s}
  - {name: vic, position: [0, 9], mindmap: villager, personality: {happiness: 0}}
  - {name: fan, position: [9, 9], mindmap: guard, personality: {happiness: 0},
     affection: {vic: {happiness: 1.0}}}
  - {name: foe, position: [5, 5], mindmap: guard, personality: {happiness: 0}}
"""


def town(tmp_path, level: float = 0.2):
    import shutil

    from fakes import fake_parts

    from sim.assembly import build_world
    from sim.scene import load_scene

    shutil.copytree(MINDMAPS, tmp_path / "mindmaps")
    p = "{" + ", ".join(f"{e}: {level}" for e in EMOTIONS) + "}"
    (tmp_path / "town.yaml").write_text(TOWN % {"p": p})
    return build_world(load_scene(tmp_path / "town.yaml"), **fake_parts())


def _receive(world, target: str, name: str, source: str | None = None) -> dict:
    src = None if source is None else world.row_of(source)
    world.send_stimulus(world.row_of(target), name, source=src)
    world.step()
    return world.events[-1]


def test_guard_copies_a_neighbours_laugh_reacts_and_keeps_it(tmp_path, guard):
    import esper

    from components import Character, Knowledge

    with town(tmp_path) as w:
        rec = _receive(w, "gus", "laugh", source="vic")
        assert rec["how"] == "copied" and rec["copied_from"] == "vic"
        esper.switch_world(w._ctx)
        learned = {c.name: k.learned for _, (c, k) in esper.get_components(Character, Knowledge)}
        want = np.zeros(7, np.float32)
        want[H] = 0.6  # the neighbour's weights
        np.testing.assert_array_equal(learned["gus"]["laugh"], want)
        # guard: alpha 0.5, beta 0.3, lambda 0.2; happiness 0.7*0.2 + 0.3*(0.5*0.48 + 0.5*0.1)
        gus = w.row_of("gus")
        assert w.moods[gus, H] == pytest.approx(0.227)
        assert w.moods[gus, EMOTIONS.index("anger")] == pytest.approx(0.155)
        assert w.current_action(gus) == "chuckle"  # it reacts with its own face
        # the copy persists: next time it needs no source
        before = float(w.moods[gus, H])
        assert _receive(w, "gus", "laugh")["how"] == "learned"
        assert w.moods[gus, H] > before
        # kept per character: the shared MindMap is unchanged, another guard still lacks it
        assert not guard.knows("laugh") and "laugh" not in learned["gil"]
        assert _receive(w, "gil", "laugh")["how"] == "unknown"


def test_affection_towards_the_source_enters_eq2(tmp_path):
    with town(tmp_path) as w:
        fan = _receive(w, "fan", "laugh", source="vic")["mood_after"]["happiness"]
        foe = _receive(w, "foe", "laugh", source="vic")["mood_after"]["happiness"]
    # from rest (mood, personality 0): mood = beta * alpha * Stimulus = 0.15 * Stimulus,
    # Stimulus = (1 - 0.2) * 0.6 + 0.2 * 1.0 = 0.68 with affection, 0.48 without
    assert fan == pytest.approx(0.15 * 0.68, abs=1e-6)
    assert foe == pytest.approx(0.15 * 0.48, abs=1e-6)


def test_weights_from_a_mapping(guard):
    w = guard.weights({"fear": 1.0, "anger": 0.5})
    assert w[EMOTIONS.index("fear")] == 1.0 and w[EMOTIONS.index("anger")] == 0.5
    assert w.sum() == 1.5
    with pytest.raises(ValueError, match="unknown emotion 'joy'"):
        guard.weights({"joy": 1.0})


def test_a_stimulus_without_a_source_counts_whole(tmp_path, guard):
    """No source, no affection term: eq. 2 uses lambda = 0, not a (1 - lambda) discount."""
    with town(tmp_path) as w:
        foe = w.row_of("foe")
        _receive(w, "foe", "insult")
        np.testing.assert_allclose(w.moods[foe], 0.15 * guard.stimuli["insult"], atol=1e-6)
        w.tables.mood.mood[foe] = 0.0
        w.world_stimulus("blast", w.positions[foe], 0.1, weights={"fear": 1.0})
        w.step()
        assert w.events[-1]["how"] == "world"
        want = np.zeros(7)
        want[EMOTIONS.index("fear")] = 0.15
        np.testing.assert_allclose(w.moods[foe], want, atol=1e-6)
