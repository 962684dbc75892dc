"""Resolving stimuli: known, learned, world, copied from the source, unknown."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim.behaviour.knowledge import resolve_stimulus
from sim.behaviour.mindmap import Action, MindMap
from sim.behaviour.mindmap_yaml import load_mindmap_file
from sim.behaviour.react import react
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


def test_guard_copies_a_neighbours_laugh_reacts_and_keeps_it(guard, villager):
    assert not guard.knows("laugh")
    rng = np.random.default_rng(0)
    mood = np.full(7, 0.2)
    personality = np.full(7, 0.2)
    learned: dict[str, np.ndarray] = {}
    r = react(guard, mood, personality, "laugh", rng, learned=learned, source=villager)
    assert r.how == "copied"
    want = np.zeros(7)
    want[H] = 0.6  # the neighbour's weights
    np.testing.assert_array_equal(learned["laugh"], want)
    # guard: alpha 0.5, beta 0.3, lambda 0.2; happiness 0.7*0.2 + 0.3*(0.5*0.48 + 0.5*0.1)
    assert r.mood[H] == pytest.approx(0.227)
    assert r.mood[EMOTIONS.index("anger")] == pytest.approx(0.155)
    assert [a.name for a in r.actions] == ["chuckle"]  # it reacts with its own face
    # the copy persists: next time it needs no source
    again = react(guard, r.mood, personality, "laugh", rng, learned=learned)
    assert again.how == "learned"
    assert again.mood[H] > r.mood[H]
    # kept per character: the shared MindMap is unchanged, another guard still lacks it
    assert not guard.knows("laugh")
    assert react(guard, mood, personality, "laugh", rng, learned={}) is None


def test_affection_towards_the_source_enters_eq2(guard, villager):
    learned: dict[str, np.ndarray] = {}
    affect = np.zeros(7)
    affect[H] = 1.0
    rng = np.random.default_rng(0)
    r = react(
        guard,
        np.zeros(7),
        np.zeros(7),
        "laugh",
        rng,
        learned=learned,
        source=villager,
        affect=affect,
    )
    # (1 - 0.2) * 0.6 + 0.2 * 1.0 = 0.68
    assert r.stimulus[H] == pytest.approx(0.68)


def test_weights_from_a_mapping(guard):
    w = guard.weights({"fear": 1.0, "anger": 0.5})
    assert w[EMOTIONS.index("fear")] == 1.0 and w[EMOTIONS.index("anger")] == 0.5
    assert w.sum() == 1.5
    with pytest.raises(ValueError, match="unknown emotion 'joy'"):
        guard.weights({"joy": 1.0})


def test_a_stimulus_without_a_source_counts_whole(guard):
    """No source, no affection term: eq. 2 uses lambda = 0, not a (1 - lambda) discount."""
    rng = np.random.default_rng(0)
    r = react(guard, np.zeros(7), np.zeros(7), "insult", rng, learned={})
    np.testing.assert_allclose(r.stimulus, guard.stimuli["insult"])
    world = np.zeros(7)
    world[EMOTIONS.index("fear")] = 1.0
    r = react(guard, np.zeros(7), np.zeros(7), "blast", rng, learned={}, world_weights=world)
    assert r.how == "world"
    np.testing.assert_allclose(r.stimulus, world)
