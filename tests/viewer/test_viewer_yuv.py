"""The video's yuv420p frames come from a shader: they decode back to the RGB frame."""

from __future__ import annotations

import numpy as np
import pytest
from viewer_helpers import fake_tracks

from sim.viewer.offscreen import Canvas, _CrowdView
from sim.viewer.tracks import read_tracks

pytestmark = pytest.mark.gl


def _to_rgb(data: bytes, w: int, h: int) -> np.ndarray:
    """BT.709 limited-range yuv420p -> RGB floats in [0, 1] (chroma upsampled 2x2)."""
    b = np.frombuffer(data, np.uint8).astype(np.float64)
    y = b[: w * h].reshape(h, w)
    u = b[w * h : w * h * 5 // 4].reshape(h // 2, w // 2).repeat(2, 0).repeat(2, 1)
    v = b[w * h * 5 // 4 :].reshape(h // 2, w // 2).repeat(2, 0).repeat(2, 1)
    yy, cb, cr = (y - 16) / 219, (u - 128) / 224, (v - 128) / 224
    r = yy + 1.5748 * cr
    g = yy - 0.1873 * cb - 0.4681 * cr
    bl = yy + 1.8556 * cb
    return np.stack([r, g, bl], axis=-1)


def _blocks(a: np.ndarray) -> np.ndarray:
    h, w = a.shape[:2]
    return a.reshape(h // 2, 2, w // 2, 2, 3).mean(axis=(1, 3))


def test_yuv_frame_decodes_to_the_rgb_frame(ctx):
    t = read_tracks(fake_tracks())
    size = (320, 180)
    canvas = Canvas(ctx, size)
    view = _CrowdView(t, size)
    rgb = view.render(canvas, t["poses"][10], t["moods"][10], 1.0, "x").astype(np.float64) / 255
    data = view.render(canvas, t["poses"][10], t["moods"][10], 1.0, "x", yuv=True)
    assert len(data) == 320 * 180 * 3 // 2
    back = _to_rgb(data, *size)
    # luma is exact to rounding; chroma is shared by 2x2 blocks, so compare block means
    diff = np.abs(_blocks(back) - _blocks(rgb))
    assert diff.mean() < 0.01 and diff.max() < 0.12
    canvas.release()
