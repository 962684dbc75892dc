"""Components are handles on the character's table rows, never copies of them."""

from __future__ import annotations

from pathlib import Path

import esper
import numpy as np
import pytest

import components
from components import Affection, Character, Crowd, FaceTrack, Mood, Personality
from sim.assembly import build_world
from sim.scene import load_scene

PLAZA = Path(__file__).resolve().parents[1] / "scenes" / "plaza.yaml"


@pytest.fixture
def plaza(builtin_graphs):
    with build_world(load_scene(PLAZA), graphs=builtin_graphs) as w:
        yield w


def _by_row(world, kind):
    """Row -> the component ``kind`` of its character (a crowd member: its crowd's
    handle narrowed to the member's row)."""
    esper.switch_world(world._ctx)
    out = {c.row: esper.component_for_entity(e, kind) for e, c in esper.get_component(Character)}
    for e, crowd in esper.get_component(Crowd):
        handle = esper.component_for_entity(e, kind)
        for row in range(crowd.rows.start, crowd.rows.stop):
            out[row] = type(handle)(handle.table, row)
    assert sorted(out) == list(range(len(world.names)))
    return out


def test_component_equals_column_as_the_world_runs(plaza):
    plaza.world_stimulus("explosion", plaza.positions[0], 3.0)
    plaza.run(1.5)  # moods moved, clips playing, faces holding
    moods, pers, faces = (_by_row(plaza, k) for k in (Mood, Personality, FaceTrack))
    assert len({int(faces[r].state) for r in faces}) > 1
    for row in range(len(plaza.names)):
        np.testing.assert_array_equal(moods[row].values, plaza.moods[row])
        np.testing.assert_array_equal(pers[row].values, plaza.tables.mood.personality[row])
        np.testing.assert_array_equal(pers[row].context, plaza.tables.mood.context[row])
        np.testing.assert_array_equal(faces[row].pose, plaza.tables.face.pose[row])
        assert faces[row].state == plaza.tables.face.state[row]
        assert faces[row].clip_id == plaza.tables.face.clip_id[row]
        assert list(faces[row].anchor.values()) == plaza.tables.face.anchor[:, row].tolist()
        shown = plaza.current_action(row)
        assert (faces[row].action >= 0) == (shown is not None)
    assert not np.array_equal(plaza.moods, plaza.tables.mood.personality)


def test_writing_a_component_writes_the_column(plaza):
    mood = _by_row(plaza, Mood)[3]
    values = np.linspace(0, 1, len(plaza.emotions), dtype=np.float32)
    mood.values = values
    np.testing.assert_array_equal(plaza.moods[3], values)
    mood.values[0] = 0.25  # a view: in-place writes land in the table too
    assert plaza.moods[3, 0] == np.float32(0.25)


def test_no_component_is_empty():
    """Position and Perception held only a row; the tables hold their data now."""
    assert not hasattr(components, "Position") and not hasattr(components, "Perception")


def test_a_crowd_is_one_entity_whose_handles_are_its_rows(plaza):
    esper.switch_world(plaza._ctx)
    crowds = esper.get_components(Crowd, Mood, FaceTrack, Affection)
    assert [(c.name, c.rows) for _, (c, *_) in crowds] == [("townsfolk", slice(5, 205))]
    assert len(esper.get_component(Character)) == 5  # the named characters
    _, (crowd, mood, face, _) = crowds[0]
    mood.values[3] = 0.5  # the members' (k, E) view
    assert np.all(plaza.moods[crowd.rows.start + 3] == 0.5)
    assert np.array_equal(face.state, plaza.tables.face.state[crowd.rows])
    assert plaza.names[crowd.rows.start] == "townsfolk-001"
    assert plaza.row_of("townsfolk-200") == 204 and list(plaza.crowd_rows("townsfolk")) == [
        *range(5, 205)
    ]
