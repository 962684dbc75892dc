"""The poster's close-up strip: named characters drawn at least 120 px tall."""

from __future__ import annotations

import numpy as np
import pytest
from viewer_helpers import fake_tracks, ink_mask

from sim.viewer.offscreen import STRIP_CELL, STRIP_TOP, render_outputs
from sim.viewer.png import read_png

pytestmark = pytest.mark.gl


def test_named_characters_get_a_close_up_strip(ctx, tmp_path):
    t = fake_tracks(N=40)
    t["crowd"] = np.array(["", "", "", ""] + ["folk"] * 36)  # four named characters
    img = read_png(render_outputs(t, tmp_path, "p", "png")[0])
    strip = ink_mask(img[STRIP_TOP + 14 : STRIP_TOP + STRIP_CELL + 8])
    cols = np.nonzero(strip.any(axis=0))[0]
    rows = np.nonzero(strip.any(axis=1))[0]
    assert len(rows) and np.ptp(rows) >= 120  # faces >= 120 px tall
    gaps = np.diff(cols)
    assert (gaps > 4).sum() == 3  # four separate faces
    # without named characters (or without the crowd key) there is no strip
    del t["crowd"]
    plain = read_png(render_outputs(t, tmp_path / "b", "p", "png")[0])
    assert not np.array_equal(plain, img)
