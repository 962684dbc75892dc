"""Follow-up clips of a re-peaked version, made from the base clip's follow-ups.

A version of a clip (``Synthesizer.repeak``) ends on other peaks of its label, so the
face's next clip (a chained action, a transition, a return) would start from nodes
the cache has not seen: every version multiplied the follow-up clips a crowd
synthesises. Instead, the follow-up is the one made from the *base* clip's end
nodes, *restarted* from the version's end pose: each region's difference between the
two peaks fades out along that region's own progress through the follow-up (the
mirror of ``repeak``, which fades a peak change in), so the clip starts exactly on
the pose the face holds and ends exactly on the follow-up's end. Costs a few array
operations, no synthesis.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


def region_progress(frames: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Each region's progress through ``frames`` (T, L, 2), (T, R) float32 in [0, 1].

    ``mask`` (L, R) is 1 where a landmark belongs to a region. Progress is the
    projection of the region's displacement from the first frame onto its whole
    displacement, never decreasing (as ``Synthesizer.repeak``'s); a region that
    stays put progresses with the clip's time.
    """
    d = frames - frames[0]
    e = d[-1]
    num = _dot2(d, e) @ mask  # (T, R)
    ee = _dot2(e, e) @ mask  # (R,)
    moving = ee > 1e-9
    # np.clip(x, 0, 1) without its wrapper, bit for bit (the bound first, as clip)
    prog = np.minimum(1.0, np.maximum(0.0, num / np.where(moving, ee, 1.0)))
    prog = np.maximum.accumulate(prog, axis=0)
    if not moving.all():
        prog[:, ~moving] = unit_ramp(frames.shape[0])[:, None]
    return prog.astype(np.float32, copy=False)


def restart(
    frames: np.ndarray,
    delta: np.ndarray,
    mask: np.ndarray,
    region_of: np.ndarray,
    cap: float | None = None,
    *,
    progress: np.ndarray | None = None,
    fastest: float | None = None,
    fade: np.ndarray | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray | None:
    """``frames`` (T, L, 2) started from ``frames[0] + delta`` (L, 2), or None.

    Region r's landmarks move ``(1 - progress_r(t)) * delta``: all of ``delta`` on
    the first frame, none on the last. ``region_of`` (L,) is each landmark's region
    (a landmark outside every region must have a zero ``delta``). None when the
    restart would move a landmark faster than ``cap`` px/frame where the clip did
    not (the caller then synthesises the clip from the real start).
    Returns a new float32 array whose last frame is exactly ``frames[-1]``.
    ``progress`` (``region_progress(frames, mask)``) and ``fastest`` (``frames``' top
    landmark speed), or ``fade`` (``restart_fade(progress, region_of)``) instead of
    ``progress``, may be given where the caller keeps them per source clip. ``out``
    (T, L, 2) float32, not overlapping ``frames``, receives the result instead of a
    new array (a frame store's ``reserve``; written even where None is returned).
    """
    src = np.asarray(frames, np.float32)
    if src.shape[0] < 2:
        return None
    if fade is None:
        prog = region_progress(src, mask) if progress is None else progress
        fade = restart_fade(prog, region_of)
    out = np.multiply(fade, np.asarray(delta, np.float32), out=out)
    out += src
    out[-1] = src[-1]
    if cap is not None:
        fast_new = fastest_speed(out)
        fast_old = fastest_speed(src) if fastest is None else fastest
        if fast_new > cap and fast_new > fast_old:
            return None
    return out


def restart_many(
    frames: list[np.ndarray],
    delta: np.ndarray,
    fade: list[np.ndarray],
    fastest: np.ndarray,
    cap: float | None,
    out: np.ndarray,
) -> np.ndarray:
    """``restart`` of M clips at once, written back to back into ``out``; (M,) bool:
    within ``cap`` (a False clip's frames are written all the same).

    ``frames`` and ``fade``: M (T_i, L, 2) float32 clips (T_i >= 2) and their
    ``restart_fade``; ``delta`` (M, L, 2) float32; ``fastest`` (M,) float64 each clip's
    top speed; ``out`` (sum T_i, L, 2) float32, overlapping no clip. The same bits as M
    ``restart`` calls: the elementwise arithmetic per clip, then every speed test in
    one pass over the block (the frame pairs that straddle two clips left out).
    """
    lengths = np.fromiter(map(len, frames), np.int64, len(frames))
    ends = np.cumsum(lengths)
    starts = ends - lengths
    for src, f, d, a, b in zip(frames, fade, delta, starts.tolist(), ends.tolist(), strict=True):
        o = np.multiply(f, d, out=out[a:b])
        o += src
        o[-1] = src[-1]
    ok = np.ones(len(frames), bool)
    if cap is None or not len(frames):
        return ok
    sq = _squared_speeds(out)  # (S - 1, L)
    sq[ends[:-1] - 1] = 0.0  # pairs across two clips (squares are >= 0: no max moves)
    # each clip's max over its contiguous rows as one flat run (a max along the rows
    # of L first cost seven times more), before the sqrt (monotone); compared in
    # float64, as ``restart``'s floats
    top = np.maximum.reduceat(sq.reshape(-1), starts * sq.shape[1])
    fast_new = np.sqrt(top).astype(np.float64)
    return ~((fast_new > cap) & (fast_new > fastest))


def restart_fade(progress: np.ndarray, region_of: np.ndarray) -> np.ndarray:
    """(T, L, 2) float32 share of a restart's ``delta`` each landmark keeps at each
    frame, ``1 - progress`` (T, R) of its region ``region_of`` (L,)."""
    # both coordinates spelled out: a product with an axis of 2 broadcast from 1 makes
    # numpy loop two numbers at a time (several times slower at clip sizes)
    return np.repeat((1.0 - progress[:, region_of])[:, :, None], 2, axis=2)


@lru_cache(maxsize=1024)
def unit_ramp(n: int) -> np.ndarray:
    """``np.linspace(0, 1, n)``, cached (read-only; shared with ``sim.motion.synth``)."""
    x = np.linspace(0.0, 1.0, n)
    x.setflags(write=False)
    return x


def _dot2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(a * b).sum(axis=-1)`` of (..., 2) arrays, bit for bit: two products and one
    sum, without a reduction over a length-2 axis (numpy's slowest case)."""
    out = a[..., 0] * b[..., 0]
    out += a[..., 1] * b[..., 1]
    return out


def top_speed(frames: np.ndarray) -> float:
    """Largest per-frame landmark speed of (T, L, 2), px/frame (``restart``'s test)."""
    return fastest_speed(np.asarray(frames, np.float32))


def fastest_speed(frames: np.ndarray) -> float:
    """Largest per-frame landmark speed of (T, L, 2), px/frame (0 for one frame); the
    max before the sqrt (monotone), in the frames' dtype."""
    if frames.shape[0] < 2:
        return 0.0
    return float(np.sqrt(_squared_speeds(frames).max()))


def _squared_speeds(frames: np.ndarray) -> np.ndarray:
    """(T - 1, L) squared landmark speeds of (T, L, 2) frames: ``_dot2(d, d)`` of
    the frame differences ``d``, bit for bit, with the squares taken on the contiguous
    differences (one strided sum left of ``_dot2``'s three strided passes)."""
    d = frames[1:] - frames[:-1]
    np.square(d, out=d)
    return np.add(d[..., 0], d[..., 1])
