"""The crowd renderer on llvmpipe through EGL: pixels, tints, one draw call."""

from __future__ import annotations

import moderngl
import numpy as np
import pytest
from viewer_helpers import ink_mask, known_pose

from sim.data.labels import EMOTIONS
from sim.viewer.camera import Camera, face_to_world
from sim.viewer.contours import contour_segments, lod_segments
from sim.viewer.layout import make_layout
from sim.viewer.offscreen import Canvas
from sim.viewer.palette import EMOTION_COLORS, NEUTRAL, mood_colors
from sim.viewer.renderer import REF_BYTES

pytestmark = pytest.mark.gl


def _one_face(ctx, size=(320, 240), colors=None, **kw):
    face = known_pose()
    pos = np.zeros((1, 2), np.float32)
    lay = make_layout(pos, face[None])
    cam = Camera()
    cam.fit(*lay.bounds(pos), size)
    canvas = Canvas(ctx, size)
    canvas.begin()
    colors = np.array([NEUTRAL], np.float32) if colors is None else colors
    canvas.crowd.draw(face[None], pos, colors, cam, lay, size, **kw)
    img = canvas.read()
    canvas.release()
    screen = cam.world_to_screen(face_to_world(face[None], pos, lay.anchors, lay.face_scale), size)
    return img, screen[0]


def test_known_pose_points_land_on_expected_pixels(ctx):
    img, screen = _one_face(ctx, lines=False)
    ink = ink_mask(img)
    lum = np.abs(img.astype(np.float64) - img[0, 0]).sum(axis=-1)
    d = np.linalg.norm(screen[:, None] - screen[None], axis=-1) + np.eye(len(screen)) * 1e9
    isolated = np.nonzero(d.min(axis=1) > 10.0)[0]
    assert len(isolated) >= 20
    r = 4
    for i in isolated:
        x, y = screen[i]
        cx, cy = int(np.floor(x)), int(np.floor(y))
        win = lum[cy - r : cy + r + 1, cx - r : cx + r + 1]
        assert ink[cy, cx], f"landmark {i} not drawn at pixel ({cx}, {cy})"
        yy, xx = np.mgrid[cy - r : cy + r + 1, cx - r : cx + r + 1] + 0.5  # pixel centres
        centroid = np.array([(xx * win).sum(), (yy * win).sum()]) / win.sum()
        np.testing.assert_allclose(centroid, [x, y], atol=0.3, err_msg=f"landmark {i}")
    # Only points: nothing between two isolated landmarks joined by a contour segment.
    a, b = contour_segments(68)[0]
    mid = (screen[a] + screen[b]) / 2
    if np.linalg.norm(screen[a] - screen[b]) > 12:
        assert not ink[int(mid[1]), int(mid[0])]


def test_lines_join_contour_landmarks(ctx):
    img, screen = _one_face(ctx)
    ink = ink_mask(img)
    segs = contour_segments(68)
    long = [s for s in segs if np.linalg.norm(screen[s[0]] - screen[s[1]]) > 12]
    assert len(long) > 20
    for a, b in long:
        mid = (screen[a] + screen[b]) / 2
        assert ink[int(mid[1]), int(mid[0])], f"segment {a}-{b} not drawn"
    assert ink.mean() < 0.2  # lines, not filled shapes


@pytest.mark.parametrize("emotion", ["anger", "happiness", "sadness"])
def test_tint_follows_dominant_mood(ctx, emotion):
    moods = np.zeros((1, 7), np.float32)
    moods[0, EMOTIONS.index(emotion)] = 0.9
    moods[0, EMOTIONS.index("fear")] = 0.2
    img, screen = _one_face(ctx, colors=mood_colors(moods, EMOTIONS), lines=False)
    x, y = np.floor(screen[8]).astype(int)  # chin landmark: a solid point centre
    expected = np.round(np.asarray(EMOTION_COLORS[emotion]) * 255)
    np.testing.assert_allclose(img[y, x], expected, atol=2)


def test_flat_mood_renders_grey_and_selection_brightens(ctx):
    colors = mood_colors(np.full((1, 7), 0.3, np.float32), EMOTIONS)
    img, screen = _one_face(ctx, colors=colors, lines=False)
    x, y = np.floor(screen[8]).astype(int)
    np.testing.assert_allclose(img[y, x], np.round(np.asarray(NEUTRAL) * 255), atol=2)
    sel, _ = _one_face(ctx, colors=colors, lines=False, selected=0)
    assert sel[y, x].astype(int).sum() > img[y, x].astype(int).sum() + 60
    assert ink_mask(sel).sum() > ink_mask(img).sum()  # and thicker


@pytest.mark.parametrize(("n", "mode"), [(10, "quads"), (1000, "quads"), (1000, "lines")])
def test_one_draw_call_per_frame_for_the_whole_crowd(ctx, monkeypatch, n, mode):
    calls = []
    real = moderngl.VertexArray.render

    def counting(self, *args, **kwargs):
        calls.append(kwargs.get("instances"))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(moderngl.VertexArray, "render", counting)
    cols = int(np.ceil(np.sqrt(n)))
    grid = np.arange(n)
    pos = np.stack([grid % cols, grid // cols], axis=1).astype(np.float32)
    poses = np.repeat(known_pose()[None], n, axis=0)
    moods = np.random.default_rng(n).random((n, 7)).astype(np.float32)
    lay = make_layout(pos, poses)
    size = (cols * 16, cols * 16) if mode == "lines" else (cols * 60, cols * 60)
    cam = Camera()
    cam.fit(*lay.bounds(pos), size, margin=0.0)
    canvas = Canvas(ctx, size)
    canvas.begin()
    calls.clear()
    canvas.crowd.draw(poses, pos, mood_colors(moods, EMOTIONS), cam, lay, size)
    # one call: every face an instance, or in lines mode every face's segments indexed
    assert calls == [None if mode == "lines" else n]
    assert canvas.crowd.draw_calls == 1 and canvas.crowd.last_mode == mode
    # poses and tints every frame; faces when they change, face -> row references (and
    # in lines mode the segment index) once per crowd size
    index = 2 * len(lod_segments(68)) * 4 if mode == "lines" else 0
    assert canvas.crowd.last_upload_bytes == n * (68 * 2 * 4 + 16 + 4 + REF_BYTES + index)
    canvas.crowd.draw(poses, pos, mood_colors(moods, EMOTIONS), cam, lay, size)
    assert canvas.crowd.last_upload_bytes == n * (68 * 2 * 4 + 4)
    ink = ink_mask(canvas.read())
    centres = cam.world_to_screen(pos, size).astype(int)
    lit = [ink[max(y - 4, 0) : y + 4, max(x - 4, 0) : x + 4].any() for x, y in centres]
    assert all(lit), f"{lit.count(False)} of {n} faces missing"
    canvas.release()


def test_bad_shapes_fail_early(ctx):
    canvas = Canvas(ctx, (32, 32))
    lay = make_layout(np.zeros((2, 2)), np.zeros((2, 68, 2)))
    with pytest.raises(ValueError, match=r"expected poses of shape \(N, 68, 2\)"):
        canvas.crowd.draw(
            np.zeros((2, 67, 2)), np.zeros((2, 2)), np.zeros((2, 3)), Camera(), lay, (32, 32)
        )
    with pytest.raises(ValueError, match=r"expected positions \(2, 2\), colors \(2, 3\)"):
        canvas.crowd.draw(
            np.zeros((2, 68, 2)), np.zeros((3, 2)), np.zeros((2, 3)), Camera(), lay, (32, 32)
        )
    canvas.release()


def test_culling_draws_only_faces_near_the_view(ctx):
    n, cols = 400, 20
    grid = np.arange(n)
    pos = np.stack([grid % cols, grid // cols], axis=1).astype(np.float32)
    poses = np.repeat(known_pose()[None], n, axis=0)
    lay = make_layout(pos, poses)
    size = (200, 200)
    cam = Camera(center=(5.0, 5.0), zoom=40.0)  # about 5 x 5 faces in view
    colors = np.full((n, 3), 0.5, np.float32)
    sel = 5 * cols + 5  # the face at the centre
    canvas = Canvas(ctx, size)
    canvas.begin()
    canvas.crowd.draw(poses, pos, colors, cam, lay, size, selected=sel, cull=False)
    full = canvas.read()
    assert canvas.crowd.last_instances == n
    canvas.begin()
    canvas.crowd.draw(poses, pos, colors, cam, lay, size, selected=sel)
    culled = canvas.read()
    assert 25 <= canvas.crowd.last_instances <= 81
    np.testing.assert_array_equal(culled, full)  # same picture, selection included
    assert culled[80:120, 80:120].max() >= 180  # the selected face stays highlighted
    assert culled[:40, :40].max() <= 130  # the others are not
    canvas.release()
