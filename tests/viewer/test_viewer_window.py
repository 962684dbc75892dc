"""The interactive window for real under Xvfb, driven through glfw's own callbacks."""

from __future__ import annotations

import numpy as np
import pytest
from viewer_helpers import SCENE, fake_world, ink_mask

from sim.viewer.window import SPEEDS, Viewer

pytestmark = [pytest.mark.window, pytest.mark.gl]
glfw = pytest.importorskip("glfw")


@pytest.fixture
def scene_file(tmp_path):
    path = tmp_path / "square.yaml"
    path.write_text(SCENE)
    return path


@pytest.fixture
def viewer(display, scene_file):
    v = Viewer(scene_file, size=(480, 360), world_factory=fake_world)
    yield v
    v.close()


def _screen_of(v: Viewer, row: int) -> tuple[float, float]:
    """Window (cursor) coordinates of character ``row``'s face centre."""
    s = v.camera.world_to_screen(v.world.positions[row], v.viewport)
    r = v._pixel_ratio()
    return float(s[0] / r), float(s[1] / r)


def _click(v: Viewer, x: float, y: float) -> None:
    v.on_cursor_pos(v.window, x, y)
    v.on_mouse_button(v.window, glfw.MOUSE_BUTTON_LEFT, glfw.PRESS, 0)
    v.on_mouse_button(v.window, glfw.MOUSE_BUTTON_LEFT, glfw.RELEASE, 0)


def _key(v: Viewer, key: int) -> None:
    v.on_key(v.window, key, glfw.get_key_scancode(key), glfw.PRESS, 0)


def _pixels(v: Viewer) -> np.ndarray:
    """The window's back buffer (copied: moderngl's read of the default framebuffer
    works but leaves GL_INVALID_OPERATION from its glReadBuffer call)."""
    w, h = v.viewport
    fbo = v.ctx.simple_framebuffer((w, h))
    v.ctx.copy_framebuffer(fbo, v.ctx.screen)
    data = fbo.read(components=3, alignment=1)
    v.ctx.screen.use()
    fbo.release()
    return np.frombuffer(data, np.uint8).reshape(h, w, 3)[::-1]


def test_click_a_face_send_a_number_key_stimulus_and_close(viewer):
    v = viewer
    v.run(frames=6, frame_dt=1 / 60)
    assert v.frames == 6 and v.world.tick == 2  # 0.1 s at 20 ticks/s
    assert v.ctx.error == "GL_NO_ERROR"
    _click(v, *_screen_of(v, 1))
    assert v.selected == 1
    happy = v.world.emotions.index("happiness")
    before = float(v.world.moods[1, happy])
    _key(v, glfw.KEY_1)  # stimulus 1 of the scene: gift
    assert v.world.stimulus_names()[0] == "gift"
    v.run(frames=4, frame_dt=1 / 20)
    landed = [e for e in v.world.events if e["stimulus"] == "gift"]
    assert [(e["target"], e["source"], e["how"]) for e in landed] == [("ben", None, "known")]
    assert v.world.moods[1, happy] > before + 0.05
    assert v.world.current_action(1) == "smile"
    assert v.summary()["sent"] == [{"tick": 2, "stimulus": "gift", "target": "ben"}]
    v.on_key(v.window, glfw.KEY_1, 0, glfw.REPEAT, 0)  # held key: sent once only
    v.on_key(v.window, glfw.KEY_1, 0, glfw.PRESS, glfw.MOD_SHIFT)  # stimulus 11: none here
    assert v.flash[0] == "no stimulus 11 (the scene has 3)"
    v.run(frames=2, frame_dt=1 / 20)
    assert [e for e in v.world.events if e["source"] is None] == landed  # nothing sent
    assert v.ctx.error == "GL_NO_ERROR"
    v.close()
    assert v.window is None and v.closed
    v.close()  # twice is fine


def test_one_crowd_draw_call_per_frame_and_faces_on_screen(viewer):
    v = viewer
    v.run(frames=3, frame_dt=1 / 60)
    calls = v.renderer.draw_calls, v.overlay.draw_calls
    v.run(frames=5, frame_dt=1 / 60)
    assert (v.renderer.draw_calls - calls[0], v.overlay.draw_calls - calls[1]) == (5, 5)
    v.draw()
    ink = ink_mask(_pixels(v))
    for row in range(len(v.world.names)):
        x, y = (int(c * v._pixel_ratio()) for c in _screen_of(v, row))
        assert ink[y - 30 : y + 30, x - 30 : x + 30].mean() > 0.01, f"face {row} not drawn"


def test_selection_readout_and_help_overlay_draw(viewer):
    v = viewer
    v.run(frames=2, frame_dt=1 / 60)
    w, h = v.viewport
    v.draw()
    plain = ink_mask(_pixels(v))
    _click(v, *_screen_of(v, 2))
    v.draw()
    sel = ink_mask(_pixels(v))
    assert sel[:, w - 310 :].sum() > plain[:, w - 310 :].sum() + 500  # readout panel
    _key(v, glfw.KEY_H)
    v.draw()
    assert ink_mask(_pixels(v))[30:300, :300].sum() > sel[30:300, :300].sum() + 2000
    _click(v, 2.0, float(h) - 2.0)  # empty corner: deselect
    assert v.selected is None


def test_world_stimulus_at_cursor(viewer):
    v = viewer
    v.run(frames=1, frame_dt=1 / 60)
    _key(v, glfw.KEY_LEFT_BRACKET)  # radius 3 -> 2.4: only the face under the cursor
    v.on_cursor_pos(v.window, *_screen_of(v, 3))
    np.testing.assert_allclose(v.cursor_world(), v.world.positions[3], atol=0.05)
    _key(v, glfw.KEY_W)
    v.run(frames=2, frame_dt=1 / 20)
    hit = [e["target"] for e in v.world.events if e["stimulus"] == "bang"]
    assert hit == ["dan"]


def test_drag_pans_and_scroll_zooms_about_the_cursor(viewer):
    v = viewer
    v.on_cursor_pos(v.window, 100.0, 100.0)
    under = v.cursor_world().copy()
    v.on_mouse_button(v.window, glfw.MOUSE_BUTTON_LEFT, glfw.PRESS, 0)
    for x in range(100, 161, 10):
        v.on_cursor_pos(v.window, float(x), 100.0 + (x - 100) / 2)
    v.on_mouse_button(v.window, glfw.MOUSE_BUTTON_LEFT, glfw.RELEASE, 0)
    assert v.selected is None  # a drag is not a click
    np.testing.assert_allclose(v.cursor_world(), under, atol=1e-9)  # world moved with it
    zoom = v.camera.zoom
    v.on_scroll(v.window, 0.0, 2.0)
    assert v.camera.zoom == pytest.approx(zoom * 1.15**2)
    np.testing.assert_allclose(v.cursor_world(), under, atol=1e-9)


def test_fixed_step_pause_single_step_and_speed(viewer):
    v = viewer
    v.run(frames=10, frame_dt=1 / 50)  # 0.2 s -> 4 ticks whatever the frame rate
    assert v.world.tick == 4
    v.run(frames=3, frame_dt=1 / 15)  # 0.2 s in bigger frames -> 4 more
    assert v.world.tick == 8
    _key(v, glfw.KEY_SPACE)
    v.run(frames=5, frame_dt=0.1)
    assert v.paused and v.world.tick == 8
    _key(v, glfw.KEY_PERIOD)
    assert v.world.tick == 9
    _key(v, glfw.KEY_SPACE)
    _key(v, glfw.KEY_EQUAL)
    assert v.speed == 2.0
    v.run(frames=2, frame_dt=0.1)  # 0.2 s at x2 -> 8 ticks
    assert v.world.tick == 17
    for _ in range(10):
        _key(v, glfw.KEY_MINUS)
    assert v.speed == SPEEDS[0]


def test_reload_keeps_camera_and_shows_errors_keeping_the_old_scene(viewer, scene_file):
    v = viewer
    v.run(frames=4, frame_dt=1 / 20)
    _click(v, *_screen_of(v, 1))
    v.on_scroll(v.window, 0.0, 1.0)
    camera = (v.camera.center.copy(), v.camera.zoom)
    old_world = v.world
    scene_file.write_text(SCENE.replace("tick_rate: 20", "tick_rate: [20]"))
    _key(v, glfw.KEY_R)
    assert v.world is old_world
    assert v.error is not None and "reload failed" in v.error and "square.yaml:3" in v.error
    tick = v.world.tick
    v.run(frames=2, frame_dt=1 / 20)
    assert v.world.tick == tick + 2  # the old scene keeps running
    v.draw()
    w, h = v.viewport
    assert (_pixels(v)[h - 40 :, :, 0] > 200).sum() > 100  # the error line, in red
    eve = "  - {name: eve, position: [6, 0], mindmap: folk, personality: {happiness: 0.1}}\n"
    scene_file.write_text(SCENE + eve)
    _key(v, glfw.KEY_R)
    assert v.error is None and v.world is not old_world
    assert v.world.names[-1] == "eve" and v.world.tick == 0
    np.testing.assert_array_equal(v.camera.center, camera[0])
    assert v.camera.zoom == camera[1]
    assert v.selected == 1  # ben is still selected
    v.run(frames=2, frame_dt=1 / 20)
    assert v.ctx.error == "GL_NO_ERROR"


def test_fit_keeps_faces_clear_of_the_status_strip(viewer):
    from sim.viewer.hud import STATUS_PX

    v = viewer
    v.run(frames=1, frame_dt=1 / 60)
    v.on_key(v.window, glfw.KEY_F, 0, glfw.PRESS, 0)
    half = v.layout.half_extent * v.layout.face_scale
    top = v.camera.world_to_screen(v.world.positions + [0.0, half[1]], v.viewport)[:, 1]
    bottom = v.camera.world_to_screen(v.world.positions - [0.0, half[1]], v.viewport)[:, 1]
    assert top.min() >= STATUS_PX and bottom.max() <= v.viewport[1] - STATUS_PX


def test_escape_closes_the_loop(viewer):
    v = viewer
    _key(v, glfw.KEY_ESCAPE)
    v.run(frames=100, frame_dt=1 / 60)
    assert v.frames == 0


def test_real_world_window_click_and_stimulus(display, scene_file, graph_cache, monkeypatch):
    """The same path on the real World (motion graphs of the built-in database)."""
    monkeypatch.setenv("CROWDFACE_CACHE", graph_cache)
    with Viewer(scene_file, size=(480, 360)) as v:
        v.run(frames=4, frame_dt=1 / 20)
        assert v.world.graphs is not None and not v.layout.degenerate
        _click(v, *_screen_of(v, 2))
        assert v.selected == 2
        _key(v, glfw.KEY_2)  # insult
        v.run(frames=3, frame_dt=1 / 20)
        landed = [(e["target"], e["source"]) for e in v.world.events if e["stimulus"] == "insult"]
        assert landed == [("cat", None)]
        assert v.world.moods[2, v.world.emotions.index("anger")] > 0.1
        v.draw()
        x, y = (int(c * v._pixel_ratio()) for c in _screen_of(v, 2))
        assert ink_mask(_pixels(v))[y - 30 : y + 30, x - 30 : x + 30].mean() > 0.01
        assert v.ctx.error == "GL_NO_ERROR"


def test_a_failing_renderer_closes_the_window(display, scene_file, monkeypatch):
    import sim.viewer.context as context
    import sim.viewer.renderer as renderer

    closed = []
    real_close = context.close_window

    def spy(window):
        closed.append(window)
        real_close(window)

    def broken(self, ctx, n_landmarks=68):
        raise RuntimeError("shader failed to compile")

    monkeypatch.setattr(context, "close_window", spy)
    monkeypatch.setattr(renderer.CrowdRenderer, "__init__", broken)
    with pytest.raises(RuntimeError, match="shader failed"):
        Viewer(scene_file, size=(160, 120), world_factory=fake_world)
    assert len(closed) == 1 and closed[0]  # the window that was open, destroyed


def test_slow_ticks_drop_the_backlog_instead_of_freezing(viewer):
    import time as _time

    v = viewer
    real_step = v.world.step

    def slow_step():
        _time.sleep(0.06)
        real_step()

    v.world.step = slow_step
    v.speed_index = len(SPEEDS) - 1  # x8: 0.25 s frames ask for 40 ticks of 50 ms
    n = v.advance(0.25)
    assert 1 <= n <= 3 and v.accumulator == 0.0
    assert v.world.tick == n


def test_window_opens_after_offscreen_rendering_in_the_same_process(display, tmp_path):
    """An EGL context left current (or released while current) made glvnd refuse the
    window's GLX context: X BadAccess, and Xlib exits the process. In a child process,
    so a regression fails this test instead of killing the test run."""
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from sim.viewer.context import close_window, create_offscreen, open_window\n"
        "from sim.viewer.contours import template_face\n"
        "from sim.viewer.offscreen import render_contact_sheet\n"
        "render_contact_sheet(np.repeat(template_face()[None], 2, axis=0), sys.argv[1])\n"
        "kept = create_offscreen()  # still current\n"
        "window, ctx = open_window(160, 120, 't', visible=False)\n"
        "ok = ctx.error == 'GL_NO_ERROR'\n"
        "close_window(window)\n"
        "with kept:\n"
        "    fbo = kept.simple_framebuffer((4, 4))\n"
        "    fbo.use()\n"
        "    fbo.clear(1.0, 0.0, 0.0, 1.0)\n"
        "    ok = ok and fbo.read()[:3] == bytes([255, 0, 0]) and kept.error == 'GL_NO_ERROR'\n"
        "print('ok' if ok else 'bad')\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "sheet.png")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert (r.returncode, r.stdout) == (0, "ok\n"), r.stderr


def test_readout_keeps_clear_of_the_face_legend_and_script_end(viewer, monkeypatch):
    from sim.viewer import hud

    v = viewer
    v.run(frames=2, frame_dt=1 / 60)
    w, h = v.viewport
    xs = [_screen_of(v, r)[0] * v._pixel_ratio() for r in range(len(v.world.names))]
    right = int(np.argmax(xs))
    assert xs[right] > w / 2
    v.draw()
    plain = ink_mask(_pixels(v))
    _click(v, *_screen_of(v, right))
    v.draw()
    sel = ink_mask(_pixels(v))
    # a face on the right half: the readout opens on the left, clear of it
    assert sel[30:200, :310].sum() > plain[30:200, :310].sum() + 500
    assert plain[h - 30 :, w // 2 :].sum() > 200  # the mood legend, bottom right
    said = []
    monkeypatch.setattr(hud, "status", lambda o, vp, text: said.append(text))
    v.world.clock.tick = int(v.world.scene.duration * v.world.tick_rate) + 1
    v.draw()
    assert "script ended" in said[-1]
