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
    rate: np.ndarray | None = None,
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
    rate : ndarray, shape (n,), optional
        Each face's playback speed (issue 11's time warp); poses between frames are
        interpolated. A negative cursor is a reaction latency: the first frame shows.

    Returns
    -------
    pose : ndarray, shape (k, L, 2), float32
    done : ndarray, shape (k,), bool
        The face showed its clip's last frame.
    """
    cid = clip_id[rows]
    cursor[rows] += step if rate is None else step * rate[rows]
    at = cursor[rows]
    last = clip_lengths[cid].astype(np.int64) - 1
    cur = np.clip(at, 0.0, last.astype(np.float32))
    frame = cur.astype(np.int64)
    base = clip_offsets[cid] + frame
    pose = frames[base]
    if rate is not None:
        # time-warped faces fall between frames: interpolate, so no two warps show
        # the same poses
        nxt = frames[base + (frame < last)]
        pose += (nxt - pose) * (cur - frame)[:, None, None]
    fresh = at < BLEND_FRAMES
    if fresh.any():
        w = np.minimum(1.0 - at[fresh] / BLEND_FRAMES, 1.0)
        pose[fresh] += offset[rows[fresh]] * w[:, None, None]
    return pose, frame >= last
