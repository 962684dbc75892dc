"""The one rule that turns a face's few numbers into landmarks (DESIGN.md).

``pose = head o [neutral + retarget @ (displacement * amplitude) + blink + eyes]``

Vectorised over characters; the viewer's shader (issue 15) and bake workers must
reproduce it. Landmarks follow the iBUG 68-point layout; with another landmark count
blink and eye motion are left out (their landmarks are unknown).
"""

from __future__ import annotations

import numpy as np

from sim.data.face_model import EYE_LOWER, EYE_UPPER

EYES = np.arange(36, 48)
#: How far the lids and eye corners follow the gaze (fraction of the gaze shift).
_GAZE_FOLLOW = np.array([0.3, 1.0, 1.0, 0.3, 0.6, 0.6] * 2, np.float32)  # 36..47


def compose(
    neutral: np.ndarray,
    retarget: np.ndarray,
    regions: tuple[np.ndarray | slice, ...],
    displacement: np.ndarray,
    amplitude: np.ndarray,
    blink: np.ndarray,
    gaze: np.ndarray,
    head: np.ndarray,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Compose landmark poses.

    Parameters
    ----------
    neutral : ndarray, shape (N, L, 2)
        Each character's own neutral face (pixels of the mean-face frame).
    retarget : ndarray, shape (N, R, 2, 2)
        Per-region displacement map of each identity (``identity.retarget_maps``).
    regions : R landmark index arrays (or slices) covering every landmark once.
    displacement : ndarray, shape (N, L, 2)
        Synthesised expression on the mean face minus the mean neutral.
    amplitude : ndarray, shape (N,)
        Expression strength (1 = as synthesised).
    blink : ndarray, shape (N,)
        Eyelid closure, 0 open .. 1 shut.
    gaze : ndarray, shape (N, 2)
        Eye-region shift in interocular distances (x right, y down).
    head : ndarray, shape (N, 4)
        Rigid head motion about the neutral's centre: roll (radians), log scale,
        translation x, y (pixels).
    out : ndarray, shape (N, L, 2), optional
        Where to write.

    Returns
    -------
    ndarray, shape (N, L, 2), float32
    """
    d = displacement * amplitude[:, None, None].astype(np.float32)
    face = np.empty_like(d)
    for r, idx in enumerate(regions):
        # the 2x2 map written out: numpy's batched matmul is slow on tiny matrices
        m = retarget[:, r]  # (N, 2, 2)
        dx, dy = d[:, idx, 0], d[:, idx, 1]
        face[:, idx, 0] = m[:, 0, 0:1] * dx + m[:, 0, 1:2] * dy
        face[:, idx, 1] = m[:, 1, 0:1] * dx + m[:, 1, 1:2] * dy
    face += neutral
    if face.shape[1] == 68:
        iod = np.linalg.norm(neutral[:, 45] - neutral[:, 36], axis=1)  # (N,)
        face[:, EYES] += (gaze * iod[:, None])[:, None, :] * _GAZE_FOLLOW[None, :, None]
        # the upper lid travels to near the lower lid, which rises a little
        up, lo = face[:, EYE_UPPER, 1], face[:, EYE_LOWER, 1]
        b = blink[:, None].astype(np.float32)
        gap = lo - up
        face[:, EYE_UPPER, 1] = up + b * 0.85 * gap
        face[:, EYE_LOWER, 1] = lo - b * 0.1 * gap
    centre = neutral.mean(1, keepdims=True)  # (N, 1, 2)
    c = np.cos(head[:, 0]) * np.exp(head[:, 1])
    s = np.sin(head[:, 0]) * np.exp(head[:, 1])
    rel = face - centre
    if out is None:
        out = np.empty_like(face, dtype=np.float32)
    out[..., 0] = (
        c[:, None] * rel[..., 0] - s[:, None] * rel[..., 1] + centre[..., 0] + head[:, 2:3]
    )
    out[..., 1] = (
        s[:, None] * rel[..., 0] + c[:, None] * rel[..., 1] + centre[..., 1] + head[:, 3:4]
    )
    return out


def remove_head(poses: np.ndarray, head: np.ndarray, center: np.ndarray) -> np.ndarray:
    """Take the rigid head motion off composed poses (the inverse of ``compose``'s last step).

    Parameters
    ----------
    poses : ndarray, shape (..., N, L, 2)
    head : ndarray, shape (..., N, 4)
        As recorded (``tracks.npz`` key ``head``).
    center : ndarray, shape (N, 2)
        Each face's centre (``head_center``).

    Returns
    -------
    ndarray, shape (..., N, L, 2), float32
    """
    p = np.asarray(poses, np.float64)
    h = np.asarray(head, np.float64)
    c = np.asarray(center, np.float64)[..., None, :]
    rel = p - c - h[..., None, 2:4]
    k = np.exp(-h[..., 1])[..., None]
    cos, sin = np.cos(h[..., 0])[..., None], np.sin(h[..., 0])[..., None]
    x = (cos * rel[..., 0] + sin * rel[..., 1]) * k
    y = (-sin * rel[..., 0] + cos * rel[..., 1]) * k
    return (np.stack([x, y], -1) + c).astype(np.float32)


#: Expression amplitude ``clip(FLOOR + SLOPE * mood, FLOOR, CEIL) * gain``: a weak
#: mood still shows a readable expression (0.6 of it; 0.4 read as a twitch and left
#: weakly moved faces alike), a strong one a little more than the database's.
AMP_FLOOR = 0.6
AMP_SLOPE = 0.55
AMP_CEIL = 1.15
#: Rows of mood ``amplitude_from_mood`` reduces per block (16384 x 7 float32: 460 kB).
_MAX_BLOCK = 16384


def amplitude_from_mood(
    mood: np.ndarray, gain: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
    """Expression amplitude from the dominant mood value (N, E) -> (N,).

    A mood of 0.3 shows about 0.77 of the synthesised expression, 0.9 about 1.1; each
    character's ``gain`` (N,) (how expressive it is) scales that. ``out`` (N,) float32:
    where to write (the same values, no temporaries; needs float32 ``mood`` and ``gain``).
    """
    if out is not None and mood.shape[1] and mood.dtype == gain.dtype == np.float32:
        # max over emotions, a column at a time (fast on (N, 7) rows; the same values
        # as max(axis=1)), a block of rows at a time: the block's strided columns stay
        # in cache, where each column of the whole crowd was a pass over all of mood
        for s in range(0, len(mood), _MAX_BLOCK):
            m, o = mood[s : s + _MAX_BLOCK], out[s : s + _MAX_BLOCK]
            np.copyto(o, m[:, 0])
            for j in range(1, mood.shape[1]):
                np.maximum(o, m[:, j], out=o)
        out *= AMP_SLOPE
        out += AMP_FLOOR
        # np.clip's values (NaN too) without its wrapper's cost
        np.maximum(out, AMP_FLOOR, out=out)
        np.minimum(out, AMP_CEIL, out=out)
        out *= gain
        return out
    m = mood.max(axis=1) if mood.shape[1] else np.zeros(len(mood), np.float32)
    res = (np.clip(AMP_FLOOR + AMP_SLOPE * m, AMP_FLOOR, AMP_CEIL) * gain).astype(np.float32)
    if out is not None:
        out[:] = res
        return out
    return res
