"""Smoothing of synthesised motion (paper sec. 5, step 4).

Savitzky-Golay (``scipy.signal.savgol_filter``) removes the steps a walk over merged
nodes leaves; the sigmoid fit of the preparation code then gives every coordinate the
neutral-to-peak onset shape the cleaned database has: its model, grid and bounds, by its
quick solver (``fit_sigmoid_quick``: a clip is fitted while the crowd ticks).

Where a sigmoid is the wrong model, only Savitzky-Golay runs: a peak-to-peak
transition may leave one expression through a near-neutral pose and build the next
(a coordinate goes down then up: no monotone curve fits it), a hint stops part way
(a truncated onset is not a sigmoid and a fit would bend it), and idle hops are small
back-and-forth moves. A return to neutral *is* a (falling) sigmoid and is fitted.

Either way the first and last frames are pinned to the walk's end poses, so one clip
joins the next without a jump.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.ndimage import convolve1d

from sim.motion.onset_fit import fit_sigmoid_quick

try:  # scipy.ndimage's C filter behind ``convolve1d``, without its Python checks
    from scipy.ndimage import _nd_image, _ni_support

    _MODE_CODES = {m: _ni_support._extend_mode_to_code(m) for m in ("constant", "nearest")}
    _CORRELATE1D = _nd_image.correlate1d
except (ImportError, AttributeError, TypeError, RuntimeError):  # another scipy: the public way
    _MODE_CODES, _CORRELATE1D = {}, None

#: Savitzky-Golay window (frames, odd) and polynomial order.
WINDOW = 7
POLYORDER = 2


def savgol(
    y: np.ndarray, window: int = WINDOW, polyorder: int = POLYORDER, *, mode: str = "interp"
) -> np.ndarray:
    """Savitzky-Golay along axis 0 of (T, ...); windows shrink to fit short clips.

    The same filter as ``scipy.signal.savgol_filter(y, w, polyorder, axis=0,
    mode=mode)``, with its coefficients cached per window: ``savgol_filter``
    recomputes them (least-squares solves, three of them for ``mode="interp"``'s
    polynomial fits at the ends) on every call, most of its cost on clip-sized arrays.
    ``mode="interp"`` evaluates the end fits as fixed (w // 2, w) matrices.

    Parameters
    ----------
    y : ndarray, shape (T, ...)

    Returns
    -------
    ndarray, shape (T, ...), float32
        A new array; clips shorter than ``polyorder + 2`` frames come back unchanged.
    """
    t = y.shape[0]
    w = min(window, t if t % 2 else t - 1)
    if w <= polyorder:
        return np.array(y, dtype=np.float32)
    y = np.asarray(y, np.float32)
    if mode != "interp":
        return _convolve(y, w, polyorder, mode)
    out = _convolve(y, w, polyorder, "constant")
    head, tail = _edges(w, polyorder)
    half = w // 2
    flat_in, flat_out = y.reshape(t, -1), out.reshape(t, -1)
    flat_out[:half] = head @ flat_in[:w]
    flat_out[t - half :] = tail @ flat_in[t - w :]
    return out


#: ``scipy.signal.savgol_coeffs`` for the windows a clip uses (7, and 5 or 3 for short
#: clips; order 2): the filter, then ``mode="interp"``'s head and tail rows (see
#: ``_edges``), as scipy gives them. Importing ``scipy.signal`` costs 0.5-1.2 s (it pulls
#: in ``scipy.stats``), which would land inside the first tick that smooths a clip; the
#: table gives the same float32 coefficients without it (tested against scipy).
_TABLE: dict[tuple[int, int], tuple[tuple[float, ...], ...]] = {
    (3, 2): (
        (5.370910556221937e-18, 1.0000000000000002, 8.51500779741196e-17),
        (1.0, 1.0567821420927806e-16, 7.736201794275087e-18),
        (2.1375953975838433e-16, -6.661338147750939e-16, 1.0000000000000007),
    ),
    (5, 2): (
        (
            -0.08571428571428574,
            0.34285714285714275,
            0.4857142857142856,
            0.3428571428571427,
            -0.08571428571428584,
        ),
        (
            0.885714285714287,
            0.25714285714285645,
            -0.0857142857142858,
            -0.14285714285714307,
            0.08571428571428591,
        ),
        (
            0.25714285714285734,
            0.37142857142857116,
            0.3428571428571424,
            0.1714285714285711,
            -0.1428571428571427,
        ),
        (
            -0.14285714285714274,
            0.1714285714285712,
            0.3428571428571427,
            0.3714285714285714,
            0.2571428571428573,
        ),
        (
            0.08571428571428663,
            -0.14285714285714315,
            -0.08571428571428732,
            0.2571428571428567,
            0.8857142857142883,
        ),
    ),
    (7, 2): (
        (
            -0.09523809523809523,
            0.14285714285714296,
            0.285714285714286,
            0.3333333333333336,
            0.285714285714286,
            0.142857142857143,
            -0.09523809523809529,
        ),
        (
            0.7619047619047598,
            0.357142857142857,
            0.07142857142857145,
            -0.09523809523809484,
            -0.14285714285714235,
            -0.07142857142857145,
            0.11904761904761849,
        ),
        (
            0.35714285714285654,
            0.2857142857142851,
            0.21428571428571375,
            0.14285714285714246,
            0.07142857142857116,
            -4.081330233206724e-17,
            -0.07142857142857124,
        ),
        (
            0.0714285714285714,
            0.21428571428571414,
            0.2857142857142853,
            0.28571428571428525,
            0.21428571428571397,
            0.07142857142857123,
            -0.14285714285714274,
        ),
        (
            -0.14285714285714293,
            0.07142857142857163,
            0.21428571428571455,
            0.28571428571428603,
            0.28571428571428603,
            0.21428571428571444,
            0.07142857142857141,
        ),
        (
            -0.07142857142857167,
            -2.65096933671025e-17,
            0.07142857142857158,
            0.14285714285714302,
            0.21428571428571433,
            0.28571428571428553,
            0.35714285714285665,
        ),
        (
            0.11904761904761929,
            -0.07142857142857124,
            -0.14285714285714274,
            -0.09523809523809527,
            0.07142857142857141,
            0.3571428571428565,
            0.7619047619047608,
        ),
    ),
}


def _convolve(y: np.ndarray, window: int, polyorder: int, mode: str) -> np.ndarray:
    """``convolve1d(y, _coeffs(window, polyorder), axis=0, mode=mode)`` for float32 y.

    The same C filter with the same (reversed, float64) weights, called directly:
    ``convolve1d``'s argument checks and output allocation cost about as much as the
    filtering itself on clip-sized arrays (~12 us a call), and a varied clip smooths
    once. Bit for bit the public call's result (tested).
    """
    code = _MODE_CODES.get(mode)
    if code is None or not _direct_filter_works():
        return convolve1d(y, _coeffs(window, polyorder), axis=0, mode=mode)
    out = np.empty(y.shape, np.float32)
    _CORRELATE1D(y, _weights(window, polyorder), 0, out, code, 0.0, 0)
    return out


@lru_cache(maxsize=1)
def _direct_filter_works() -> bool:
    """Whether the private C filter takes ``convolve1d``'s arguments and gives its bits,
    checked once: a scipy that changed the private call's signature or meaning falls
    back to the public function instead of failing inside a tick."""
    if _CORRELATE1D is None:
        return False
    y = np.linspace(-1.0, 2.0, 9 * 4, dtype=np.float32).reshape(9, 4) ** 3
    try:
        for mode, code in _MODE_CODES.items():
            out = np.empty(y.shape, np.float32)
            _CORRELATE1D(y, _weights(WINDOW, POLYORDER), 0, out, code, 0.0, 0)
            want = convolve1d(y, _coeffs(WINDOW, POLYORDER), axis=0, mode=mode)
            if not np.array_equal(out, want):
                return False
    except Exception:  # noqa: BLE001 - any failure of a private API means: do not use it
        return False
    return True


@lru_cache(maxsize=64)
def _weights(window: int, polyorder: int) -> np.ndarray:
    """``_coeffs`` reversed as float64, what ``convolve1d`` hands its C filter (an odd
    window: origin 0)."""
    out = np.ascontiguousarray(_coeffs(window, polyorder)[::-1], dtype=np.float64)
    out.setflags(write=False)
    return out


def _table(window: int, polyorder: int) -> tuple[np.ndarray, ...] | None:
    rows = _TABLE.get((window, polyorder))
    return None if rows is None else tuple(np.array(r) for r in rows)


@lru_cache(maxsize=64)
def _coeffs(window: int, polyorder: int) -> np.ndarray:
    rows = _table(window, polyorder)
    if rows is not None:
        out = rows[0].astype(np.float32)
    else:
        from scipy.signal import savgol_coeffs  # other windows: scipy (slow to import)

        out = savgol_coeffs(window, polyorder).astype(np.float32)
    out.setflags(write=False)
    return out


@lru_cache(maxsize=64)
def _edges(window: int, polyorder: int) -> tuple[np.ndarray, np.ndarray]:
    """``mode="interp"`` ends: the window's polynomial fit evaluated at its first and
    last ``window // 2`` positions, as (window // 2, window) matrices on the window."""
    half = window // 2
    rows = _table(window, polyorder)
    if rows is None:
        from scipy.signal import savgol_coeffs

        def at(pos: int) -> np.ndarray:
            return savgol_coeffs(window, polyorder, pos=pos, use="dot")

        rows = (None, *(at(i) for i in range(half)), *(at(window - half + i) for i in range(half)))
    head = np.stack(rows[1 : 1 + half]).astype(np.float32)
    tail = np.stack(rows[1 + half :]).astype(np.float32)
    head.setflags(write=False)
    tail.setflags(write=False)
    return head, tail


def pin_ends(y: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """Add the linear ramp that makes ``y[0] == first`` and ``y[-1] == last`` (in place).

    Parameters
    ----------
    y : ndarray, shape (T, ...)
    first, last : ndarray, shape y.shape[1:]
    """
    t = y.shape[0]
    u, v = _ramp(t)
    shape = (t,) + (1,) * (y.ndim - 1)
    y += (first - y[0]) * v.reshape(shape) + (last - y[-1]) * u.reshape(shape)
    return y


@lru_cache(maxsize=1024)
def _ramp(t: int) -> tuple[np.ndarray, np.ndarray]:
    """``pin_ends``' ramp u = 0..1 over t frames and 1 - u, float32 (t,), cached."""
    u = np.linspace(0.0, 1.0, t, dtype=np.float32)
    v = 1.0 - u
    u.setflags(write=False)
    v.setflags(write=False)
    return u, v


def smooth(frames: np.ndarray, *, sigmoid: bool) -> np.ndarray:
    """Smooth a (T, L, 2) walk; ``sigmoid`` adds the per-coordinate sigmoid fit.

    Returns a new float32 (T, L, 2) array with the first and last frames of
    ``frames`` kept exactly.
    """
    t = frames.shape[0]
    flat = frames.reshape(t, -1)
    out = savgol(flat)
    if sigmoid and t >= 4:
        out = fit_sigmoid_quick(out)
    out = np.ascontiguousarray(out, dtype=np.float32)
    pin_ends(out, flat[0], flat[-1])
    return out.reshape(frames.shape)
