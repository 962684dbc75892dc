"""The sigmoid fit of synthesis: ``sim.data.sigmoid``'s model, grid and bounds, quickly.

Synthesis gives each coordinate of a new clip the onset shape of the cleaned database
(``sim.motion.smoothing``) while the crowd ticks, one clip's few hundred columns at a
time. At that size a numpy call costs more than its arithmetic, so the solver is chosen
by its number of calls: the grid search of ``sim.data.sigmoid`` (in float32), then
``QUICK_STEPS`` Gauss-Newton steps on ``(k, t0)`` alone, ``a`` and ``b`` in closed form
at every step (variable projection with Kaufman's Jacobian), each step kept only where
it lowers the column's squared error within the bounds. A step is about a third of the
calls of a Levenberg-Marquardt step on all four parameters (what preparation runs, over
tens of thousands of columns at once), and two land within 0.04 px of that fit for
99% of the columns of real synthesised clips (0.21 px at most; 68k columns of both
built-in databases), below the fit's own residual (0.044 px RMS, median). Starts near
the neutral and chained starts are harder: on 34.5k columns of such bases and returns,
99% within 0.07 px of a converged fit (30 steps; 0.41 px at most), where preparation's
six steps are within 0.02 px of it.

Calls are cut further without changing the math: the first step starts on a grid
point, so all of it but its gradient (Jacobian rows, the normal equations) is a table
per grid point; every column's state is stacked ((4, K, T), (4, K), (2, K)) so one call
serves a kind of quantity (eight dot products in one einsum, a kept step in three
``np.copyto``); the end rule is one tanh of a (4, K) block.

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
    END_SHARE,
    SigmoidFit,
    _check,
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
    return _quick(y, steps, params=True)[0]


def fit_sigmoid_quick(y: np.ndarray, *, steps: int = QUICK_STEPS) -> np.ndarray:
    """The fitted tracks of ``fit_sigmoid_quick_params``, shape (T, K): float32 for
    float32 input, float64 otherwise (what synthesis smooths with)."""
    return _quick(y, steps, params=False)[1]


def _quick(y: np.ndarray, steps: int, params: bool) -> tuple[SigmoidFit | None, np.ndarray]:
    y = _check(y)
    out_dtype = np.float32 if y.dtype == np.float32 else np.float64
    n, k_cols = y.shape
    if k_cols == 0:
        empty = np.empty(0)
        return SigmoidFit(a=empty, b=empty, k=empty, t0=empty, sse=empty), np.empty((n, 0))
    parts = [
        _quick_chunk(y[:, j : j + _COLUMN_CHUNK], steps, params)
        for j in range(0, k_cols, _COLUMN_CHUNK)
    ]
    curve = parts[0][0] if len(parts) == 1 else np.concatenate([p[0] for p in parts], axis=1)
    curve = curve.astype(out_dtype, copy=False)
    if not params:
        return None, curve
    a, b, ku, t0u, sse = (np.concatenate([p[i] for p in parts]) for i in range(1, 6))
    span = float(n - 1)
    return SigmoidFit(a=a, b=b, k=ku / span, t0=t0u * span, sse=sse), curve


def _dot(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Row-wise dot products of two (K, T) arrays, (K,)."""
    return np.einsum("kt,kt->k", x, z)


@lru_cache(maxsize=64)
def _grid32(n: int) -> tuple:
    """``_grid(n)``'s u, centred norms (G,), unit centred sigmoids (T, G), the grid
    sigmoids themselves (G, T), k and t0 (2, G), the start of ``_quick_chunk``'s v
    (3, G) and of its first step (``_first_step``), all float32; (T,) weights 1 / T;
    and ``_within_ends``' (4,) half-times (None below 4 frames)."""
    u, mean_g, root, basis, ku_g, t0_g = _grid(n)
    sig = basis.T * root[:, None] + mean_g[:, None]  # (G, T), in float64 before the cast
    # ``_gauss_newton``'s start-point quantities of every grid point, in float64: its
    # Jacobian rows dd and ds (2, G, T), (p, q) (2, G) and the undamped A, B, C (3, G)
    ds = sig - sig * sig
    jac = np.stack([ds * (u - t0_g[:, None]), ds])
    sums = jac.sum(axis=2)
    pq = (jac * sig).sum(axis=2) - sums * mean_g
    dots = np.einsum("igt,jgt->ijg", jac, jac)
    gram = dots - sums[:, None] * sums[None] / n - pq[:, None] * pq[None] / (root * root)
    abc = np.stack([gram[0, 0], gram[0, 1], gram[1, 1]])
    kt_g = np.stack([ku_g, t0_g])
    start = np.stack([mean_g, 1.0 / (root * root), 1.0 / root])  # sm, 1 / ss, b / proj
    out = tuple(
        np.ascontiguousarray(x, np.float32)
        for x in (u, root, basis, sig, kt_g, start, jac, pq, abc)
    )
    out += (np.full(n, 1.0 / n, np.float32),)
    ends = None
    if n >= 4:  # the first frame interval (0, h) and the last (1 - h, 1), halved
        h = 1.0 / (n - 1)
        ends = np.array([h, 0.0, 1.0, 1.0 - h], np.float32) * np.float32(0.5)
    for arr in (*out, ends):
        if arr is not None:
            arr.setflags(write=False)
    return (*out, ends)


@lru_cache(maxsize=64)
def _offsets(k: int, g: int) -> np.ndarray:
    """(K,) flat index of each row's start in a (K, G) array."""
    out = np.arange(k) * g
    out.setflags(write=False)
    return out


def _grid_best(proj: np.ndarray, bmax: np.ndarray, root: np.ndarray) -> np.ndarray:
    """(K,) the best grid point of each column by its (K, G) projections on the unit
    grid sigmoids within ``|b| <= bmax``: ``sim.data.sigmoid._fit_chunk``'s rule (|b| =
    |proj| / root), on float32 projections. The largest |proj| is the larger of the top
    and the (negated) bottom: two reductions, no (K, G) |proj| to write."""
    off = _offsets(*proj.shape)
    hi, lo = np.argmax(proj, axis=1), np.argmin(proj, axis=1)
    top, bottom = np.take(proj, hi + off), np.take(proj, lo + off)
    neg = -bottom > top  # argmax(|proj|) takes the first of a tie: the lower index
    neg |= (-bottom == top) & (lo < hi)
    best = np.where(neg, lo, hi)
    over = np.flatnonzero(np.where(neg, -bottom, top) > bmax * root[best])
    if over.size:  # the few columns whose best grid point is out of bounds: the best within
        p = np.abs(proj[over])
        # nothing within (a flat column): all -1, and argmax takes the first grid point
        best[over] = np.argmax(np.where(p <= bmax[over, None] * root, p, -1.0), axis=1)
    return best


#: (2, 1) bounds of the stacked (k, t0) in normalised time
_KT_LO = np.array([[_K_RANGE[0]], [_T0_RANGE[0]]], np.float32)
_KT_HI = np.array([[_K_RANGE[1]], [_T0_RANGE[1]]], np.float32)
#: the Gauss-Newton step's damping lands on the normal equations' diagonal
_EYE = np.eye(2, dtype=np.float32)[:, :, None]
for _arr in (_KT_LO, _KT_HI, _EYE):
    _arr.setflags(write=False)


def _quick_chunk(y: np.ndarray, steps: int, params: bool) -> tuple[np.ndarray, ...]:
    """Grid search + variable-projection Gauss-Newton on one block of columns, in
    normalised time; returns the fitted curves (T, K) and, with ``params``, a, b, k,
    t0, sse (K,) (float64).

    Centred on float64 means, then worked in float32: on real clips the curves are a
    float64 solver's to 2e-4 px for 99% of the columns (0.014 px at most, where the two
    accept a step differently), and at a clip's size each (K, T) pass costs a third.

    A column's state is stacked so that one call serves every row: x (4, K, T) holds
    the Jacobian's dd and ds (filled by each step), the sigmoid s and the centred
    residual r; v (4, K) the sigmoid's mean, 1 / |s - mean|^2, b and the squared error;
    kt (2, K) k and t0. A step is kept per column with ``np.copyto(where=)``.
    """
    n, kk = y.shape
    u, root, basis, sig, kt_g, start, jac_g, pq_g, abc_g, w, ends = _grid32(n)
    ym = np.add.reduce(y, axis=0, dtype=np.float64) / n
    yc = (y - ym).astype(np.float32)
    bmax = AMPLITUDE_BOUND * (yc.max(axis=0) - yc.min(axis=0))
    proj = yc.T @ basis  # (K, G)
    best = _grid_best(proj, bmax, root)
    yt = np.ascontiguousarray(yc.T)  # (K, T), centred
    # The grid point's fit from the grid's own tables: no sigmoid to evaluate.
    x = np.empty((4, kk, n), np.float32)
    v = np.empty((4, kk), np.float32)
    kt = np.take(kt_g, best, axis=1)
    np.take(sig, best, axis=0, out=x[2])
    np.take(start, best, axis=1, out=v[:3])
    v[2] *= np.take(proj, best + _offsets(kk, proj.shape[1]))
    _residual(yt, x, v)
    lam = np.full(kk, 1e-3, np.float32)
    for i in range(steps):
        if i == 0:
            kt_new = _first_step(yt, best, jac_g, pq_g, abc_g, v, kt, lam)
        else:
            kt_new = _gauss_newton(u, w, x, v, kt, lam)
        x_new, v_new = _project(yt, u, w, kt_new)
        better = (v_new[3] < v[3]) & (np.abs(v_new[2]) <= bmax)
        better &= _within_ends(kt_new[0], kt_new[1], ends)
        if i + 1 < steps:
            lam *= np.where(better, np.float32(0.3), np.float32(10.0))
            np.copyto(x[2:], x_new[2:], where=better[:, None])
        else:  # after the last step only the residual (and the parameters) are read
            np.copyto(x[3], x_new[3], where=better[:, None])
        if params or i + 1 < steps:
            np.copyto(v, v_new, where=better)
            np.copyto(kt, kt_new, where=better)
    curve = np.subtract(yt.T, x[3].T, out=np.empty((n, kk), np.float32))  # (T, K)
    curve += ym
    if not params:
        return (curve,)
    sm, _, b, sse = v.astype(np.float64)
    ku, t0 = kt.astype(np.float64)
    return curve, ym - b * sm, b, ku, t0, sse


def _residual(yt: np.ndarray, x: np.ndarray, v: np.ndarray, sc: np.ndarray | None = None) -> None:
    """x[3] = the centred residual yt - b (s - mean) and v[3] its squared error (``sc``:
    s - mean where the caller has it)."""
    np.multiply(v[2][:, None], x[2] - v[0][:, None] if sc is None else sc, out=x[3])
    np.subtract(yt, x[3], out=x[3])
    v[3] = _dot(x[3], x[3])


def _project(yt: np.ndarray, u, w, kt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The closed-form fit of the (K, T) centred columns ``yt`` on the sigmoids of
    ``kt`` (2, K): ``_quick_chunk``'s x (its s and r rows) and v. A sigmoid flat over
    the window gets a huge |b| (1 / |s - mean|^2 is capped), which the bounds refuse."""
    kk, n = yt.shape
    x = np.empty((4, kk, n), np.float32)
    v = np.empty((4, kk), np.float32)
    s = np.multiply((-kt[0])[:, None], u - kt[1][:, None], out=x[2])
    # 1 / (1 + exp(-k (u - t0))), cheaper than tanh's form; exp's argument capped
    # below float32's overflow (a sigmoid of 1e-35 is its 0), cheaper than np.errstate
    np.minimum(s, np.float32(80.0), out=s)
    np.exp(s, out=s)
    s += 1.0
    np.reciprocal(s, out=s)
    np.einsum("kt,t->k", s, w, out=v[0])  # not BLAS: a row's sum must not hang on K
    sc = s - v[0][:, None]
    np.divide(1.0, np.maximum(_dot(sc, sc), np.float32(1e-12 * n)), out=v[1])
    np.multiply(_dot(sc, yt), v[1], out=v[2])
    _residual(yt, x, v, sc)
    return x, v


def _gauss_newton(u, w, x: np.ndarray, v: np.ndarray, kt: np.ndarray, lam) -> np.ndarray:
    """The damped Gauss-Newton step of ``_quick_chunk`` from (x, v, kt): new kt (2, K),
    within the bounds of k and t0; fills x's Jacobian rows."""
    # The Gauss-Newton step on (k, t0) with b's Jacobian columns projected off the
    # centred sigmoid (b and a follow in closed form), damped on the diagonal.
    # In (dk, -k dt0) the normal equations read [A B; B C] z = (dd.r, ds.r) / b with
    # dd = ds (u - t0), ds = s - s^2; A = dd.dd - n mdd^2 - p^2 / ss (p = dd.s - n mdd
    # sm), B and C alike: all of them from one (2, 4, K) block of dot products.
    n = u.size
    s = x[2]
    np.multiply(s, s, out=x[1])
    np.subtract(s, x[1], out=x[1])
    np.multiply(x[1], u - kt[1][:, None], out=x[0])
    jac = x[:2]
    m = np.einsum("ikt,t->ik", jac, w)  # (2, K) means of dd and ds
    dots = np.einsum("ikt,jkt->ijk", jac, x)  # (2, 4, K): with dd, ds, s, r
    nm = n * m
    pq = dots[:, 2] - nm * v[0]
    gram = dots[:, :2] - nm[:, None] * m - pq[:, None] * (pq * v[1])
    gram *= 1.0 + _EYE * lam
    return _solve(gram[0, 0], gram[0, 1], gram[1, 1], dots[:, 3], v[2], kt)


def _first_step(yt, best, jac_g, pq_g, abc_g, v, kt, lam) -> np.ndarray:
    """``_gauss_newton``'s step from the grid points ``best`` (K,): what depends on the
    grid point alone comes from ``_grid32``'s tables, so only the gradient is left,
    J.r = J.yt - b (p, q) (r = yt - b (s - mean))."""
    jac = np.take(jac_g, best, axis=1)  # (2, K, T)
    g = np.einsum("ikt,kt->ik", jac, yt)
    g -= np.take(pq_g, best, axis=1) * v[2]
    a_, b_, c_ = np.take(abc_g, best, axis=1)
    damp = 1.0 + lam
    return _solve(a_ * damp, b_, c_ * damp, g, v[2], kt)


def _solve(a_, b_, c_, g: np.ndarray, b: np.ndarray, kt: np.ndarray) -> np.ndarray:
    """kt (2, K) moved by the solution of [A B; B C] z = g / b (z = (dk, -k dt0)),
    within the bounds of k and t0; no move where the system is singular (b = 0: a
    flat column has no (k, t0) to move)."""
    det = (a_ * c_ - b_ * b_) * b
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=det != 0.0)
    z = np.stack([c_, a_]) * g - b_ * g[::-1]  # [C -B; -B A] g
    z *= inv
    z[1] /= -kt[0]  # (dk, -k dt0) -> (dk, dt0)
    z += kt
    return np.minimum(np.maximum(z, _KT_LO), _KT_HI)


def _within_ends(k: np.ndarray, t0: np.ndarray, ends: np.ndarray | None) -> np.ndarray:
    """``sim.data.sigmoid._ends_ok`` in fewer calls: sigmoid(x) = (1 + tanh(x / 2)) / 2,
    so a share of the step is half a difference of tanh at k (c / 2 - t0 / 2) for the
    (4,) half-times c / 2 of ``ends`` (None below 4 frames: no end rule)."""
    if ends is None:
        return np.ones(k.shape, dtype=bool)
    z = np.tanh((ends[:, None] - 0.5 * t0) * k)
    return np.maximum(z[0] - z[1], z[2] - z[3]) <= 2.0 * END_SHARE
