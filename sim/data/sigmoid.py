"""Batched least-squares sigmoid fit of landmark tracks (paper sec. 4, "cleaning").

Every column ``y[:, j]`` of a (T, K) array is fitted by

    y(t) = a + b * sigmoid(k * (t - t0)),   t = 0 .. T-1 (frames), k > 0

in one vectorised pass for all K columns, never a ``curve_fit`` per column:

1. a grid over ``(k, t0)``: for a fixed ``(k, t0)`` the model is linear in ``(a, b)``,
   so the best ``(a, b)`` and the residual of every column follow in closed form from
   one matrix product ``G @ Y`` (grid x T times T x K); each column keeps its best
   grid point;
2. a few batched Levenberg-Marquardt steps on all four parameters (4x4 normal
   equations per column, solved together), each step kept only where it lowers the
   column's squared error.

``b`` carries the sign, so rising and falling tracks are both covered. A flat column
(no motion) ends with ``b = 0`` and ``a`` = its mean: finite, never NaN. Motion that is
not monotone (a blink, a track that goes and comes back) has no sigmoid shape and is
flattened into the best monotone step: that is the intent of the paper's cleaning,
which keeps the neutral-to-peak movement and drops the rest.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

# The grid in normalised time u = t / (T - 1): slopes from nearly linear over the whole
# sequence (k_u = 1) to a step within one frame of a 60-frame clip, centres a bit beyond
# the ends so that tracks that start or finish moving off-screen are fitted too.
_K_GRID = np.geomspace(1.0, 120.0, 14)
_T0_GRID = np.linspace(-0.25, 1.25, 31)
_K_RANGE = (0.25, 400.0)
_T0_RANGE = (-1.0, 2.0)
_COLUMN_CHUNK = 8192
_GAIN_TOL = 1e-8  # squared error per frame a useful LM step must remove (px^2 for pixels)
#: Guards against fits that explain an end sample alone. A sigmoid centred on an end
#: frame, or past it with a huge amplitude (an exponential tail: |b| ~ 8000 px was found
#: on real eyelid tracks), fits that one sample by itself, and the fitted neutral or
#: peak is then one frame of noise; landmarks fitted that way beside ones that are not
#: (an upper and a lower eyelid) end far apart or crossed. So at most ``END_SHARE`` of
#: the step (|b|) may fall within the first or the last frame interval, and |b| is at
#: most ``AMPLITUDE_BOUND`` times the column's observed range. (A step shared out over
#: the last two intervals is still possible: least squares follows a large end sample.)
END_SHARE = 0.4
AMPLITUDE_BOUND = 3.0


@dataclass(frozen=True, slots=True)
class SigmoidFit:
    """Per-column parameters of ``a + b * sigmoid(k * (t - t0))`` (t in frames).

    Attributes
    ----------
    a, b, k, t0, sse : ndarray, shape (K,), float64
        Offset, amplitude (signed), slope (1/frame, > 0), centre (frames) and the
        residual sum of squares of each column.
    """

    a: np.ndarray
    b: np.ndarray
    k: np.ndarray
    t0: np.ndarray
    sse: np.ndarray

    def curve(self, n_frames: int) -> np.ndarray:
        """The fitted tracks, shape (n_frames, K), float64."""
        t = np.arange(n_frames, dtype=np.float64)[:, None]
        return self.a + self.b * _sigmoid(self.k * (t - self.t0))


def _sigmoid(x: np.ndarray) -> np.ndarray:
    # tanh form: no overflow warnings for large |x|.
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def _check(y: np.ndarray) -> np.ndarray:
    y = np.asarray(y)
    if y.ndim != 2:
        raise ValueError(f"expected tracks of shape (T, K), got {y.ndim} dimensions {y.shape}")
    if y.shape[0] < 2:
        raise ValueError(f"expected at least 2 frames per track, got {y.shape[0]}")
    if not np.isfinite(y).all():
        t, j = np.argwhere(~np.isfinite(y))[0]
        raise ValueError(f"non-finite value in track {j} at frame {t}")
    return y


def fit_sigmoid_params(y: np.ndarray, *, refine: int = 6) -> SigmoidFit:
    """Fit ``a + b * sigmoid(k * (t - t0))`` to every column of ``y`` at once.

    Parameters
    ----------
    y : array_like, shape (T, K)
        K tracks of T >= 2 frames each (e.g. every x and y coordinate of every landmark
        of every sequence of length T).
    refine : int
        Levenberg-Marquardt steps after the grid search (0 = grid only).

    Returns
    -------
    SigmoidFit
        Parameters of shape (K,), ``t`` and ``t0`` in frames.
    """
    y = _check(y).astype(np.float64, copy=False)
    n, k_cols = y.shape
    if k_cols == 0:
        empty = np.empty(0)
        return SigmoidFit(a=empty, b=empty, k=empty, t0=empty, sse=empty)
    parts = [
        _fit_chunk(y[:, j : j + _COLUMN_CHUNK], refine) for j in range(0, k_cols, _COLUMN_CHUNK)
    ]
    a, b, ku, t0u, sse = (np.concatenate(p) for p in zip(*parts, strict=True))
    span = float(n - 1)
    return SigmoidFit(a=a, b=b, k=ku / span, t0=t0u * span, sse=sse)


def fit_sigmoid(y: np.ndarray, *, refine: int = 6) -> np.ndarray:
    """Least-squares sigmoid fit of every column; returns the fitted tracks.

    Parameters
    ----------
    y : array_like, shape (T, K)
        Tracks in columns, T >= 2; finite.
    refine : int
        Levenberg-Marquardt steps after the grid search.

    Returns
    -------
    ndarray, shape (T, K)
        The fitted curves; float32 for float32 input, float64 otherwise.
    """
    y = _check(y)
    out_dtype = np.float32 if y.dtype == np.float32 else np.float64
    return fit_sigmoid_params(y, refine=refine).curve(y.shape[0]).astype(out_dtype, copy=False)


@lru_cache(maxsize=64)
def _grid(n: int) -> tuple[np.ndarray, ...]:
    """The (k, t0) grid for ``n`` frames, cached per length.

    Returns u (T,), the grid sigmoids' means (G,) and centred norms (G,), the unit
    centred sigmoids (T, G), and the grid's k and t0 (G,), all in normalised time.
    """
    u = np.linspace(0.0, 1.0, n)
    ku_g, t0_g = (g.ravel() for g in np.meshgrid(_K_GRID, _T0_GRID, indexing="ij"))
    g = _sigmoid(ku_g[:, None] * (u[None, :] - t0_g[:, None]))  # (G, T)
    gc = g - g.mean(axis=1, keepdims=True)
    sgg = (gc**2).sum(axis=1)
    keep = sgg > 1e-8 * n  # a grid sigmoid flat over the window explains nothing
    keep &= _ends_ok(ku_g, t0_g, n)
    root = np.sqrt(sgg[keep])
    out = (
        u,
        g[keep].mean(axis=1),
        root,
        (gc[keep] / root[:, None]).T.copy(),
        ku_g[keep],
        t0_g[keep],
    )
    for arr in out:
        arr.setflags(write=False)
    return out


def _ends_ok(ku: np.ndarray, t0: np.ndarray, n: int) -> np.ndarray:
    """Bool per (k, t0) in normalised time: at most ``END_SHARE`` of the step within the
    first or the last frame interval (always true below 4 frames)."""
    if n < 4:
        return np.ones(np.shape(ku), dtype=bool)
    h = 1.0 / (n - 1)
    first = _sigmoid(ku * (h - t0)) - _sigmoid(-ku * t0)
    last = _sigmoid(ku * (1.0 - t0)) - _sigmoid(ku * (1.0 - h - t0))
    return (first <= END_SHARE) & (last <= END_SHARE)


def _fit_chunk(y: np.ndarray, refine: int) -> tuple[np.ndarray, ...]:
    """Grid search + LM on one block of columns, in normalised time u in [0, 1]."""
    n = y.shape[0]
    u, g_mean, root, basis, ku_g, t0_g = _grid(n)
    ym = y.mean(axis=0)
    yc = y - ym
    syy = (yc**2).sum(axis=0)
    proj = yc.T @ basis  # (K, G): the only O(G T K) step
    bmax = AMPLITUDE_BOUND * (y.max(axis=0) - y.min(axis=0))  # (K,)
    best = np.argmax(np.abs(proj), axis=1)
    cols = np.arange(y.shape[1])
    over = np.flatnonzero(np.abs(proj[cols, best]) > bmax * root[best])  # |b| = |proj| / root
    if over.size:  # the few columns whose best grid point is out of bounds: the best within
        p = np.abs(proj[over])
        fits = p <= bmax[over, None] * root[None, :]
        fits[:, 0] |= ~fits.any(axis=1)  # nothing fits (a flat column): any grid point
        best[over] = np.argmax(np.where(fits, p, -1.0), axis=1)
    pb = proj[cols, best]
    b = pb / root[best]
    a = ym - b * g_mean[best]
    ku = ku_g[best]
    t0 = t0_g[best]
    sse = np.maximum(syy - pb**2, 0.0)
    if refine > 0:
        yt = np.ascontiguousarray(yc.T)
        a, b, ku, t0, sse = _levenberg_marquardt(yt, u, a - ym, b, ku, t0, sse, refine, bmax)
        a = a + ym
    return a, b, ku, t0, sse


def _levenberg_marquardt(
    yt: np.ndarray,
    u: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    ku: np.ndarray,
    t0: np.ndarray,
    sse: np.ndarray,
    steps: int,
    bmax: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """Batched LM on (a, b, k, t0); ``yt`` is (K, T), centred per column.

    A step is kept only where it lowers the column's squared error and stays within
    the bounds (``|b| <= bmax``, ``_ends_ok``). Columns that have
    converged (negligible gain, or repeated refusals) leave the active set, so later
    steps cost only what still moves.
    """
    a, b, ku, t0, sse = (np.array(x, dtype=np.float64) for x in (a, b, ku, t0, sse))
    lam = np.full(a.shape, 1e-3)
    tiny = 1e-12 * (1.0 + (yt**2).mean(axis=1))  # ridge and "exact fit" scale per column
    act = np.flatnonzero(sse > tiny * u.size)
    for _ in range(steps):
        if act.size == 0:
            break
        y = yt[act]
        pa, pb, pk, pt, ps, pl = a[act], b[act], ku[act], t0[act], sse[act], lam[act]
        d = u[None, :] - pt[:, None]
        s = _sigmoid(pk[:, None] * d)
        ds = s * (1.0 - s)
        r = y - (pa[:, None] + pb[:, None] * s)
        cols = (s, pb[:, None] * ds * d, -(pb * pk)[:, None] * ds)  # d f / d(b, k, t0)
        jtj = np.empty(pa.shape + (4, 4))
        jtr = np.empty(pa.shape + (4,))
        jtj[:, 0, 0] = u.size
        jtr[:, 0] = r.sum(axis=1)
        # The 4x4 normal equations from row sums: far faster than einsum over (K, T, 4).
        for p, jp in enumerate(cols, start=1):
            jtj[:, 0, p] = jtj[:, p, 0] = jp.sum(axis=1)
            jtr[:, p] = (jp * r).sum(axis=1)
            for q in range(p, 4):
                jtj[:, p, q] = jtj[:, q, p] = (jp * cols[q - 1]).sum(axis=1)
        damp = pl[:, None] * np.einsum("kpp->kp", jtj) + tiny[act, None]
        step = np.linalg.solve(jtj + damp[:, :, None] * np.eye(4), jtr[..., None])[..., 0]
        na, nb = pa + step[:, 0], pb + step[:, 1]
        nk = np.clip(pk + step[:, 2], *_K_RANGE)
        nt = np.clip(pt + step[:, 3], *_T0_RANGE)
        nr = y - (na[:, None] + nb[:, None] * _sigmoid(nk[:, None] * (u[None, :] - nt[:, None])))
        nsse = (nr**2).sum(axis=1)
        ok = _ends_ok(nk, nt, u.size) & (np.abs(nb) <= bmax[act])
        better = np.isfinite(nsse) & (nsse < ps) & ok
        win = act[better]
        a[win], b[win], ku[win], t0[win], sse[win] = (
            na[better],
            nb[better],
            nk[better],
            nt[better],
            nsse[better],
        )
        lam[act] = np.where(better, pl * 0.3, pl * 10.0)
        gain = np.where(better, ps - nsse, 0.0)
        # Converged: the step changed the fit by well under a thousandth of a pixel RMS.
        small = gain <= np.maximum(1e-9 * ps, _GAIN_TOL * u.size)
        converged = (better & small) | (lam[act] > 1e6) | (sse[act] <= tiny[act])
        act = act[~converged]
    return a, b, ku, t0, sse
