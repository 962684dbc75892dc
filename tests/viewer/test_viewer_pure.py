"""Viewer maths without GL: palette, camera, layout, contours, PNG files."""

from __future__ import annotations

import numpy as np
import pytest

from sim.data.labels import EMOTIONS
from sim.viewer.camera import Camera, face_to_world
from sim.viewer.contours import contour_segments, primitive_table, template_face
from sim.viewer.layout import make_layout
from sim.viewer.palette import EMOTION_COLORS, NEUTRAL, emotion_colors, mood_colors, pack_rgba8
from sim.viewer.png import encode_png, read_png, write_png


def test_flat_mood_is_neutral_grey():
    moods = np.array([[0.0] * 7, [0.4] * 7, [0.3, 0.31, 0.3, 0.3, 0.3, 0.3, 0.3]])
    np.testing.assert_allclose(mood_colors(moods, EMOTIONS), np.array([NEUTRAL] * 3), atol=1e-6)


def test_dominant_mood_gives_its_colour_and_strength_saturates():
    moods = np.zeros((3, 7), np.float32)
    moods[0, EMOTIONS.index("anger")] = 1.0
    moods[1, EMOTIONS.index("happiness")] = 0.9
    moods[1, EMOTIONS.index("sadness")] = 0.3
    moods[2, EMOTIONS.index("sadness")] = 0.1  # weak: between grey and blue
    c = mood_colors(moods, EMOTIONS)
    np.testing.assert_allclose(c[0], EMOTION_COLORS["anger"], atol=1e-6)
    np.testing.assert_allclose(c[1], EMOTION_COLORS["happiness"], atol=1e-6)
    blue, grey = np.array(EMOTION_COLORS["sadness"]), np.array(NEUTRAL)
    t = np.dot(c[2] - grey, blue - grey) / np.dot(blue - grey, blue - grey)
    assert 0.1 < t < 0.9


def test_unknown_emotions_get_distinct_colours_and_bad_shapes_fail():
    c = emotion_colors(["joy", "awe", "boredom"])
    assert len({tuple(np.round(x, 3)) for x in c}) == 3
    with pytest.raises(ValueError, match=r"expected moods of shape \(N, 7\)"):
        mood_colors(np.zeros((2, 3)), EMOTIONS)


def test_pack_rgba8_little_endian():
    packed = pack_rgba8(np.array([[1.0, 0.0, 0.5]]), np.array([1]))
    assert packed.dtype == np.uint32
    assert packed.view(np.uint8).tolist() == [255, 0, 128, 1]


def test_camera_round_trip_pan_and_zoom_about_cursor():
    cam = Camera(center=(2.0, -1.0), zoom=50.0)
    vp = (320, 200)
    w = np.array([[2.0, -1.0], [3.0, 0.5], [-4.0, 7.0]])
    s = cam.world_to_screen(w, vp)
    np.testing.assert_allclose(s[0], [160.0, 100.0])
    np.testing.assert_allclose(s[1], [210.0, 25.0])  # y up in the world is up on screen
    np.testing.assert_allclose(cam.screen_to_world(s, vp), w)
    before = cam.screen_to_world(np.array([40.0, 30.0]), vp)
    cam.zoom_at(1.7, (40.0, 30.0), vp)
    assert cam.zoom == pytest.approx(85.0)
    np.testing.assert_allclose(cam.screen_to_world(np.array([40.0, 30.0]), vp), before)
    anchor = cam.screen_to_world(np.array([100.0, 100.0]), vp)
    cam.pan_pixels(15.0, -5.0)  # a drag moves the world with the cursor
    np.testing.assert_allclose(cam.screen_to_world(np.array([115.0, 95.0]), vp), anchor)


def test_camera_fit_contains_box():
    cam = Camera()
    cam.fit(np.array([-3.0, 1.0]), np.array([5.0, 2.0]), (400, 300))
    s = cam.world_to_screen(np.array([[-3.0, 1.0], [5.0, 2.0]]), (400, 300))
    assert (s >= 0).all() and (s[:, 0] <= 400).all() and (s[:, 1] <= 300).all()
    assert s[1, 0] - s[0, 0] == pytest.approx(400 * 0.9)


def test_face_to_world_flips_y_and_scales():
    poses = np.array([[[10.0, 20.0], [12.0, 25.0]]])
    w = face_to_world(poses, np.array([[1.0, 1.0]]), np.array([[10.0, 20.0]]), 0.5)
    np.testing.assert_allclose(w, [[[1.0, 1.0], [2.0, -1.5]]])


def test_layout_anchors_at_face_box_centre_and_scales_to_spacing():
    face = template_face()
    positions = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    lay = make_layout(positions, np.repeat(face[None], 3, axis=0))
    centre = (face.min(axis=0) + face.max(axis=0)) / 2
    np.testing.assert_allclose(lay.anchors, np.repeat(centre[None], 3, axis=0), atol=1e-4)
    side = 2 * lay.half_extent.max() * lay.face_scale
    assert side == pytest.approx(0.8 * 2.0)  # 80 % of the nearest-neighbour distance
    lo, hi = lay.bounds(positions)
    assert (lo < positions.min(axis=0)).all() and (hi > positions.max(axis=0)).all()
    with pytest.raises(ValueError, match=r"expected poses of shape"):
        make_layout(positions, np.zeros((2, 68, 2)))


def test_contours_of_68_points():
    segs = contour_segments(68)
    assert segs.shape == (63, 2)
    assert segs.min() >= 0 and segs.max() == 67
    as_set = {tuple(s) for s in segs.tolist()}
    assert (41, 36) in as_set and (59, 48) in as_set and (67, 60) in as_set  # closed loops
    assert (16, 17) not in as_set and (30, 31) not in as_set  # separate contours
    table = primitive_table(68)
    assert table.shape == (68 + 63, 2) and (table[:68, 0] == table[:68, 1]).all()
    assert contour_segments(49).shape == (0, 2)  # other layouts: points only
    assert template_face().shape == (68, 2)


def test_png_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (7, 11, 3), dtype=np.uint8)
    path = write_png(tmp_path / "a.png", img)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    np.testing.assert_array_equal(read_png(path), img)
    rgba = rng.integers(0, 256, (3, 5, 4), dtype=np.uint8)
    (tmp_path / "b.png").write_bytes(encode_png(rgba))
    np.testing.assert_array_equal(read_png(tmp_path / "b.png"), rgba)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png"]  # no temp files
    with pytest.raises(ValueError, match=r"expected an image of shape"):
        encode_png(np.zeros((4, 4)))


def test_png_reader_handles_ffmpeg_filters(tmp_path):
    """A PNG written by ffmpeg with per-row prediction (Sub/Up/Average/Paeth) decodes."""
    import imageio_ffmpeg

    y, x = np.mgrid[0:24, 0:32]
    img = np.stack([x * 8, y * 10, (x * y) % 256], axis=-1).astype(np.uint8)
    path = tmp_path / "f.png"
    gen = imageio_ffmpeg.write_frames(
        str(path),
        (32, 24),
        codec="png",
        pix_fmt_out="rgb24",
        macro_block_size=1,
        ffmpeg_log_level="error",
        output_params=["-pred", "mixed", "-frames:v", "1", "-update", "1"],
    )
    gen.send(None)
    gen.send(img)
    gen.close()
    np.testing.assert_array_equal(read_png(path), img)


def test_bracket_resamples_ticks_to_video_frames():
    from sim.viewer.tracks import bracket

    times = np.array([0.0, 0.1, 0.2, 0.3])
    assert bracket(times, 0.0) == (0, 0.0)
    i, w = bracket(times, 0.15)
    assert i == 1 and w == pytest.approx(0.5)
    assert bracket(times, 0.3) == (3, 0.0)
    assert bracket(times, 9.0) == (3, 0.0)


def test_small_faces_keep_every_contour_in_fewer_segments():
    """Lines mode's reduced contours: fewer primitives, every contour still closed or
    joined where the full one is, the corners of eyes and lips kept."""
    from sim.viewer.contours import lod_segments
    from sim.viewer.renderer import line_indices

    full, lod = contour_segments(68), lod_segments(68)
    assert len(lod) == 39 < len(full) == 63
    assert set(np.unique(lod)) >= {0, 8, 16, 17, 21, 22, 26, 27, 30, 36, 39, 42, 45, 48, 54, 60, 64}
    assert {(36, 37), (41, 36), (59, 48), (66, 60)} <= set(map(tuple, lod.tolist()))
    np.testing.assert_array_equal(lod_segments(5), contour_segments(5))  # other layouts
    idx = line_indices(lod, 68, 3)
    assert idx.dtype == np.uint32 and idx.shape == (3 * 39 * 2,)
    offsets = idx.reshape(3, -1).astype(int) - lod.ravel()
    np.testing.assert_array_equal(offsets, np.repeat([[0], [68], [136]], 78, axis=1))
