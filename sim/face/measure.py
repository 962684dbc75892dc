"""Measures of neutral faces in interocular distances (IOD), shared by tests and benches.

IOD is the distance between the outer eye corners (iBUG 36 and 45). Faces are
(..., 68, 2) arrays, image pixels or face units, y down.
"""

from __future__ import annotations

import numpy as np

from sim.data.face_model import MIRROR
from sim.data.procrustes import apply_similarity, fit_similarity

BROWS = np.arange(17, 27)
EYE_CORNERS = np.array([36, 39, 42, 45])


def iod(faces: np.ndarray) -> np.ndarray:
    """Outer-eye-corner distance, shape (...,)."""
    f = np.asarray(faces, dtype=np.float64)
    return np.linalg.norm(f[..., 36, :] - f[..., 45, :], axis=-1)


def aligned_rms(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """RMS landmark distance after the best similarity of ``a`` onto ``b``, in IOD of ``b``.

    Parameters
    ----------
    a, b : ndarray, shape (..., 68, 2)

    Returns
    -------
    ndarray, shape (...,)
    """
    fitted = apply_similarity(fit_similarity(a, b), a)
    d = np.sqrt(((fitted - np.asarray(b, dtype=np.float64)) ** 2).sum(-1).mean(-1))
    return d / iod(b)


def mirror_asymmetry(faces: np.ndarray) -> np.ndarray:
    """Departure from mirror symmetry, shape (...,), IOD.

    The face is mirrored (x negated, landmarks relabelled left <-> right), aligned back
    onto itself by a similarity, and the RMS residual is reported (the measure the
    issue's real-track figures use: 0.037-0.055 on OpenFace/py-feat neutrals).
    """
    f = np.asarray(faces, dtype=np.float64)
    mirrored = f[..., MIRROR, :] * np.array([-1.0, 1.0])
    return aligned_rms(mirrored, f)


def pairwise_spread(faces: np.ndarray) -> float:
    """Mean similarity-aligned RMS over all pairs of (n, 68, 2) faces, IOD."""
    f = np.asarray(faces, dtype=np.float64)
    i, j = np.triu_indices(len(f), 1)
    return float(aligned_rms(f[i], f[j]).mean())


def brow_height(faces: np.ndarray) -> np.ndarray:
    """Height of the highest brow point above the eye-corner line, shape (...,), IOD.

    The face is levelled first (the line through the outer eye corners made horizontal).
    """
    f = np.asarray(faces, dtype=np.float64)
    axis = f[..., 45, :] - f[..., 36, :]
    ang = np.arctan2(axis[..., 1], axis[..., 0])[..., None]
    c, s = np.cos(-ang), np.sin(-ang)
    y = s * f[..., 0] + c * f[..., 1]  # levelled y, (..., 68)
    return (y[..., EYE_CORNERS].mean(-1) - y[..., BROWS].min(-1)) / iod(f)
