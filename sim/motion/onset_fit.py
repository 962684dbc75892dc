"""The sigmoid fit of synthesis: ``sim.data.sigmoid``'s model, grid and bounds, quickly.

Synthesis gives each coordinate of a new clip the onset shape of the cleaned database
(``sim.motion.smoothing``) while the crowd ticks, one clip's few hundred columns at a
time. At that size a numpy call costs more than its arithmetic, so the solver is chosen
by its number of calls: the grid search of ``sim.data.sigmoid`` (in float32), then
``QUICK_STEPS`` Gauss-Newton steps on ``(k, t0)`` alone, ``a`` and ``b`` in closed form
at every step (variable projection with Kaufman's Jacobian), each step kept only where
it lowers the column's squared error within the bounds. A step is about a third of the
calls of a Levenberg-Marquardt step on all four parameters (what preparation runs, over
tens of thousands of columns at once), and two land within 0.04 px of that converged
fit for 99% of the columns of real synthesised clips (0.21 px at most; 68k columns of
both built-in databases), below the fit's own residual (0.044 px RMS, median).

Kept apart from ``sim.data.sigmoid`` on purpose: that module's source is part of the
graph cache's key (``sim.motion.cache.PREPARE_MODULES``), and synthesis's solver decides
nothing the cache holds.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from sim.data.sigmoid import (
    _COLUMN_CHUNK,
    _K_RANGE,
    _T0_RANGE,
    AMPLITUDE_BOUND,
    SigmoidFit,
    _check,
    _ends_ok,
    _grid,
)

#: Gauss-Newton steps of ``fit_sigmoid_quick`` after its grid search (module doc).
QUICK_STEPS = 2


def fit_sigmoid_quick_params(y: np.ndarray, *, steps: int = QUICK_STEPS) -> SigmoidFit:
    """``sim.data.sigmoid.fit_sigmoid_params``' model and bounds, fitted by the quick
    solver (module doc).

    Parameters
    ----------
    y : array_like, shape (T, K)
        Tracks in columns, T >= 2; finite.
    steps : int
        Gauss-Newton steps after the grid search (0 = grid only).

    Returns
    -------
    SigmoidFit
        Parameters of shape (K,), ``t`` and ``t0`` in frames.
    """
    return _quick(y, steps)[0]


def fit_sigmoid_quick(y: np.ndarray, *, steps: int = QUICK_STEPS) -> np.ndarray:
    """The fitted tracks of ``fit_sigmoid_quick_params``, shape (T, K): float32 for
    float32 input, float64 otherwise (what synthesis smooths with)."""
    return _quick(y, steps)[1]


def _quick(y: np.ndarray, steps: int) -> tuple[SigmoidFit, np.ndarray]:
    y = _check(y)
    out_dtype = np.float32 if y.dtype == np.float32 else np.float64
    y = y.astype(np.float64, copy=False)
    n, k_cols = y.shape
    if k_cols == 0:
        empty = np.empty(0)
        return SigmoidFit(a=empty, b=empty, k=empty, t0=empty, sse=empty), np.empty((n, 0))
    parts = [
        _quick_chunk(y[:, j : j + _COLUMN_CHUNK], steps) for j in range(0, k_cols, _COLUMN_CHUNK)
    ]
    a, b, ku, t0u, sse, curve = (np.concatenate(p) for p in zip(*parts, strict=True))
    span = float(n - 1)
    fit = SigmoidFit(a=a, b=b, k=ku / span, t0=t0u * span, sse=sse)
    return fit, curve.T.astype(out_dtype)


def _dot(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Row-wise dot products of two (K, T) arrays, (K,)."""
    return np.einsum("kt,kt->k", x, z)


@lru_cache(maxsize=64)
def _grid32(n: int) -> tuple[np.ndarray, ...]:
    """``_grid(n)``'s u, root, basis, k and t0 in float32, and (T,) weights 1 / T."""
    u, _, root, basis, ku_g, t0_g = _grid(n)
    out = tuple(x.astype(np.float32) for x in (u, root, basis, ku_g, t0_g))
    out += (np.full(n, 1.0 / n, np.float32),)
    for arr in out:
        arr.setflags(write=False)
    return out


def _grid_best(yc: np.ndarray, bmax: np.ndarray, root: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """(K,) the best grid point of each centred column of ``yc`` (T, K) within
    ``|b| <= bmax``: ``sim.data.sigmoid._fit_chunk``'s rule (|b| = |proj| / root), on
    float32 projections."""
    fit = np.abs(yc.T @ basis)  # (K, G)
    best = np.argmax(fit, axis=1)
    over = np.flatnonzero(fit[np.arange(len(best)), best] > bmax * root[best])
    if over.size:  # the few columns whose best grid point is out of bounds: the best within
        p = fit[over]
        inside = p <= bmax[over, None] * root[None, :]
        inside[:, 0] |= ~inside.any(axis=1)  # nothing fits (a flat column): any grid point
        best[over] = np.argmax(np.where(inside, p, -1.0), axis=1)
    return best


def _quick_chunk(y: np.ndarray, steps: int) -> tuple[np.ndarray, ...]:
    """Grid search + variable-projection Gauss-Newton on one block of columns, in
    normalised time; returns a, b, k, t0, sse (K,) and the fitted curves (K, T).

    Centred on float64 means, then worked in float32: on real clips the curves are a
    float64 solver's to 2e-4 px for 99% of the columns (0.014 px at most, where the two
    accept a step differently), and at a clip's size each (K, T) pass costs a third."""
    n = y.shape[0]
    u, root, basis, ku_g, t0_g, w = _grid32(n)
    ym = y.mean(axis=0)
    yc = (y - ym).astype(np.float32)
    bmax = AMPLITUDE_BOUND * (yc.max(axis=0) - yc.min(axis=0))
    best = _grid_best(yc, bmax, root, basis)
    yt = np.ascontiguousarray(yc.T)  # (K, T), centred
    ku, t0 = ku_g[best], t0_g[best]
    with np.errstate(over="ignore"):  # exp(-z) -> inf is the sigmoid's 0
        at = _Projection(yt, u, w, ku, t0)
        return _gauss_newton(yt, u, w, ym, bmax, at, ku, t0, steps)


def _gauss_newton(yt, u, w, ym, bmax, at, ku, t0, steps) -> tuple[np.ndarray, ...]:
    """``steps`` damped Gauss-Newton steps of ``_quick_chunk`` from ``at``."""
    n = u.size
    lam = np.full(len(ku), 1e-3, np.float32)
    for _ in range(steps):
        # The Gauss-Newton step on (k, t0) with b's Jacobian columns projected off the
        # centred sigmoid (b and a follow in closed form), damped on the diagonal.
        # In (dk, -k dt0) the normal equations read [A B; B C] x = (dd.r, ds.r) / b.
        ds = at.s - at.s * at.s
        dd = ds * at.d
        mdd, mds = dd @ w, ds @ w
        p = _dot(dd, at.s) - n * mdd * at.sm
        q = _dot(ds, at.s) - n * mds * at.sm
        inv = at.inv_ss
        a_ = (_dot(dd, dd) - n * mdd * mdd - p * p * inv) * (1.0 + lam)
        b_ = _dot(dd, ds) - n * mdd * mds - p * q * inv
        c_ = (_dot(ds, ds) - n * mds * mds - q * q * inv) * (1.0 + lam)
        g_dd, g_ds = _dot(dd, at.r), _dot(ds, at.r)
        det = (a_ * c_ - b_ * b_) * at.b
        ok = det != 0.0  # a flat column (b = 0) has no (k, t0) to move
        det = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        nk = np.clip(ku + (c_ * g_dd - b_ * g_ds) * det, *_K_RANGE)
        nt = np.clip(t0 - (a_ * g_ds - b_ * g_dd) * det / ku, *_T0_RANGE)
        new = _Projection(yt, u, w, nk, nt)
        better = (new.sse < at.sse) & (np.abs(new.b) <= bmax) & _ends_ok(nk, nt, n)
        lam = np.where(better, lam * 0.3, lam * 10.0)
        ku, t0 = np.where(better, nk, ku), np.where(better, nt, t0)
        at = at.where(better, new)
    b, sm = at.b.astype(np.float64), at.sm.astype(np.float64)
    curve = (yt - at.r) + ym[:, None]
    ku, t0, sse = (x.astype(np.float64) for x in (ku, t0, at.sse))
    return ym - b * sm, b, ku, t0, sse, curve


class _Projection:
    """The closed-form fit of (K, T) centred columns ``yt`` on the sigmoids of (K,)
    ``(k, t0)`` (normalised time ``u``): d = u - t0, s, its mean, 1 / |s - mean|^2 (0 for
    a flat sigmoid), b, the centred residual r and its squared error."""

    __slots__ = ("d", "s", "sm", "inv_ss", "b", "r", "sse")

    def __init__(self, yt: np.ndarray | None, u=None, w=None, k=None, t0=None) -> None:
        if yt is None:
            return
        self.d = u - t0[:, None]
        z = np.multiply(k[:, None], self.d)
        np.exp(np.negative(z, out=z), out=z)  # 1 / (1 + exp(-z)): cheaper than tanh's form
        z += 1.0
        self.s = np.reciprocal(z, out=z)
        self.sm = self.s @ w
        ss = _dot(self.s, self.s) - u.size * self.sm * self.sm
        ok = ss > 1e-12 * u.size
        self.inv_ss = np.where(ok, 1.0 / np.where(ok, ss, 1.0), 0.0)
        self.b = _dot(self.s, yt) * self.inv_ss  # <s - mean, yt> = <s, yt>: yt is centred
        self.r = yt - self.b[:, None] * self.s
        self.r += (self.b * self.sm)[:, None]
        self.sse = _dot(self.r, self.r)

    def where(self, take: np.ndarray, other: _Projection) -> _Projection:
        """Per column: ``other``'s where ``take``, else this one's."""
        out = _Projection(None)
        rows = take[:, None]
        for name in self.__slots__:
            mine, theirs = getattr(self, name), getattr(other, name)
            setattr(out, name, np.where(rows if mine.ndim == 2 else take, theirs, mine))
        return out
