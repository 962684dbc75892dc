"""Mind map YAML: schema, includes, overrides, and every error with file:line:column."""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sim.behaviour.mindmap_yaml import load_mindmap_file, parse_mindmap
from sim.data.labels import EMOTIONS
from sim.errors import MindMapError, SceneError
from sim.yamlio import load_yaml, loads_yaml

MINDMAPS = Path(__file__).resolve().parents[1] / "scenes" / "mindmaps"

GOOD = """\
name: tester
description: for tests
emotions: [happiness, surprise]
stimuli:
  gift: {happiness: 0.6, surprise: 0.8}
actions:
  gasp: {label: surprise, emotion: surprise, weight: 0.7, then: smile}
  smile: {emotion: happiness, weight: 0.4}
representative:
  happiness: smile
mood: {alpha: 0.4, beta: 0.6, lambda: 0.2, form: paper}
decay: {duration: 1500ms, curve: quadratic, hint_interval: 5 ticks}
fuzziness: 0.1
"""


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


@pytest.mark.parametrize("path", sorted(MINDMAPS.glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_mindmaps_load(path):
    mm = load_mindmap_file(path)
    assert mm.name == path.stem
    assert mm.emotions == EMOTIONS
    assert mm.stimuli and mm.actions and mm.representative
    for stimulus in ("gift", "insult", "threat"):
        assert stimulus in mm.stimuli


def test_schema_to_typed_map(tmp_path):
    mm = load_mindmap_file(write(tmp_path / "t.yaml", GOOD), emotions=None, tick_rate=10)
    assert mm.name == "tester" and mm.description == "for tests"
    assert mm.emotions == ("happiness", "surprise")
    np.testing.assert_array_equal(mm.stimuli["gift"], [0.6, 0.8])
    assert mm.actions["gasp"].then == "smile"
    assert mm.actions["smile"].label == "happiness"  # defaults to the emotion
    assert mm.representative == {"happiness": "smile"}
    p = mm.params
    assert (p.alpha, p.beta, p.lam, p.form) == (0.4, 0.6, 0.2, "paper")
    assert (p.decay_duration, p.decay_curve, p.hint_interval, p.fuzziness) == (
        1.5,
        "quadratic",
        0.5,
        0.1,
    )


def test_defaults_and_scene_emotions(tmp_path):
    mm = load_mindmap_file(
        write(tmp_path / "plain.yaml", "stimuli: {gift: {happiness: 1}}\n"), tick_rate=None
    )
    assert mm.name == "plain" and mm.emotions == EMOTIONS and mm.actions == {}
    assert mm.params.form == "blend" and mm.params.hint_interval is None
    # the map's own emotion list must be among the scene's; vectors are over the scene's
    mm = load_mindmap_file(write(tmp_path / "t.yaml", GOOD), tick_rate=10)
    assert mm.emotions == EMOTIONS
    assert mm.stimuli["gift"][EMOTIONS.index("surprise")] == 0.8


def test_inline_and_included_relative_to_the_including_file(tmp_path):
    write(tmp_path / "scenes" / "mindmaps" / "base.yaml", GOOD)
    scene = write(
        tmp_path / "scenes" / "plaza.yaml",
        """\
        mindmaps:
          tester: {include: mindmaps/base.yaml}
          cheery:
            include: mindmaps/base.yaml
            stimuli:
              joke: {happiness: 0.9}
            mood: {beta: 0.9}
          inline:
            emotions: [happiness]
            stimuli: {wave: {happiness: 0.3}}
        """,
    )
    root = load_yaml(scene)["mindmaps"]
    emotions = ("happiness", "surprise")
    maps = {
        k: parse_mindmap(root[k], k, emotions=emotions, base_dir=scene.parent, tick_rate=10)
        for k in root
    }
    assert set(maps["tester"].stimuli) == {"gift"}
    # overrides: entries added or replaced one by one, the rest kept
    assert set(maps["cheery"].stimuli) == {"gift", "joke"}
    assert maps["cheery"].params.beta == 0.9 and maps["cheery"].params.alpha == 0.4
    assert maps["cheery"].name == "cheery"
    assert set(maps["inline"].stimuli) == {"wave"}
    # base_dir defaults to the directory of the node's own file
    assert parse_mindmap(root["tester"], "tester", tick_rate=10).name == "tester"


def test_nested_include_is_relative_to_each_file(tmp_path):
    write(tmp_path / "a" / "b" / "core.yaml", GOOD)
    write(tmp_path / "a" / "mid.yaml", "include: b/core.yaml\nfuzziness: 0.2\n")
    mm = load_mindmap_file(write(tmp_path / "top.yaml", "include: a/mid.yaml\n"), tick_rate=10)
    assert mm.params.fuzziness == 0.2 and "gift" in mm.stimuli


def err(tmp_path: Path, text: str, **kw) -> str:
    path = write(tmp_path / "bad.yaml", text)
    with pytest.raises(MindMapError) as info:
        load_mindmap_file(path, **kw)
    assert isinstance(info.value, SceneError) and isinstance(info.value, ValueError)
    msg = str(info.value)
    assert msg.startswith(str(path) + ":"), msg
    return msg[len(str(path)) :]


BAD = [
    (
        "unknown emotion",
        "stimuli:\n  gift: {happines: 0.5}\n",
        r"^:2:10: stimulus 'gift': unknown emotion 'happines' .*did you mean 'happiness'",
    ),
    (
        "weight above 1",
        "stimuli:\n  gift: {happiness: 1.5}\n",
        r"^:2:21: stimulus 'gift', happiness: weight must be a number in \[0, 1\]: .*1.5",
    ),
    (
        "negative action weight",
        "actions:\n  smile: {emotion: happiness, weight: -0.1}\n",
        r"^:2:39: action 'smile': weight must be a number in \[0, 1\]",
    ),
    (
        "action emotion unknown",
        "actions:\n  gasp: {emotion: suprise, weight: 0.5}\n",
        r"^:2:19: action 'gasp': unknown emotion 'suprise'",
    ),
    (
        "chain cycle",
        "actions:\n"
        "  gasp: {emotion: surprise, weight: 0.5, then: smile}\n"
        "  smile: {emotion: happiness, weight: 0.3, then: gasp}\n",
        r"^:2:48: chain cycle gasp -> smile -> gasp$",
    ),
    (
        "then unknown",
        "actions:\n  gasp: {emotion: surprise, weight: 0.5, then: smiel}\n",
        r"^:2:48: action 'gasp': then: unknown action 'smiel'",
    ),
    (
        "representative from another emotion",
        "actions:\n  smile: {emotion: happiness, weight: 0.3}\n"
        "representative:\n  surprise: smile\n",
        r"^:4:13: representative for 'surprise': action 'smile' hangs from 'happiness'",
    ),
    (
        "representative unknown action",
        "representative:\n  surprise: smile\n",
        r"^:2:13: representative for 'surprise': unknown action 'smile'",
    ),
    (
        "label the database lacks",
        "actions:\n  smirk: {label: smirk, emotion: contempt, weight: 0.3}\n",
        r"^:2:18: action 'smirk': expression label 'smirk' is not in the database",
    ),
    (
        "duplicate key",
        "stimuli:\n  gift: {happiness: 0.5}\n  gift: {surprise: 0.5}\n",
        r"^:3:3: duplicate key 'gift' \(first at line 2\)",
    ),
    (
        "unknown top-level key",
        "stimuli: {}\nactons: {}\n",
        r"^:2:1: mind map: unknown key 'actons' \(known: .*actions",
    ),
    (
        "unknown action key",
        "actions:\n  smile: {emotion: happiness, weight: 0.3, wieght: 0.2}\n",
        r"^:2:44: action 'smile': unknown key 'wieght'",
    ),
    (
        "unknown mood key",
        "mood: {alpha: 0.5, gamma: 0.2}\n",
        r"^:1:20: mood: unknown key 'gamma'",
    ),
    ("bad form", "mood: {form: minus}\n", r"^:1:14: form: expected one of blend, paper"),
    ("bad curve", "decay: {curve: cubic}\n", r"^:1:16: curve: expected one of linear"),
    ("bad time", "decay: {duration: soon}\n", r"^:1:19: duration: expected a time"),
    ("alpha range", "mood: {alpha: 2}\n", r"^:1:15: alpha: expected a number <= 1, got 2"),
    ("missing weight", "actions:\n  smile: {emotion: happiness}\n", r"^:2:10: .*'weight'"),
    ("not a mapping", "- a\n- b\n", r"^:1:1: mind map file: expected a mapping"),
    ("bad yaml", "stimuli: {gift: [}\n", r"^:1:\d+: invalid YAML"),
    ("empty name", 'name: " "\n', r"^:1:7: name: expected a non-empty name"),
    # one broken value for every other key of the schema
    ("name not a string", "name: 3\n", r"^:1:7: name: expected a string, got 3"),
    ("description", "description: [a]\n", r"^:1:14: description: expected a string"),
    ("emotions not a list", "emotions: joy\n", r"^:1:11: emotions: expected a list"),
    ("emotion not a name", "emotions: [fear, 3]\n", r"^:1:18: emotion names must be strings"),
    ("no emotions", "emotions: []\n", r"^:1:11: emotions: expected at least one emotion"),
    ("stimuli", "stimuli: [gift]\n", r"^:1:10: stimuli: expected a mapping, got a list"),
    ("stimulus", "stimuli:\n  gift: 0.5\n", r"^:2:9: stimulus 'gift': expected a mapping"),
    ("actions", "actions: smile\n", r"^:1:10: actions: expected a mapping"),
    ("action", "actions:\n  smile: 0.3\n", r"^:2:10: action 'smile': expected a mapping"),
    (
        "action emotion not a string",
        "actions:\n  smile: {emotion: [happiness], weight: 0.3}\n",
        r"^:2:20: emotion: expected a string, got a list",
    ),
    (
        "then not a name",
        "actions:\n  smile: {emotion: happiness, weight: 0.3, then: 2}\n",
        r"^:2:50: then: action names must be strings",
    ),
    ("representative", "representative: [smile]\n", r"^:1:17: representative: expected a map"),
    ("mood", "mood: calm\n", r"^:1:7: mood: expected a mapping"),
    ("lambda range", "mood: {lambda: 1.5}\n", r"^:1:16: lambda: expected a number <= 1"),
    ("beta type", "mood: {beta: high}\n", r"^:1:14: beta: expected a number, got the string"),
    ("decay", "decay: 5s\n", r"^:1:8: decay: expected a mapping"),
    ("hint interval zero", "decay: {hint_interval: 0s}\n", r"^:1:24: hint_interval: .*> 0"),
    ("unknown decay key", "decay: {length: 2s}\n", r"^:1:9: decay: unknown key 'length'"),
    ("fuzziness range", "fuzziness: 2\n", r"^:1:12: fuzziness: expected a number <= 1"),
    ("include not a path", "include: 3\n", r"^:1:10: include: expected a file path"),
    (
        "duplicate emotion",
        "emotions: [happiness, happiness]\n",
        r"^:1:23: emotions: duplicate emotion 'happiness'",
    ),
]


@pytest.mark.parametrize(("case", "text", "match"), BAD, ids=[b[0] for b in BAD])
def test_errors_name_file_line_column(tmp_path, case, text, match):
    msg = err(tmp_path, text)
    assert re.search(match, msg), msg


def test_label_checked_against_the_given_labels(tmp_path):
    text = "actions:\n  smile: {emotion: happiness, weight: 0.3}\n"
    msg = err(tmp_path, text, labels=("neutral", "surprise"))
    assert re.search(r"^:2:20: .*label 'happiness' is not in the database \(label defaults", msg)


def test_emotion_outside_the_scene(tmp_path):
    msg = err(tmp_path, "emotions: [happiness, boredom]\n", emotions=("happiness",))
    assert re.search(r"^:1:23: emotions: 'boredom' is not one of the scene's emotions", msg)


def test_include_errors(tmp_path):
    write(tmp_path / "loop_a.yaml", "include: loop_b.yaml\n")
    write(tmp_path / "loop_b.yaml", "include: loop_a.yaml\n")
    with pytest.raises(
        MindMapError,
        match=r"loop_b.yaml:1:10: include cycle loop_a.yaml -> loop_b.yaml -> loop_a.yaml$",
    ):
        load_mindmap_file(tmp_path / "loop_a.yaml")
    write(tmp_path / "missing.yaml", "include: nowhere/x.yaml\n")
    with pytest.raises(MindMapError, match=r"missing.yaml:1:10: include: file not found"):
        load_mindmap_file(tmp_path / "missing.yaml")
    # an error inside an included file names that file
    write(tmp_path / "inc" / "broken.yaml", "stimuli:\n  gift: {joy: 0.5}\n")
    write(tmp_path / "top.yaml", "include: inc/broken.yaml\n")
    with pytest.raises(MindMapError, match=r"inc/broken.yaml:2:10: stimulus 'gift'"):
        load_mindmap_file(tmp_path / "top.yaml")


def test_inline_errors_point_into_the_scene():
    node = loads_yaml("m:\n  stimuli:\n    gift: {happiness: 7}\n", "plaza.yaml")["m"]
    with pytest.raises(MindMapError, match=r"^plaza.yaml:3:23: stimulus 'gift', happiness"):
        parse_mindmap(node, "m", base_dir=Path("."))


def test_ticks_need_a_tick_rate(tmp_path):
    path = write(tmp_path / "t.yaml", "decay: {duration: 30}\n")
    with pytest.raises(MindMapError, match=r"t.yaml:1:19: duration: a bare number means ticks"):
        load_mindmap_file(path)
    assert load_mindmap_file(path, tick_rate=10).params.decay_duration == 3.0
