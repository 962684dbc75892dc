"""The viewer's mind-map panel for real under Xvfb: open it, edit a weight, save."""

from __future__ import annotations

import os

import numpy as np
import pytest
from scipy import ndimage
from viewer_helpers import SCENE, fake_world, ink_mask

from sim.viewer.mindmap_draw import map_square, node_pixels
from sim.viewer.mindmap_layout import ACTION, EMOTION, STIMULUS
from sim.viewer.palette import emotion_colors
from sim.viewer.png import write_png
from sim.viewer.window import Viewer

pytestmark = [pytest.mark.window, pytest.mark.gl]
glfw = pytest.importorskip("glfw")
pytest.importorskip("ruamel.yaml")


@pytest.fixture
def viewer(display, tmp_path):
    path = tmp_path / "square.yaml"
    path.write_text(SCENE)
    v = Viewer(path, size=(1024, 768), world_factory=fake_world)
    yield v
    v.close()


def _to_window(v: Viewer, px) -> tuple[float, float]:
    r = v._pixel_ratio()
    return float(px[0] / r), float(px[1] / r)


def _click_px(v: Viewer, px) -> None:
    v.on_cursor_pos(v.window, *_to_window(v, px))
    v.on_mouse_button(v.window, glfw.MOUSE_BUTTON_LEFT, glfw.PRESS, 0)
    v.on_mouse_button(v.window, glfw.MOUSE_BUTTON_LEFT, glfw.RELEASE, 0)


def _key(v: Viewer, key: int, mods: int = 0) -> None:
    v.on_key(v.window, key, glfw.get_key_scancode(key), glfw.PRESS, mods)


def _pixels(v: Viewer) -> np.ndarray:
    w, h = v.viewport
    fbo = v.ctx.simple_framebuffer((w, h))
    v.ctx.copy_framebuffer(fbo, v.ctx.screen)
    data = fbo.read(components=3, alignment=1)
    v.ctx.screen.use()
    fbo.release()
    return np.frombuffer(data, np.uint8).reshape(h, w, 3)[::-1]


def _blobs(image: np.ndarray, rgb) -> int:
    """Connected patches of exactly colour ``rgb`` (opaque node fills and rings)."""
    want = np.round(np.asarray(rgb[:3]) * 255).astype(np.int16)
    mask = np.abs(image.astype(np.int16) - want).max(axis=-1) <= 2
    labels, n = ndimage.label(mask)
    sizes = np.bincount(labels.ravel())[1:]
    return int((sizes >= 12).sum())


def test_open_the_panel_edit_a_weight_undo_redo_and_save(viewer):
    v = viewer
    v.run(frames=2, frame_dt=1 / 60)
    s = v.camera.world_to_screen(v.world.positions[1], v.viewport)
    _click_px(v, s)
    assert v.selected == 1
    _key(v, glfw.KEY_M)
    assert v.panel.open and v.panel.row == 1
    v.run(frames=1, frame_dt=1 / 60)
    assert v.ctx.error == "GL_NO_ERROR"

    # the screenshot: ink in the panel, and one blob per node
    x, y, w, h = (int(round(c)) for c in v.panel.rect(v.viewport))
    shot = _pixels(v)[y : y + h, x : x + w]
    ink = ink_mask(shot).mean()
    assert 0.02 < ink < 0.5, ink  # nodes, edges and labels on the panel's dark backdrop
    if dump := os.environ.get("CROWDFACE_PANEL_PNG"):
        write_png(dump, shot)
    lay = v.panel.layout(v.world)
    mm = v.world.scene.mindmaps["folk"]
    cx, cy, half = map_square((0, 0, w, h), v.panel.scale)
    shot = shot[int(cy - half) : int(cy + half)]  # the map (the bars below share colours)
    for j, col in enumerate(emotion_colors(mm.emotions)):
        n_actions = len(mm.actions_of(mm.emotions[j]))
        assert _blobs(shot, col) == 1 + n_actions, mm.emotions[j]  # emotion disc + rings
    # stimulus diamonds and the character ring share one light grey
    assert _blobs(shot, (0.85, 0.86, 0.9)) == lay.count(STIMULUS) + 1

    # click the edge happiness -> smile, scroll: weight 0.4 -> 0.45, live for everyone
    pos = node_pixels(lay, v.panel.rect(v.viewport), v.panel.scale)
    e, a = lay.index(EMOTION, "happiness"), lay.index(ACTION, "smile")
    _click_px(v, (pos[e] + pos[a]) / 2)
    assert v.panel.selected_edge is not None
    assert tuple(lay.edges[v.panel.selected_edge]) == (e, a)
    v.on_scroll(v.window, 0.0, 1.0)
    assert v.world.scene.mindmaps["folk"].actions["smile"].weight == 0.45
    assert v.world.systems["stimulus"].mindmaps[0].actions["smile"].weight == 0.45  # live
    v.run(frames=1, frame_dt=1 / 60)
    assert "0.45" in v.panel._selection_text(v.panel.layout(v.world))

    _key(v, glfw.KEY_Z, glfw.MOD_CONTROL)
    assert v.world.scene.mindmaps["folk"].actions["smile"].weight == 0.4
    _key(v, glfw.KEY_Y, glfw.MOD_CONTROL)
    assert v.world.scene.mindmaps["folk"].actions["smile"].weight == 0.45

    # a weight above 1 is refused with the loader's words, the map unchanged
    v.panel.selected_edge = v.panel._find_edge(v.world, 1, "happiness", "smile")
    for _ in range(12):
        v.on_key(v.window, glfw.KEY_UP, 0, glfw.REPEAT, 0)
    assert v.world.scene.mindmaps["folk"].actions["smile"].weight == 1.0
    assert "weight must be a number in [0, 1]" in v.panel.error

    _click_px(v, v.camera.world_to_screen(v.world.positions[2], v.viewport))  # another face
    assert v.selected == 2 and v.panel.row == 2 and v.panel.open
    _key(v, glfw.KEY_S, glfw.MOD_CONTROL)
    assert v.error is None, v.error
    saved = v.scene_path.read_text()
    assert saved == SCENE.replace(
        "smile: {label: happiness, emotion: happiness, weight: 0.4}",
        "smile: {label: happiness, emotion: happiness, weight: 1.0}",
    )
    v.run(frames=1, frame_dt=1 / 60)
    assert v.ctx.error == "GL_NO_ERROR"


def test_a_reaction_lights_its_path_and_a_failed_save_shows_in_the_window(viewer, monkeypatch):
    v = viewer
    v.run(frames=2, frame_dt=1 / 60)
    v.selected = 0
    _key(v, glfw.KEY_M)
    _key(v, glfw.KEY_1)  # gift to ann, from the player
    v.run(frames=3, frame_dt=1 / 20)
    assert v.panel.reaction.startswith("gift (known) -> happiness ")
    assert v.panel.reaction.endswith("-> smile")
    nodes, edges = v.panel._lit
    lay = v.panel.layout(v.world)
    lit = {lay.names[i] for i in np.flatnonzero(nodes)}
    assert {"gift", "happiness", "smile"} <= lit
    assert edges.sum() == 2  # gift -> happiness, happiness -> smile
    if dump := os.environ.get("CROWDFACE_PANEL_PNG"):
        write_png(dump.replace(".png", "-lit.png"), _pixels(v))

    v.panel.selected_edge = v.panel._find_edge(v.world, 1, "happiness", "smile")
    _key(v, glfw.KEY_DOWN)

    def refuse(src, dst):
        raise PermissionError(13, "Permission denied", str(dst))

    monkeypatch.setattr("sim.atomic.os.replace", refuse)
    _key(v, glfw.KEY_S, glfw.MOD_CONTROL)
    assert v.error.startswith("save failed: ") and "Permission denied" in v.error
    assert v.scene_path.read_text() == SCENE
    v.run(frames=1, frame_dt=1 / 60)
    assert v.ctx.error == "GL_NO_ERROR"


TELLER = """\
  teller:
    stimuli:
      rumour: {surprise: 0.8, fear: 0.3}
    actions:
      hush: {label: surprise, emotion: surprise, weight: 0.5}
characters:
  - {name: eve, position: [6, 0], mindmap: teller, personality: {surprise: 0.1}}
"""


def test_panel_keys_edit_the_map_and_a_copied_stimulus_appears(display, tmp_path):
    path = tmp_path / "square.yaml"
    path.write_text(SCENE.replace("characters:\n", TELLER, 1))
    with Viewer(path, size=(1024, 768), world_factory=fake_world) as v:
        v.run(frames=1, frame_dt=1 / 60)
        w = v.world
        ben, eve = w.row_of("ben"), w.row_of("eve")
        v.selected = ben
        _key(v, glfw.KEY_M)
        w.send_stimulus(ben, "rumour", source=eve)  # ben's map has no rumour: he copies it
        v.run(frames=2, frame_dt=1 / 20)
        lay = v.panel.layout(w)
        k = lay.index(STIMULUS, "rumour")
        assert lay.copied[k] == "eve" and v.panel.copied["rumour"][1] == "eve"
        assert v.panel.reaction.startswith("rumour (copied from eve) -> surprise")
        assert "rumour" not in w.scene.mindmaps["folk"].stimuli  # the map itself is shared
        v.run(frames=1, frame_dt=1 / 60)
        shot = _pixels(v)
        assert _blobs(shot, (1.0, 0.45, 0.85)) == 1  # the copied node, in its own colour

        happy = lay.index(EMOTION, "happiness")
        v.panel.selected_node = happy
        _key(v, glfw.KEY_A)  # a new action under happiness
        assert "happiness_act1" in w.scene.mindmaps["folk"].actions
        lay = v.panel.layout(w)  # laid out again: the selection is kept by name
        assert lay.names[v.panel.selected_node] == "happiness"
        v.panel.selected_node = v.panel.layout(w).index(ACTION, "happiness_act1")
        _key(v, glfw.KEY_P)  # flagged as representative
        assert w.scene.mindmaps["folk"].representative["happiness"] == "happiness_act1"
        assert w.actions.representative[0, w.emotions.index("happiness")] >= 0
        _key(v, glfw.KEY_L)  # link it to smile: a then: chain
        lay = v.panel.layout(w)
        pos = node_pixels(lay, v.panel.rect(v.viewport), v.panel.scale)
        _click_px(v, pos[lay.index(ACTION, "smile")])
        assert w.scene.mindmaps["folk"].actions["happiness_act1"].then == "smile"
        _key(v, glfw.KEY_C)  # decay curve: linear -> quadratic, live in the decay table
        assert w.scene.mindmaps["folk"].params.decay_curve == "quadratic"
        _key(v, glfw.KEY_RIGHT)
        assert w.tables.decay.duration[ben] == 3.5
        v.panel.selected_node = v.panel.layout(w).index(EMOTION, "happiness")
        before = float(w.tables.mood.personality[ben, w.emotions.index("happiness")])
        _key(v, glfw.KEY_UP)  # an emotion selected: the character's personality
        assert w.tables.mood.personality[ben, w.emotions.index("happiness")] == pytest.approx(
            before + 0.05
        )
        assert w.tables.mood.personality[w.row_of("ann"), w.emotions.index("happiness")] == before
        for _ in range(6):
            _key(v, glfw.KEY_Z, glfw.MOD_CONTROL)
        assert "happiness_act1" not in w.scene.mindmaps["folk"].actions
        assert w.tables.mood.personality[ben, w.emotions.index("happiness")] == before
        assert w.scene.mindmaps["folk"].params.decay_curve == "linear"
        v.run(frames=1, frame_dt=1 / 60)
        assert v.ctx.error == "GL_NO_ERROR"


def test_a_drag_that_starts_on_an_edge_changes_its_weight(viewer):
    v = viewer
    v.run(frames=1, frame_dt=1 / 60)
    v.selected = 0
    _key(v, glfw.KEY_M)
    lay = v.panel.layout(v.world)
    pos = node_pixels(lay, v.panel.rect(v.viewport), v.panel.scale)
    e, a = lay.index(EMOTION, "anger"), lay.index(ACTION, "frown")
    x, y = _to_window(v, (pos[e] + pos[a]) / 2)
    center = v.camera.center.copy()
    v.on_cursor_pos(v.window, x, y)
    v.on_mouse_button(v.window, glfw.MOUSE_BUTTON_LEFT, glfw.PRESS, 0)
    for k in range(1, 5):  # 40 px up, in small moves: 4 steps of 0.05
        v.on_cursor_pos(v.window, x, y - 10 * k / v._pixel_ratio())
    v.on_mouse_button(v.window, glfw.MOUSE_BUTTON_LEFT, glfw.RELEASE, 0)
    assert v.world.scene.mindmaps["folk"].actions["frown"].weight == pytest.approx(0.6)
    assert np.array_equal(v.camera.center, center)  # the drag was the panel's, not a pan
    assert v.panel.edits.undo(v.world) == "undo: frown weight = 0.60"
