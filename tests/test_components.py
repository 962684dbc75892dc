"""Components are handles on the character's table rows, never copies of them."""

from __future__ import annotations

from pathlib import Path

import esper
import numpy as np
import pytest

import components
from components import Character, FaceTrack, Mood, Personality
from sim.assembly import build_world
from sim.scene import load_scene

PLAZA = Path(__file__).resolve().parents[1] / "scenes" / "plaza.yaml"


@pytest.fixture
def plaza(builtin_graphs):
    with build_world(load_scene(PLAZA), graphs=builtin_graphs) as w:
        yield w


def _by_row(world, kind):
    esper.switch_world(world._ctx)
    out = {c.row: esper.component_for_entity(e, kind) for e, c in esper.get_component(Character)}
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
