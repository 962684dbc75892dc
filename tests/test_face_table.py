"""FaceTable's anchor column: an (R, N) view of face-major storage, read and written a
face at a time."""

from __future__ import annotations

import numpy as np

from sim.tables import FaceTable, anchors_of, set_anchors

REGIONS = ("brows", "eyes", "nose", "mouth", "jaw")


def test_anchors_are_read_and_written_a_face_at_a_time_through_the_region_view():
    f = FaceTable(6, 68, REGIONS)
    assert f.anchor.shape == (5, 6) and f.anchor.T.flags.c_contiguous  # face-major
    f.anchor[2] = 7  # a region's row of the view, as assembly sets the sources
    rows = np.array([4, 1])
    set_anchors(f.anchor, rows, np.array([[10, 11, 12, 13, 14], [20, 21, 22, 23, 24]], np.int32))
    assert f.anchor[:, 4].tolist() == [10, 11, 12, 13, 14]
    assert f.anchor[:, 1].tolist() == [20, 21, 22, 23, 24]
    assert f.anchor[:, 0].tolist() == [0, 0, 7, 0, 0]
    got = anchors_of(f.anchor, np.array([1, 0, 4]))
    assert got.shape == (5, 3) and got.dtype == np.int64
    assert np.array_equal(got, f.anchor[:, [1, 0, 4]])
