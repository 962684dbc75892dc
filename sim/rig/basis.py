"""The action-unit landmark basis, retargeted to a face's own neutral.

The fields come from the built-in database's generator (``sim.data.face_model``): its
FACS action-unit displacement fields (and its blink, AU45) are evaluated on the face's
own neutral, so whatever the generator's authors change there flows into the solver.
Retargeting: the neutral is mapped into the generator's *face units* by the
similarity that best fits the generator's mean face onto it; the fields are evaluated
there and mapped back with that similarity's rotation and scale.

Each AU with a sided ARKit shape is split into the subject's right and left halves
(``face_model.side_weights``: they add up to the bilateral field), so one-sided
expressions and ARKit's Left/Right shapes come out of one fit. "Left" is the
subject's left, image right, as in ARKit and FACS. AU1, AU23, AU25 and AU26 keep one
column (``BILATERAL_ONLY``): ARKit has one shape for AU1 (browInnerUp) and AU26
(jawOpen) and none for AU23 and AU25, and OpenFace scores every AU on both sides
together. A half of the lip tightener is also hard to tell from the other AUs of its
side (its corner drawn in cancels a corner puller's or stretcher's), so sided AU23
columns fitted tracker jitter as AU23 (built-in database seed 3: r 0.888; one column:
0.941).
"""

from __future__ import annotations

from functools import cache

import numpy as np

from sim.data import face_model as fm
from sim.data.procrustes import fit_similarity, to_complex, to_real

#: Action units the basis has a field for (the generator's, plus the blink AU45).
BASIS_AUS: tuple[int, ...] = (*fm.AU_CODES, 45)
#: Units fitted as one column for both sides (side "B"; see the module docstring).
BILATERAL_ONLY: frozenset[int] = frozenset({1, 23, 25, 26})
#: Basis columns: (AU, side) with side "R" (subject's right = image left), "L", or "B".
COLUMNS: tuple[tuple[int, str], ...] = tuple(
    (au, side) for au in BASIS_AUS for side in (("B",) if au in BILATERAL_ONLY else ("R", "L"))
)
K = len(COLUMNS)
COLUMN_INDEX: dict[tuple[int, str], int] = {c: i for i, c in enumerate(COLUMNS)}


@cache
def mean_face() -> np.ndarray:
    """The generator's mean neutral face in face units, shape (68, 2)."""
    face = fm.neutral_face(fm.default_params()[None])[0]
    face.setflags(write=False)
    return face


def to_face_units(neutral: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Map neutrals into the generator's face units.

    Parameters
    ----------
    neutral : ndarray, shape (n, 68, 2)

    Returns
    -------
    faces : ndarray, shape (n, 68, 2)
        The neutrals in face units (x centred on the nose, y down, about 1 tall).
    c : ndarray, shape (n,), complex
        Rotation and scale from face units to the neutral's frame (``x = c z + t``).
    """
    # face units -> neutral frame, one face at a time: a batched fit rounds differently
    # (BLAS), and a face's basis must not depend on the faces beside it
    fits = [fit_similarity(mean_face(), face) for face in np.asarray(neutral)]
    c = np.array([f.c for f in fits], dtype=complex)
    t = np.array([f.t for f in fits], dtype=complex)
    z = (to_complex(neutral) - t[:, None]) / c[:, None]
    return to_real(z), c


def au_basis(neutral: np.ndarray) -> np.ndarray:
    """The AU displacement basis of each neutral, at full intensity (FACS E).

    Parameters
    ----------
    neutral : ndarray, shape (..., 68, 2)
        Neutral faces in any frame (pixels, or the prepared common face frame).

    Returns
    -------
    ndarray, shape (..., K, 68, 2), float64
        Column ``COLUMN_INDEX[(au, side)]``: the landmark displacement of that AU on
        that side, in the neutral's own frame and size.
    """
    neutral = np.asarray(neutral, dtype=np.float64)
    if neutral.shape[-2:] != (68, 2):
        raise ValueError(f"expected neutrals of shape (..., 68, 2), got {neutral.shape}")
    lead = neutral.shape[:-2]
    flat = neutral.reshape(-1, 68, 2)
    n = flat.shape[0]
    faces, c = to_face_units(flat)
    fields = fm.au_fields(faces)  # (n, A, 68, 2), face units
    closed = fm.blink(faces.copy(), np.ones(n))  # (n, 68, 2): fm.blink treats n as frames
    bilateral = np.concatenate([fields, (closed - faces)[:, None]], axis=1)  # (n, A+1, 68, 2)
    right = fm.side_weights(faces, -np.ones(n))  # subject's right = image left
    left = 1.0 - right
    out = np.empty((n, K, 68, 2))
    for j, (au, side) in enumerate(COLUMNS):
        f = bilateral[:, BASIS_AUS.index(au)]
        w = {"B": 1.0, "R": right[..., None], "L": left[..., None]}[side]
        out[:, j] = f * w
    z = to_complex(out) * c[:, None, None]  # rotate and scale into the neutral's frame
    return to_real(z).reshape(*lead, K, 68, 2)
