"""Per-region lags: one clip played with its facial regions a few frames apart.

Faces that take the same clip in one tick (a burst, or two faces sharing a bank
variant) differ by their latency and time warp only, and two faces whose start delay
and speed nearly cancel move alike. A *lag pattern* delays each region's playback of
a clip by a few whole frames (each region holds its first frame meanwhile, and those
that finish first hold their last), so the k-th face to share a clip in a tick plays
it with the k-th pattern: the same expression, with the mouth, brows and eyes moving
at their own moments, as they do in real faces. Deriving a lagged clip is a gather of
the stored clip's frames (no synthesis), and the ends are unchanged: a lagged clip
starts at its clip's first pose and ends at its last, on the same end nodes.
"""

from __future__ import annotations

import numpy as np


def lag_patterns(
    n_patterns: int, n_regions: int, max_lag: int, rng: np.random.Generator
) -> np.ndarray:
    """(n_patterns, n_regions) int64 lags in frames, ``0 .. max_lag``.

    Pattern 0 is no lag (the clip as made). In every other pattern the least lagged
    region starts at once (a common delay is the face's latency, not a lag) and at
    least one region starts ``max_lag`` frames after it, so patterns differ by whole
    frames where it shows. Drawn from ``rng`` (the caller hands its own stream).
    """
    if n_patterns < 1 or n_regions < 1 or max_lag < 0:
        raise ValueError(
            f"expected n_patterns >= 1, n_regions >= 1, max_lag >= 0; "
            f"got {n_patterns}, {n_regions}, {max_lag}"
        )
    out = np.zeros((n_patterns, n_regions), np.int64)
    if max_lag == 0 or n_regions == 1 or n_patterns == 1:
        return out
    lags = rng.integers(0, max_lag + 1, size=(n_patterns - 1, n_regions))
    lags -= lags.min(axis=1, keepdims=True)
    # a pattern whose regions all drew the same lag gets one region at max_lag
    flat = lags.max(axis=1) == 0
    lags[flat, rng.integers(0, n_regions, size=int(flat.sum()))] = max_lag
    out[1:] = lags
    return out


def lagged_index(n_frames: int, region_of: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """Source frame of every (frame, landmark) of a lagged clip, (n_frames + max lag, L).

    Parameters
    ----------
    n_frames : int
        Frames of the clip (>= 1).
    region_of : ndarray, shape (L,), int
        Region of each landmark; -1 for landmarks outside every region (never lagged).
    lags : ndarray, shape (R,), int
        The pattern: frames each region starts late.
    """
    lag = np.where(region_of >= 0, lags[np.maximum(region_of, 0)], 0)  # (L,)
    t = np.arange(n_frames + int(lags.max(initial=0)))[:, None]
    return np.clip(t - lag[None, :], 0, n_frames - 1)


def lag_clip(frames: np.ndarray, region_of: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """``frames`` (T, L, 2) with each region's playback ``lags`` frames late.

    Returns a new (T + max(lags), L, 2) array of the same dtype: frame 0 is
    ``frames[0]`` and the last frame is ``frames[-1]``, exactly.
    """
    idx = lagged_index(frames.shape[0], region_of, lags)
    return frames[idx, np.arange(frames.shape[1])[None, :]]
