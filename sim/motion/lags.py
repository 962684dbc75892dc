"""Per-region lags: one clip played with its facial regions starting a few frames apart.

Faces that take the same clip in one tick (a burst, or two faces sharing a bank
variant) differ by their latency and time warp only, and two faces whose start delay
and speed nearly cancel move alike. A *lag pattern* starts each region of a clip a
few frames late (it holds its first pose meanwhile) and lets it catch up, so that
every region still reaches its end pose on the clip's last frame: region peaks stay
together (paper sec. 5, step 3) and the clip keeps its length, so what the crowd does
and when (clip ends, chains, returns) is unchanged; only how each face moves is its
own. The k-th face to share a clip in a tick plays it with the k-th pattern: the same
expression, with the mouth, brows and eyes setting off at their own moments, as in
real faces. A lagged clip is an interpolation of the stored clip's frames (no
synthesis) with both ends exactly the clip's. ``SynthesisSystem`` gives an action clip
other peaks of its label first (``Synthesizer.repeak``): together they are the
*versions* of a clip that faces sharing it in one tick play.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np


def lag_patterns(
    n_patterns: int, n_regions: int, max_lag: int, rng: np.random.Generator
) -> np.ndarray:
    """(n_patterns, n_regions) int64 lags in frames, ``0 .. max_lag``.

    Pattern 0 is no lag (the clip as made). In every other pattern the least lagged
    region starts at once (a common delay is the face's latency, not a lag) and some
    region starts later (a draw of equal lags gets one region at ``max_lag``). Drawn
    from ``rng`` (the caller hands its own stream).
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


def lagged_times(n_frames: int, lags: np.ndarray) -> np.ndarray:
    """Source time (frames) of each region at each frame of a lagged clip, (T, R) float64.

    Region r holds frame 0 for ``lags[r]`` frames (at most half the clip), then plays
    the whole clip in the frames left: ``s = (t - lag) * (T - 1) / (T - 1 - lag)``.
    """
    span = n_frames - 1
    lag = np.minimum(np.asarray(lags, np.float64), span // 2)  # (R,)
    t = np.arange(n_frames, dtype=np.float64)[:, None]
    s = (t - lag) * (span / np.maximum(span - lag, 1.0))
    return np.clip(s, 0.0, float(span))


def lag_clip(frames: np.ndarray, region_of: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """``frames`` (T, L, 2) with each region starting ``lags`` (R,) frames late.

    ``region_of`` (L,): each landmark's region, -1 outside every region (never lagged).
    Returns a new float32 (T, L, 2) array, linearly interpolated between frames, whose
    first and last frames are exactly ``frames[0]`` and ``frames[-1]``.
    """
    n = frames.shape[0]
    out = np.array(frames, dtype=np.float32)
    if n < 3 or not np.any(lags):
        return out
    return _interpolate(out, *_lag_index(n, region_of, lags))


def _lag_index(n: int, region_of: np.ndarray, lags: np.ndarray) -> tuple[np.ndarray, ...]:
    """``lag_clip``'s flat source indices (T, L) into the (T * L) landmarks and weights
    (T, L, 2) float32 (the same weight for x and y)."""
    s = lagged_times(n, lags)  # (T, R)
    at = s[:, np.maximum(region_of, 0)]  # (T, L)
    at[:, region_of < 0] = np.arange(n, dtype=np.float64)[:, None]
    i0 = np.minimum(at.astype(np.int64), n - 2)
    w = (at - i0).astype(np.float32)
    flat0 = i0 * len(region_of) + np.arange(len(region_of))
    return flat0, flat0 + len(region_of), np.repeat(w[..., None], 2, axis=2)


def _interpolate(
    out: np.ndarray,
    flat0: np.ndarray,
    flat1: np.ndarray,
    w: np.ndarray,
    res: np.ndarray | None = None,
) -> np.ndarray:
    """``out`` (T, L, 2) float32 read at ``flat0`` and ``flat1`` (T, L) and mixed by
    ``w`` (T, L, 2): ``a + (b - a) * w``, both ends kept exactly; into ``res`` (a
    C-contiguous float32 array of ``w``'s shape, not overlapping ``out``) if given."""
    # a landmark's (x, y) gathered as one complex64 (the same bits): numpy's gather
    # of 8-byte items is several times faster than of (T * L, 2) float rows
    points = out.reshape(-1).view(np.complex64)
    a = points.take(flat0).view(np.float32).reshape(w.shape)
    if res is None:
        res = points.take(flat1).view(np.float32).reshape(w.shape)
    else:  # mode "clip": with ``out`` and "raise" numpy gathers into a buffer first
        np.take(
            points, flat1, out=res.reshape(-1).view(np.complex64).reshape(flat1.shape), mode="clip"
        )
    res -= a
    res *= w
    res += a
    res[0], res[-1] = out[0], out[-1]
    return res


def speed_bounded(lags: np.ndarray, speeds: np.ndarray, n_frames: int, cap: float) -> np.ndarray:
    """``lags`` (R,) cut so that no region's catch-up outruns ``cap``.

    A region lagged by ``l`` frames plays ``T - 1`` frames of motion in ``T - 1 - l``,
    so its fastest landmark, ``speeds`` (R,) px/frame, becomes ``speed * (T - 1) /
    (T - 1 - l)``; the lag is cut to keep that at or under ``cap`` (0 for a region
    already at the cap)."""
    span = n_frames - 1
    room = np.floor(span * (1.0 - np.asarray(speeds, np.float64) / cap))
    return np.minimum(lags, np.maximum(room, 0.0).astype(np.int64))


class RegionLags:
    """Lag patterns (P, R) and the regions of the landmarks (L,) they apply to.

    ``apply`` is ``lag_clip`` with each (clip length, lags)'s indices and weights kept
    (least recently used dropped first): a burst lags clips of a few lengths. With a
    speed ``cap`` (px/frame), the lags are cut so that no region moves faster than it
    (``speed_bounded``): catching up must not outrun the fastest motion recorded.
    """

    CACHE = 256

    def __init__(
        self, patterns: np.ndarray, region_of: np.ndarray, cap: float | None = None
    ) -> None:
        self.patterns = np.asarray(patterns, np.int64)
        self.region_of = np.asarray(region_of, np.int64)
        self.cap = cap
        n_regions = self.patterns.shape[1]
        # landmarks grouped by region, for one gather + one max per region run (reduceat)
        inside = np.flatnonzero((self.region_of >= 0) & (self.region_of < n_regions))
        self._by_region = inside[np.argsort(self.region_of[inside], kind="stable")]
        counts = np.bincount(self.region_of[inside], minlength=n_regions)
        self._has = np.flatnonzero(counts)  # regions with landmarks (others: speed 0)
        self._starts = (np.cumsum(counts) - counts)[self._has]
        self._index: OrderedDict[tuple, tuple[np.ndarray, ...]] = OrderedDict()

    def __len__(self) -> int:
        return len(self.patterns)

    def apply(
        self,
        frames: np.ndarray,
        pattern: int,
        out: np.ndarray | None = None,
        speeds: np.ndarray | None = None,
    ) -> np.ndarray:
        """``frames`` (T, L, 2) played with pattern ``pattern``: a new float32 array, or
        written into ``out`` (T, L, 2) float32, C-contiguous, not overlapping
        ``frames`` (a frame store's ``reserve``). ``speeds`` is ``region_speeds(frames)``
        where the caller keeps it per clip (the versions of a clip share it)."""
        n, lags = frames.shape[0], self.patterns[pattern]
        src = np.ascontiguousarray(frames, dtype=np.float32)
        if n < 3 or not lags.any():
            return _copied(src, out)
        if self.cap is not None:
            fastest = self.region_speeds(src) if speeds is None else speeds
            lags = speed_bounded(lags, fastest, n, self.cap)
            if not lags.any():
                return _copied(src, out)
        key = (n, lags.tobytes())
        index = self._index.get(key)
        if index is None:
            index = self._index[key] = _lag_index(n, self.region_of, lags)
            if len(self._index) > self.CACHE:
                self._index.popitem(last=False)
        else:
            self._index.move_to_end(key)
        return _interpolate(src, *index, res=out)

    def region_speeds(self, frames: np.ndarray) -> np.ndarray:
        """(R,) fastest per-frame landmark speed of each region in ``frames`` (T, L, 2)
        float32 (T >= 2), px/frame: what ``apply`` bounds the lags by."""
        d = frames[1:] - frames[:-1]
        # x^2 + y^2 written out: the same float32 bits as a sum over the last axis,
        # whose length-2 reduction costs most of this call
        sq = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]  # (T - 1, L)
        per = np.maximum.reduceat(sq.take(self._by_region, axis=1).max(axis=0), self._starts)
        n_regions = self.patterns.shape[1]
        if len(self._has) == n_regions:
            return np.sqrt(per)  # float32, as before
        # an empty region: its 0.0 made the old per-region list float64
        fastest = np.zeros(n_regions, np.float64)
        fastest[self._has] = np.sqrt(per.astype(np.float64))
        return fastest


def _copied(src: np.ndarray, out: np.ndarray | None) -> np.ndarray:
    """A copy of ``src``, into ``out`` if given."""
    if out is None:
        return src.copy()
    out[...] = src
    return out
