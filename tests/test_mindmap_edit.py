"""Editing mind maps: the edit model, undo/redo, refusals, live edits in a World, saving."""

from __future__ import annotations

import numpy as np
import pytest
from fakes import fake_parts

from sim.assembly import build_world
from sim.behaviour.mindmap_edit import MindMapEditor, to_spec
from sim.behaviour.mindmap_save import locate, save_mindmap
from sim.behaviour.mindmap_yaml import load_mindmap_file
from sim.errors import InputError, MindMapError, SceneError
from sim.scene import load_scene
from sim.tables import NO_ACTION

pytest.importorskip("ruamel.yaml")

MAP = """\
# a commented map: every byte not edited must survive a save
name: folk
stimuli:
  gift: {happiness: 0.9}     # generous
  insult: {anger: 0.8, contempt: 0.2}
actions:
  smile: {label: happiness, emotion: happiness, weight: 0.4}
  beam: {emotion: happiness, weight: 0.7}   # label defaults to the emotion
  gasp: {label: surprise, emotion: surprise, weight: 0.4, then: smile}
  frown: {label: anger, emotion: anger, weight: 0.4}

# parameters
mood: {alpha: 0.8, beta: 0.7}
decay: {duration: 3s, curve: sigmoid}
"""

SCENE = """\
seed: 2
tick_rate: 20
mindmaps:
  folk: {include: folk.yaml}
  inline:                       # written here, saved here
    stimuli:
      gift: {happiness: 0.5}
    actions:
      smile: {label: happiness, emotion: happiness, weight: 0.4}
characters:
  - {name: ann, position: [0, 0], mindmap: folk, personality: {happiness: 0.2}}
  - {name: ben, position: [9, 0], mindmap: folk, personality: {happiness: 0.2}}
  - {name: cat, position: [18, 0], mindmap: inline, personality: {happiness: 0.2}}
crowds:
  - {name: ring, count: 4, mindmap: folk, layout: ring, center: [40, 0], radius: 3,
     personality: {happiness: [0.1, 0.3]}}
"""


@pytest.fixture
def files(tmp_path):
    (tmp_path / "folk.yaml").write_text(MAP)
    (tmp_path / "scene.yaml").write_text(SCENE)
    return tmp_path


@pytest.fixture
def editor(files):
    return MindMapEditor(load_mindmap_file(files / "folk.yaml"))


def test_each_kind_of_edit_changes_the_map(editor):
    e = editor
    happy = e.emotions.index("happiness")
    assert e.set_stimulus_weight("gift", "happiness", 0.25).stimuli["gift"][happy] == 0.25
    fear = e.emotions.index("fear")
    assert e.set_stimulus_weight("gift", "fear", 0.5).stimuli["gift"][fear] == 0.5  # new edge
    assert e.set_stimulus_weight("gift", "fear", 0).stimuli["gift"][fear] == 0  # removed
    assert e.set_action_weight("beam", 0.9).actions["beam"].weight == 0.9
    assert e.set_then("frown", "beam").actions["frown"].then == "beam"
    assert e.set_then("gasp", None).actions["gasp"].then is None
    assert "rumour" in e.add_stimulus("rumour", {"surprise": 0.6}).stimuli
    assert "insult" not in e.remove_stimulus("insult").stimuli
    assert e.add_action("cower", "fear", 0.5).actions["cower"].label == "fear"
    assert e.set_representative("fear", "cower").representative == {"fear": "cower"}
    mm = e.remove_action("cower")  # its flag goes with it
    assert "cower" not in mm.actions and mm.representative == {}
    assert e.set_param("duration", 4.5).params.decay_duration == 4.5
    assert e.set_param("curve", "linear").params.decay_curve == "linear"
    assert e.set_param("lambda", 0.1).params.lam == 0.1
    assert e.dirty


def test_undo_and_redo_walk_the_edits_back_and_forth(editor):
    e = editor
    start = to_spec(e.mindmap)
    e.set_action_weight("smile", 0.2)
    e.set_param("alpha", 0.3)
    assert e.undo() == "alpha = 0.3" and e.mindmap.params.alpha == 0.8
    assert e.undo() == "smile weight = 0.20" and to_spec(e.mindmap) == start
    assert e.undo() is None and not e.dirty
    assert e.redo() == "smile weight = 0.20" and e.mindmap.actions["smile"].weight == 0.2
    e.set_action_weight("beam", 0.1)  # a new edit forgets what could be redone
    assert not e.can_redo and e.redo() is None


def _loader_message(tmp_path, text: str) -> str:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(MindMapError) as exc:
        load_mindmap_file(path)
    return str(exc.value).split(": ", 1)[1]  # without the file:line:col


@pytest.mark.parametrize(
    "edit, find, replace",
    [
        (lambda e: e.set_stimulus_weight("gift", "happiness", 1.5), "0.9}", "1.5}"),
        (
            lambda e: e.set_action_weight("smile", -0.1),
            "weight: 0.4}\n  beam",
            "weight: -0.1}\n  beam",
        ),
        (
            lambda e: e.set_then("smile", "gasp"),
            "weight: 0.4}\n  beam",
            "weight: 0.4, then: gasp}\n  beam",
        ),
    ],
    ids=["stimulus-weight", "action-weight", "chain-cycle"],
)
def test_bad_edits_are_refused_with_the_loaders_message(editor, tmp_path, edit, find, replace):
    before = to_spec(editor.mindmap)
    with pytest.raises(MindMapError) as exc:
        edit(editor)
    assert str(exc.value) == _loader_message(tmp_path, MAP.replace(find, replace, 1))
    assert to_spec(editor.mindmap) == before and not editor.can_undo


def test_a_representative_from_another_emotion_is_refused(editor):
    with pytest.raises(MindMapError, match="action 'frown' hangs from 'anger'"):
        editor.set_representative("happiness", "frown")


def test_save_changes_only_the_edited_lines_and_loads_back_to_the_edit(files, editor):
    editor.set_stimulus_weight("gift", "happiness", 0.35)
    editor.set_param("duration", 4.5)
    editor.add_stimulus("rumour", {"surprise": 0.6})
    save_mindmap(editor, locate(files / "folk.yaml", "folk"))
    text = (files / "folk.yaml").read_text()
    expected = (
        MAP.replace("{happiness: 0.9}     #", "{happiness: 0.35}    #")
        .replace("contempt: 0.2}\n", "contempt: 0.2}\n  rumour: {surprise: 0.6}\n")
        .replace("duration: 3s", "duration: 4.5s")
    )
    assert text == expected
    assert to_spec(load_mindmap_file(files / "folk.yaml")) == editor.spec
    assert not editor.dirty  # the next save diffs against the file as saved


def test_an_inline_map_is_saved_inline_and_an_include_into_its_file(files):
    scene = load_scene(files / "scene.yaml")
    e = MindMapEditor(scene.mindmaps["inline"])
    e.set_action_weight("smile", 0.6)
    target = locate(files / "scene.yaml", "inline")
    assert target.file == files / "scene.yaml" and target.keys == ("mindmaps", "inline")
    save_mindmap(e, target, emotions=scene.emotions)
    assert (files / "scene.yaml").read_text() == SCENE.replace(
        "weight: 0.4}\ncharacters", "weight: 0.6}\ncharacters"
    )
    assert load_scene(files / "scene.yaml").mindmaps["inline"].actions["smile"].weight == 0.6
    assert locate(files / "scene.yaml", "folk").file == (files / "folk.yaml").resolve()


def test_an_include_leaving_the_scene_folder_is_not_saved(tmp_path):
    (tmp_path / "maps").mkdir()
    (tmp_path / "folk.yaml").write_text(MAP)
    (tmp_path / "maps" / "scene.yaml").write_text("mindmaps:\n  folk: {include: ../folk.yaml}\n")
    with pytest.raises(MindMapError, match="leaves the scene's folder"):
        locate(tmp_path / "maps" / "scene.yaml", "folk")


def test_a_failed_write_keeps_the_old_file(files, editor, monkeypatch):
    editor.set_action_weight("smile", 0.6)

    def refuse(src, dst):
        raise PermissionError(13, "Permission denied", str(dst))

    monkeypatch.setattr("sim.atomic.os.replace", refuse)  # unwritable, even for root
    with pytest.raises(InputError, match="cannot write: .*Permission denied"):
        save_mindmap(editor, locate(files / "folk.yaml", "folk"))
    assert (files / "folk.yaml").read_text() == MAP and editor.dirty
    assert sorted(p.name for p in files.iterdir()) == ["folk.yaml", "scene.yaml"]


# -- live edits in a World -------------------------------------------------------------
@pytest.fixture
def world(files):
    with build_world(load_scene(files / "scene.yaml"), **fake_parts()) as w:
        yield w


def _react(w, row: int, stimulus: str) -> str | None:
    w.send_stimulus(row, stimulus)
    w.step()
    return w.events[-1]["action"]


def test_a_live_edit_changes_the_next_reaction_of_every_character_using_the_map(world):
    w = world
    assert _react(w, w.row_of("ann"), "gift") == "beam"
    e = MindMapEditor(w.scene.mindmaps["folk"])
    e.set_action_weight("smile", 0.6)  # now closer than beam (0.7) to the mood, ~0.58
    e.set_param("duration", 9.0)
    rows = w.update_mindmap("folk", e.mindmap)
    assert sorted(w.names[r] for r in rows) == [
        "ann",
        "ben",
        "ring-001",
        "ring-002",
        "ring-003",
        "ring-004",
    ]
    assert _react(w, w.row_of("ben"), "gift") == "smile"
    assert _react(w, w.crowd_rows("ring")[0], "gift") == "smile"
    assert _react(w, w.row_of("cat"), "gift") == "smile"  # the other map: untouched
    assert np.all(w.tables.decay.duration[rows] == 9.0)
    assert w.current_action(w.row_of("ann")) == "beam"  # codes renumbered, names kept


def test_a_live_edit_drops_removed_actions_from_queued_chains(world):
    w = world
    e = MindMapEditor(w.scene.mindmaps["folk"])
    e.add_stimulus("boo", {"surprise": 0.9})
    w.update_mindmap("folk", e.mindmap)
    assert _react(w, w.row_of("ann"), "boo") == "gasp"
    ann = w.row_of("ann")
    assert w.actions.names[w.tables.face.chain_next[ann]] == "smile"
    e.remove_action("smile")
    w.update_mindmap("folk", e.mindmap)
    assert w.tables.face.chain_next[ann] == NO_ACTION
    w.run(3.0)  # playback never asks for the removed action


def test_update_mindmap_refuses_unknown_maps_and_other_emotions(world):
    with pytest.raises(SceneError, match="no mind map 'nope'"):
        world.update_mindmap("nope", world.scene.mindmaps["folk"])
    with pytest.raises(SceneError, match="personality: expected"):
        world.set_personality(0, np.full(len(world.emotions), 2.0))
    world.set_personality(0, np.full(len(world.emotions), 0.2))
    assert np.allclose(world.tables.mood.personality[0], 0.2)


def test_a_live_edit_on_the_real_graphs_refuses_an_expression_they_lack(files, tmp_path_factory):
    from fakes import graph_cache

    from sim.motion.cache import graphs_for

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CROWDFACE_CACHE", str(graph_cache(tmp_path_factory)))
        graphs = graphs_for("builtin", compression=0.9)
    with build_world(load_scene(files / "scene.yaml"), graphs=graphs) as w:
        e = MindMapEditor(w.scene.mindmaps["folk"])
        before = w.scene.mindmaps["folk"]
        with pytest.raises(SceneError, match="needs expression 'neutral'"):
            w.update_mindmap("folk", e.add_action("blank", "happiness", 0.5, label="neutral"))
        assert w.scene.mindmaps["folk"] is before
        e.revert()
        w.update_mindmap("folk", e.set_action_weight("smile", 0.6))
        assert _react(w, w.row_of("ben"), "gift") == "smile"  # real synthesis of the clip
        w.run(1.0)
        assert w.current_action(w.row_of("ben")) in ("smile", None)


def test_live_edits_share_one_history_of_map_and_personality_edits(world, files):
    from sim.behaviour.live_edits import LiveEdits

    w, live = world, LiveEdits()
    ann, happy = w.row_of("ann"), w.emotions.index("happiness")
    assert live.apply(w, "folk", lambda ed: ed.set_action_weight("smile", 0.6)) == (
        "smile weight = 0.60"
    )
    assert live.personality(w, ann, happy, 0.25) == "personality happiness = 0.45"
    live.apply(w, "inline", lambda ed: ed.set_action_weight("smile", 0.9))
    assert live.undo(w) == "undo: smile weight = 0.90"
    assert w.scene.mindmaps["inline"].actions["smile"].weight == 0.4
    assert live.undo(w) == "undo: personality of ann"
    assert w.tables.mood.personality[ann, happy] == pytest.approx(0.2)
    assert live.redo(w) == "redo: personality of ann"
    assert w.tables.mood.personality[ann, happy] == pytest.approx(0.45)
    with pytest.raises(MindMapError, match="chain cycle"):
        live.apply(w, "folk", lambda ed: ed.set_then("smile", "gasp"))
    assert live.undo(w) == "undo: personality of ann"  # the refused edit left no entry
    assert live.undo(w) == "undo: smile weight = 0.60" and live.undo(w) is None
    live.apply(w, "folk", lambda ed: ed.set_param("duration", 2.0))
    assert live.save(w, files / "scene.yaml", "folk") == (files / "folk.yaml").resolve()
    assert "duration: 2s" in (files / "folk.yaml").read_text()


def test_saving_without_ruamel_names_the_extra(files, editor, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ruamel.yaml", None)  # as if not installed
    editor.set_action_weight("smile", 0.6)
    with pytest.raises(InputError, match=r"needs ruamel.yaml: pip install 'crowdface\[edit\]'"):
        save_mindmap(editor, locate(files / "folk.yaml", "folk"))
    assert (files / "folk.yaml").read_text() == MAP


def test_a_clip_asked_for_before_an_edit_plays_the_action_it_was_asked_for(world):
    w = world
    e = MindMapEditor(w.scene.mindmaps["folk"])
    e.add_stimulus("boo", {"surprise": 0.9})
    w.update_mindmap("folk", e.set_then("gasp", "frown"))
    ann = w.row_of("ann")
    assert _react(w, ann, "boo") == "gasp"
    frown = w.actions.code[0]["frown"]
    for _ in range(200):  # until gasp ends and its chain asks for frown's clip
        w.step()
        if any(ann in r.rows.tolist() and frown in r.actions.tolist() for r in w.queues.requests):
            break
    else:
        pytest.fail("the chain never asked for frown")
    w.update_mindmap("folk", e.remove_action("beam"))  # frown's code changes
    assert w.actions.code[0]["frown"] != frown
    w.step()
    assert w.current_action(ann) == "frown"


def test_an_include_with_overrides_is_not_saved(tmp_path):
    (tmp_path / "folk.yaml").write_text(MAP)
    scene = tmp_path / "scene.yaml"
    scene.write_text("mindmaps:\n  folk:\n    include: folk.yaml\n    fuzziness: 0.1\n")
    with pytest.raises(MindMapError, match="an include with overrides") as exc:
        locate(scene, "folk")
    assert str(exc.value).startswith(f"{scene}:3:")  # at the include line
