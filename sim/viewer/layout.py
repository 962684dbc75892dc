"""Where and how big each face is drawn, from character positions and poses."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A face's larger side takes this fraction of the distance to its nearest neighbour.
FILL = 0.8


@dataclass(frozen=True)
class Layout:
    """Placement of N faces.

    Attributes
    ----------
    anchors : ndarray, shape (N, 2), float32
        Face pixel drawn at the character's position (the centre of its face box).
    face_scale : float
        World units per face pixel (one for the whole crowd).
    half_extent : ndarray, shape (2,), float64
        Half width and height of the largest face box, face pixels.
    degenerate : bool
        The poses had no extent (not written yet): sizes are placeholders.
    """

    anchors: np.ndarray
    face_scale: float
    half_extent: np.ndarray
    degenerate: bool = False

    def bounds(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World box ``(lo, hi)`` holding every face at ``positions`` (N, 2)."""
        p = np.asarray(positions, np.float64).reshape(-1, 2)
        r = self.half_extent * self.face_scale
        if len(p) == 0:
            return -r, r
        return p.min(axis=0) - r, p.max(axis=0) + r

    def face_px(self, zoom: float) -> float:
        """On-screen height (pixels) of the largest face at camera ``zoom`` (px per unit)."""
        return 2.0 * float(self.half_extent[1]) * zoom * self.face_scale


def make_layout(positions: np.ndarray, poses: np.ndarray) -> Layout:
    """Anchor each face at the centre of its box; size faces to their spacing.

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        World positions.
    poses : array_like, shape (N, L, 2) or (T, N, L, 2)
        Face pixels; with T frames, the box spans them all (steady anchors in a video).
    """
    p = np.asarray(positions, np.float64).reshape(-1, 2)
    q = np.asarray(poses, np.float32)
    if q.ndim == 3:
        q = q[None]
    if q.ndim != 4 or q.shape[1] != len(p) or q.shape[3] != 2:
        raise ValueError(
            f"expected poses of shape (N, L, 2) or (T, N, L, 2) with N = {len(p)}, got {q.shape}"
        )
    if q.shape[2] == 0 or len(p) == 0:
        return Layout(
            np.zeros((len(p), 2), np.float32), 1.0 / 300.0, np.array([150.0, 150.0]), True
        )
    lo = np.nanmin(q, axis=(0, 2))
    hi = np.nanmax(q, axis=(0, 2))
    anchors = np.nan_to_num((lo + hi) / 2.0).astype(np.float32)
    size = np.nan_to_num(np.nanmax(hi - lo, axis=0))
    half = np.maximum(size / 2.0, 1.0)
    spacing = _spacing(p)
    return Layout(
        anchors,
        float(FILL * spacing / (2.0 * half.max())),
        half.astype(np.float64),
        bool(size.max() < 1.0),
    )


def _spacing(p: np.ndarray) -> float:
    """Median nearest-neighbour distance (1 world unit for fewer than two faces)."""
    if len(p) < 2:
        return 1.0
    from scipy.spatial import cKDTree

    d, _ = cKDTree(p).query(p, k=2)
    d = d[:, 1][d[:, 1] > 1e-9]
    return float(np.median(d)) if len(d) else 1.0
