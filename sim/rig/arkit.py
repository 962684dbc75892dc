"""ARKit's 52 blendshape weights from FACS action units, by a table.

Names and order: Apple's ``ARFaceAnchor.BlendShapeLocation`` documentation (grouped
left eye, right eye, mouth and jaw, eyebrows, cheeks, nose, tongue). "Left" is the
subject's left, as in ARKit.

The table follows Melinda Ozel's "ARKit to FACS: Blendshape Cheat Sheet"
(melindaozel.com/arkit-to-facs-cheat-sheet), which pairs each ARKit shape with the
FACS unit(s) it performs: browInnerUp = AU1, browOuterUp = AU2, browDown = AU4,
eyeWide = AU5, cheekSquint = AU6, eyeSquint = AU7 (lid tightener), eyeBlink = AU45,
noseSneer = AU9, mouthUpperUp = AU10, mouthSmile = AU12, mouthDimple = AU14,
mouthFrown = AU15, mouthLowerDown = AU16, mouthShrugLower = AU17, mouthStretch =
AU20, mouthPress = AU24 (AU23, the lip tightener, has no shape, as in the table),
jawOpen = AU26/27. Shapes with no unit the
solver measures (eye gaze, jawForward/Left/Right, mouthFunnel/Pucker/Roll, cheekPuff,
tongueOut, ...) stay 0. AU25 (lips part without the jaw) has no ARKit shape: ARKit
exports leave it out (OpenFace's AU25_r carries it). Weights are
``min(1, sum(gain * AU))`` on the 0-1 AU scale.
"""

from __future__ import annotations

import numpy as np

from sim.rig import basis as rb

#: Apple's 52 blendshape names, in the documentation's order.
ARKIT_52: tuple[str, ...] = (
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft",
    "eyeSquintLeft", "eyeWideLeft",
    "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight",
    "eyeSquintRight", "eyeWideRight",
    "jawForward", "jawLeft", "jawRight", "jawOpen",
    "mouthClose", "mouthFunnel", "mouthPucker", "mouthLeft", "mouthRight",
    "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper",
    "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight",
    "mouthUpperUpLeft", "mouthUpperUpRight",
    "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
    "cheekPuff", "cheekSquintLeft", "cheekSquintRight",
    "noseSneerLeft", "noseSneerRight",
    "tongueOut",
)  # fmt: skip
ARKIT_INDEX: dict[str, int] = {n: i for i, n in enumerate(ARKIT_52)}

# (ARKit shape without side, AU, gain); sided shapes take the AU of their own side.
_SIDED: tuple[tuple[str, int, float], ...] = (
    ("eyeBlink", 45, 1.0),
    ("eyeSquint", 7, 1.0),
    ("eyeWide", 5, 1.0),
    ("mouthSmile", 12, 1.0),
    ("mouthFrown", 15, 1.0),
    ("mouthDimple", 14, 1.0),
    ("mouthStretch", 20, 1.0),
    ("mouthPress", 24, 1.0),
    ("mouthLowerDown", 16, 1.0),
    ("browDown", 4, 1.0),
    ("browOuterUp", 2, 1.0),
    ("cheekSquint", 6, 1.0),
    ("noseSneer", 9, 1.0),
    ("mouthUpperUp", 10, 1.0),
)
# (ARKit shape, [(AU, side, gain)]) for shapes of both sides or the midline.
_MIDLINE: tuple[tuple[str, tuple[tuple[int, str, float], ...]], ...] = (
    ("jawOpen", ((26, "B", 1.0),)),
    ("browInnerUp", ((1, "B", 1.0),)),
)


def _table() -> np.ndarray:
    """The (K, 52) matrix from basis columns to blendshape weights."""
    m = np.zeros((rb.K, len(ARKIT_52)))
    for shape, au, gain in _SIDED:
        m[rb.COLUMN_INDEX[(au, "L")], ARKIT_INDEX[shape + "Left"]] = gain
        m[rb.COLUMN_INDEX[(au, "R")], ARKIT_INDEX[shape + "Right"]] = gain
    for shape, terms in _MIDLINE:
        for au, side, gain in terms:
            m[rb.COLUMN_INDEX[(au, side)], ARKIT_INDEX[shape]] = gain
    return m


TABLE = _table()


def arkit_weights(weights: np.ndarray) -> np.ndarray:
    """Blendshape weights from sided AU weights.

    Parameters
    ----------
    weights : ndarray, shape (..., K)
        Solver output (``aus.solve_aus``), 1.0 = full intensity.

    Returns
    -------
    ndarray, shape (..., 52), float32
        Weights in [0, 1], in ``ARKIT_52`` order.
    """
    w = np.asarray(weights, dtype=np.float64)
    if w.shape[-1:] != (rb.K,):
        raise ValueError(f"expected AU weights of shape (..., {rb.K}), got {w.shape}")
    return np.clip(w @ TABLE, 0.0, 1.0).astype(np.float32)
