"""AUs and ARKit weights of a bake chunk: the rig export's numbers.

A chunk's own poses are solved with the rig export's steps: head motion off
(``remove_head``), ``aus.solve_aus`` from each face's neutral, OpenFace intensities and
presence with the lip gap, ARKit-52 weights. The solver gives a frame the same bits in
any batch, so a chunk cut anywhere gets exactly what ``crowdface run --export aus``
writes for its characters and ticks.
"""

from __future__ import annotations

import numpy as np

from sim.face.compose import remove_head
from sim.rig import arkit, aus

#: Baked rig curves: name -> (values per frame, dtype), ``aus.npz``'s arrays and types.
AU_FIELDS: dict[str, tuple[int, str]] = {
    "au_r": (len(aus.OPENFACE_AU_R), "float32"),
    "au_c": (len(aus.OPENFACE_AU_C), "uint8"),
    "arkit": (len(arkit.ARKIT_52), "float32"),
}


def column_names() -> dict[str, np.ndarray]:
    """Each curve array's column names, as ``aus.npz`` names them (``*_names``)."""
    from sim.rig.exports import aus_arrays

    empty = aus_arrays([])
    return {name: empty[f"{name}_names"] for name in AU_FIELDS}


def chunk_curves(
    poses: np.ndarray, head: np.ndarray, center: np.ndarray, neutral: np.ndarray
) -> dict[str, np.ndarray]:
    """The curves of one chunk.

    Parameters
    ----------
    poses : ndarray, shape (t, n, 68, 2)
        Composed poses (the baked landmarks at float32).
    head : ndarray, shape (t, n, 4)
        Their rigid head motion (the store's ``head``).
    center : ndarray, shape (n, 2)
        Each face's ``head_center``.
    neutral : ndarray, shape (n, 68, 2)
        Each face's neutral (``schedule/face_neutral``).

    Returns
    -------
    dict of ndarray, shape (t, n, D)
        ``au_r`` float32 0-5, ``au_c`` uint8 0/1, ``arkit`` float32 0-1 (``AU_FIELDS``).
    """
    aligned = remove_head(poses, head, center).transpose(1, 0, 2, 3)  # (n, t, 68, 2)
    neutral = np.asarray(neutral, dtype=np.float64)
    w = aus.solve_aus(aligned, neutral)
    r, c = aus.openface_aus(w, aus.lip_gap(aligned, neutral))
    out = {"au_r": r, "au_c": c, "arkit": arkit.arkit_weights(w)}
    return {k: np.ascontiguousarray(v.transpose(1, 0, 2), AU_FIELDS[k][1]) for k, v in out.items()}
