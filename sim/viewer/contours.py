"""Which landmarks are joined by lines: the 68-point face contours.

The renderer draws every face from one primitive table: ``L`` points first, then the
contour segments, each primitive a screen-space quad of 6 vertices.
"""

from __future__ import annotations

import numpy as np

#: (first, last, closed) landmark runs of the 68-point iBUG/CK+ layout.
CONTOURS_68: tuple[tuple[str, int, int, bool], ...] = (
    ("jaw", 0, 16, False),
    ("right_brow", 17, 21, False),
    ("left_brow", 22, 26, False),
    ("nose_bridge", 27, 30, False),
    ("nostrils", 31, 35, False),
    ("right_eye", 36, 41, True),
    ("left_eye", 42, 47, True),
    ("outer_lips", 48, 59, True),
    ("inner_lips", 60, 67, True),
)


def contour_segments(n_landmarks: int) -> np.ndarray:
    """Line segments between landmarks.

    Returns
    -------
    ndarray, shape (S, 2), int32
        Landmark index pairs; 63 segments for 68 landmarks, none for other layouts
        (those are drawn as points only).
    """
    if n_landmarks != 68:
        return np.zeros((0, 2), np.int32)
    segs = []
    for _, first, last, closed in CONTOURS_68:
        idx = list(range(first, last + 1))
        segs += list(zip(idx[:-1], idx[1:], strict=True))
        if closed:
            segs.append((last, first))
    return np.asarray(segs, np.int32)


#: The contours of small faces (lines mode): every other jaw, brow and nostril point,
#: the nose bridge's ends, the lips through their corners and mid points, the eyes
#: whole (blinks). 39 segments instead of 63: llvmpipe's cost of a small face is its
#: number of line primitives, and at under 32 px the skipped points are within a pixel
#: of the lines that remain.
LOD_RUNS_68: tuple[tuple[int, ...], ...] = (
    (0, 2, 4, 6, 8, 10, 12, 14, 16),
    (17, 19, 21),
    (22, 24, 26),
    (27, 30),
    (31, 33, 35),
    (36, 37, 38, 39, 40, 41, 36),
    (42, 43, 44, 45, 46, 47, 42),
    (48, 49, 51, 53, 54, 55, 57, 59, 48),
    (60, 62, 64, 66, 60),
)


def lod_segments(n_landmarks: int) -> np.ndarray:
    """Line segments of a small face (``LOD_RUNS_68``; every segment for other layouts).

    Returns
    -------
    ndarray, shape (S, 2), int32
    """
    if n_landmarks != 68:
        return contour_segments(n_landmarks)
    segs = [pair for run in LOD_RUNS_68 for pair in zip(run[:-1], run[1:], strict=True)]
    return np.asarray(segs, np.int32)


def primitive_table(n_landmarks: int) -> np.ndarray:
    """Every primitive of one face: points ``(i, i)`` first, then segments ``(a, b)``.

    Returns
    -------
    ndarray, shape (L + S, 2), int32
    """
    points = np.repeat(np.arange(n_landmarks, dtype=np.int32)[:, None], 2, axis=1)
    return np.concatenate([points, contour_segments(n_landmarks)]).astype(np.int32)


def template_face() -> np.ndarray:
    """A plausible neutral 68-point face in DB coordinates (640x490 image, ~220 px tall).

    For previews, tests and benchmarks that need a face without a database.

    Returns
    -------
    ndarray, shape (68, 2), float32
    """
    cx = 320.0

    def arc(n, x0, x1, y_mid, bend):
        x = np.linspace(x0, x1, n)
        u = np.linspace(-1.0, 1.0, n)
        return np.stack([x, y_mid + bend * u**2], axis=1)

    def ellipse(n, c, rx, ry, start=np.pi):
        a = start + np.arange(n) * 2.0 * np.pi / n
        return np.stack([c[0] + rx * np.cos(a), c[1] - ry * np.sin(a)], axis=1)

    th = np.linspace(-0.12, np.pi + 0.12, 17)
    jaw = np.stack([cx - 112.0 * np.cos(th), 215.0 + 135.0 * np.sin(th)], axis=1)
    nose = np.stack([np.full(4, cx), np.linspace(190.0, 250.0, 4)], axis=1)
    nostrils = arc(5, cx - 22.0, cx + 22.0, 268.0, -6.0)
    parts = [
        jaw,
        arc(5, cx - 88.0, cx - 22.0, 160.0, 8.0),
        arc(5, cx + 22.0, cx + 88.0, 160.0, 8.0),
        nose,
        nostrils,
        ellipse(6, (cx - 52.0, 195.0), 20.0, 8.0),
        ellipse(6, (cx + 52.0, 195.0), 20.0, 8.0),
        ellipse(12, (cx, 305.0), 42.0, 16.0),
        ellipse(8, (cx, 305.0), 28.0, 5.0),
    ]
    return np.concatenate(parts).astype(np.float32)
