"""Smoothing of synthesised motion (paper sec. 5, step 4).

Savitzky-Golay (``scipy.signal.savgol_filter``) removes the steps a walk over merged
nodes leaves; the batched sigmoid fit of the preparation code (``fit_sigmoid``) then
gives every coordinate the neutral-to-peak onset shape the cleaned database has.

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

from sim.data.sigmoid import fit_sigmoid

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
        return convolve1d(y, _coeffs(w, polyorder), axis=0, mode=mode)
    out = convolve1d(y, _coeffs(w, polyorder), axis=0, mode="constant")
    head, tail = _edges(w, polyorder)
    half = w // 2
    flat_in, flat_out = y.reshape(t, -1), out.reshape(t, -1)
    flat_out[:half] = head @ flat_in[:w]
    flat_out[t - half :] = tail @ flat_in[t - w :]
    return out


@lru_cache(maxsize=64)
def _coeffs(window: int, polyorder: int) -> np.ndarray:
    from scipy.signal import savgol_coeffs  # here: scipy.signal costs ~0.5 s to import

    return savgol_coeffs(window, polyorder).astype(np.float32)


@lru_cache(maxsize=64)
def _edges(window: int, polyorder: int) -> tuple[np.ndarray, np.ndarray]:
    """``mode="interp"`` ends: the window's polynomial fit evaluated at its first and
    last ``window // 2`` positions, as (window // 2, window) matrices on the window."""
    from scipy.signal import savgol_coeffs

    half = window // 2

    def at(pos: int) -> np.ndarray:
        return savgol_coeffs(window, polyorder, pos=pos, use="dot")

    head = np.stack([at(i) for i in range(half)]).astype(np.float32)
    tail = np.stack([at(window - half + i) for i in range(half)]).astype(np.float32)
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
        out = fit_sigmoid(out)
    out = np.ascontiguousarray(out, dtype=np.float32)
    pin_ends(out, flat[0], flat[-1])
    return out.reshape(frames.shape)
