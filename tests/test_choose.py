"""Action choice: dominant emotion, closest weight, fuzziness with the seeded rng,
chains firing in order."""

from __future__ import annotations

import numpy as np
import pytest

from sim.behaviour.choose import choose_action, dominant_emotion
from sim.behaviour.mindmap import Action, MindMap
from sim.behaviour.mindmap_yaml import parse_mindmap
from sim.errors import MindMapError
from sim.yamlio import loads_yaml

EMO = ("happiness", "sadness", "surprise")

MAP = """
emotions: [happiness, sadness, surprise]
stimuli:
  gift: {happiness: 0.6, surprise: 1.0}
actions:
  smile: {emotion: happiness, weight: 0.3}
  grin: {emotion: happiness, weight: 0.34}
  laugh: {emotion: happiness, weight: 0.8}
  gasp: {emotion: surprise, weight: 0.5, then: smile}
representative:
  happiness: smile
mood: {alpha: 1.0, beta: 1.0, lambda: 0.0}
fuzziness: 0.05
"""


def mindmap(text: str = MAP) -> MindMap:
    return parse_mindmap(loads_yaml(text, "test.yaml"), "t", emotions=EMO)


def test_dominant_is_argmax_first_on_ties():
    mm = mindmap()
    assert dominant_emotion(mm, [0.1, 0.7, 0.2]) == "sadness"
    assert dominant_emotion(mm, [0.5, 0.2, 0.5]) == "happiness"


def test_closest_weight_wins():
    mm = mindmap()
    rng = np.random.default_rng(0)
    assert choose_action(mm, [0.75, 0.0, 0.0], rng).name == "laugh"
    assert choose_action(mm, [0.2, 0.0, 0.0], rng, fuzziness=0.0).name == "smile"
    assert choose_action(mm, [0.36, 0.0, 0.0], rng, fuzziness=0.0).name == "grin"
    assert choose_action(mm, [0.0, 0.0, 0.9], rng).name == "gasp"


def test_no_action_for_the_dominant_emotion():
    assert choose_action(mindmap(), [0.0, 0.9, 0.1], np.random.default_rng(0)) is None


def test_fuzziness_draws_among_candidates_with_the_seeded_rng():
    mm = mindmap()
    mood = [0.32, 0.0, 0.0]  # smile at 0.02, grin at 0.02: both candidates, laugh not
    picks = [choose_action(mm, mood, np.random.default_rng(seed)).name for seed in range(40)]
    assert set(picks) == {"smile", "grin"}
    again = [choose_action(mm, mood, np.random.default_rng(seed)).name for seed in range(40)]
    assert picks == again  # same seed, same choice
    # with no fuzziness only the exact best remains: 0.31 is closer to smile
    rng = np.random.default_rng(0)
    assert {choose_action(mm, [0.31, 0, 0], rng, fuzziness=0.0).name for _ in range(20)} == {
        "smile"
    }


def test_one_candidate_leaves_the_rng_untouched():
    rng = np.random.default_rng(5)
    state = rng.bit_generator.state
    choose_action(mindmap(), [0.8, 0.0, 0.0], rng)
    assert rng.bit_generator.state == state


def test_chain_gift_surprise_then_happiness_fires_in_order(tmp_path):
    from fakes import fake_parts

    from sim.assembly import build_world
    from sim.scene import load_scene

    body = "\n".join("    " + line for line in MAP.strip().splitlines()[1:])
    (tmp_path / "s.yaml").write_text(
        "seed: 0\ntick_rate: 10\nemotions: [happiness, sadness, surprise]\n"
        f"mindmaps:\n  t:\n{body}\ncharacters:\n"
        "  - {name: ann, position: [0, 0], mindmap: t, personality: "
        "{happiness: 0.2, sadness: 0.2, surprise: 0.2}, mood: "
        "{happiness: 0.1, sadness: 0.1, surprise: 0.1}}\n"
    )
    with build_world(load_scene(tmp_path / "s.yaml"), **fake_parts()) as w:
        w.send_stimulus(0, "gift")
        w.step()
        # alpha = beta = 1, lambda = 0: the mood becomes the stimulus; surprise dominates
        np.testing.assert_allclose(w.moods[0], [0.6, 0.0, 1.0])
        assert w.events[-1]["how"] == "known"
        shown = [w.current_action(0)]
        for _ in range(30):
            w.step()
            if w.current_action(0) != shown[-1]:
                shown.append(w.current_action(0))
    assert shown[:2] == ["gasp", "smile"]  # the then: chain, in firing order


def test_programmatic_chain_cycle_is_named():
    actions = {
        "gasp": Action("gasp", "surprise", "surprise", 0.5, then="smile"),
        "smile": Action("smile", "happiness", "happiness", 0.3, then="gasp"),
    }
    with pytest.raises(MindMapError, match="chain cycle gasp -> smile -> gasp"):
        MindMap("t", EMO, actions=actions)


def test_shared_map_stimuli_are_read_only():
    mm = mindmap()
    with pytest.raises(ValueError, match="read-only"):
        mm.stimuli["gift"][0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        mm.as_stimulus("gasp")[0] = 1.0
