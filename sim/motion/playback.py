"""Clip playback as a pure function: the one rule that turns clip cursors into poses.

``systems/playback.py`` (the live world) and the bake's face pass (``sim/bake/face.py``)
both call ``play_clips``, so a baked face is bit-identical to the face a run records.
"""

from __future__ import annotations

import numpy as np

#: Frames over which a clip's start blends from the face's pose (no jumps).
BLEND_FRAMES = 6.0


def play_clips(
    frames: np.ndarray,
    clip_offsets: np.ndarray,
    clip_lengths: np.ndarray,
    clip_id: np.ndarray,
    cursor: np.ndarray,
    offset: np.ndarray,
    rows: np.ndarray,
    step: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Advance the cursors of faces ``rows`` by ``step`` frames; return their poses.

    Parameters
    ----------
    frames : ndarray, shape (F, L, 2), float32
        Every clip's frames, back to back.
    clip_offsets, clip_lengths : ndarray, shape (C,)
        First frame and length of each clip id in ``frames``.
    clip_id : ndarray, shape (n,), int
        Clip each face plays.
    cursor : ndarray, shape (n,), float32
        Frames into the clip; advanced in place for ``rows``.
    offset : ndarray, shape (n, L, 2), float32
        Pose at the clip's start minus its first frame, faded out over ``BLEND_FRAMES``.
    rows : ndarray, shape (k,), int
        The playing faces.
    step : float
        Clip frames per tick (clip fps * dt).

    Returns
    -------
    pose : ndarray, shape (k, L, 2), float32
    done : ndarray, shape (k,), bool
        The face showed its clip's last frame.
    """
    cid = clip_id[rows]
    cursor[rows] += step
    at = cursor[rows]
    last = clip_lengths[cid].astype(np.int64) - 1
    frame = np.minimum(at.astype(np.int64), last)
    pose = frames[clip_offsets[cid] + frame]
    fresh = at < BLEND_FRAMES
    if fresh.any():
        w = 1.0 - at[fresh] / BLEND_FRAMES
        pose[fresh] += offset[rows[fresh]] * w[:, None, None]
    return pose, frame >= last
