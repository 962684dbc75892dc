"""The bitmap-font overlay: glyphs land pixel-exact, one draw call per flush."""

from __future__ import annotations

import numpy as np
import pytest

from sim.viewer.font5x7 import BLOCK, CELL_H, CELL_W, atlas
from sim.viewer.offscreen import Canvas
from sim.viewer.text import text_size

pytestmark = pytest.mark.gl


def test_atlas_glyphs():
    a = atlas()
    assert a.shape == (CELL_H, 128 * CELL_W)
    glyph_a = a[:7, ord("A") * CELL_W : ord("A") * CELL_W + 5] > 0
    assert glyph_a.astype(int).tolist()[4] == [1, 1, 1, 1, 1]  # the bar of the A
    assert glyph_a[0].tolist() == [False, True, True, True, False]
    assert not a[:, ord(" ") * CELL_W : (ord(" ") + 1) * CELL_W].any()
    assert a[7:9, ord("p") * CELL_W].all()  # descender below the baseline
    assert (a[:, BLOCK * CELL_W : (BLOCK + 1) * CELL_W] == 255).all()
    assert text_size("ab\ncde", 2) == (3 * CELL_W * 2, 2 * CELL_H * 2)


def test_text_and_boxes_render_pixel_exact_in_one_call(ctx):
    canvas = Canvas(ctx, (64, 32))
    canvas.begin()
    canvas.text.text("AH", 3, 2, (1.0, 1.0, 1.0, 1.0), scale=2)
    canvas.text.box(40, 20, 10, 6, (1.0, 0.0, 0.0, 1.0))
    canvas.text.flush((64, 32))
    assert canvas.text.draw_calls == 1
    img = canvas.read()
    white = (img == 255).all(axis=-1)
    glyph = atlas()[:CELL_H, ord("A") * CELL_W : (ord("A") + 1) * CELL_W] > 0
    np.testing.assert_array_equal(white[2 : 2 + 2 * CELL_H : 2, 3 : 3 + 2 * CELL_W : 2], glyph)
    np.testing.assert_array_equal(white[3 : 3 + 2 * CELL_H : 2, 4 : 4 + 2 * CELL_W : 2], glyph)
    red = (img[..., 0] == 255) & (img[..., 1] < 30)
    assert red[20:26, 40:50].all() and red.sum() == 60
    canvas.release()
