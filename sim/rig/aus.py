"""FACS action units from 68-point landmarks: a non-negative least-squares fit.

Each frame's displacement from the face's own neutral is explained as a non-negative
combination of the AU basis (``sim.rig.basis``): ``d ~ sum_k w_k B_k``, ``w >= 0``,
with a small ridge on the lid AUs. The fit is the joint NNLS optimum over all columns,
found by over-relaxed ADMM (Boyd et al., "Distributed Optimization and Statistical
Learning via ADMM", 2011, sec. 3.4.3 and 4.2) on the unit-diagonal normal equations:
every iteration is one (K, K) matmul with a precomputed inverse and a clip at zero, so
it runs vectorised over frames and faces with no per-frame Python loop. A frame stops
when its last step, which bounds both residuals, falls below ``TOL``.

Exact arithmetic, so a frame's weights never depend on its batch: the matmuls' inputs
are rounded to fixed-point grids (``_DISP_*``, ``_ITER_*``) fine enough for the fit and
coarse enough that every product and partial sum is an integer multiple of one power of
two below 2^53. float64 then adds them exactly in any order, so the BLAS kernel, its blocking,
threads and the batch size cannot change a bit of the result.

Intensities: 1.0 is the basis at full intensity (FACS "E"); OpenFace's 0-5 scale is
``5 * w`` clipped to [0, 5], and an AU counts as present (``_c``) from 1.0 (FACS "A").
Inputs must be head-aligned to the neutral (``align_to_neutral`` for raw tracks).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.rig import basis as rb

#: OpenFace 2's intensity AUs (``AUxx_r``) and presence AUs (``AUxx_c``), its order.
OPENFACE_AU_R: tuple[int, ...] = (1, 2, 4, 5, 6, 7, 9, 10, 12, 14, 15, 17, 20, 23, 25, 26, 45)
OPENFACE_AU_C: tuple[int, ...] = (1, 2, 4, 5, 6, 7, 9, 10, 12, 14, 15, 17, 20, 23, 25, 26, 28, 45)
#: OpenFace-scale intensity from which an AU counts as present (FACS trace "A").
PRESENCE = 1.0
#: Ridge weight, relative to each basis column's squared norm.
RIDGE = 0.05
RIDGE_AUS = frozenset({5, 7, 45})
#: ADMM penalty on the unit-diagonal normal equations, and its over-relaxation (1.5-1.8
#: is Boyd et al.'s advice): about 30 iterations a frame to within 1e-3 of the optimum.
RHO = 0.14
ALPHA = 1.8
#: A frame is done when the scaled weights (``w * sqrt(G_kk)``, face units) of its last
#: ADMM step moved by no more than this (Euclidean length): both residuals are then
#: below it (see ``_admm``).
TOL = 7e-6
#: Iterations at most, the first one that tests frames for convergence (few finish
#: before it), and how often they are tested from there.
MAX_ITERATIONS = 400
FIRST_CHECK = 20
CHECK_EVERY = 4
#: Finished frames leave the working arrays once at most this share of them is left.
COMPACT = 0.8
#: Frames per chunk: keeps the iteration's arrays in cache.
CHUNK = 512
#: ``solve_aus``: faces whose matrices are built together, and frames (over all of
#: them) per ``solve_weights`` call; bounds the memory of long crowd takes.
FACE_GROUP = 64
BATCH_FRAMES = 8 * CHUNK

# Fixed-point grids of the exact matmuls (see the module doc), as powers of two: values
# are clipped to 2^BOUND and rounded to 2^-STEP. Displacements are in face units (|d|
# <= 4, well past any face), scaled weights stay far below 16 (a weight that would not,
# ~50x full intensity, saturates); the matrices' grids follow from what is left of the
# 53 bits (``_exact_grid``).
_DISP_BOUND, _DISP_STEP = 2, 20
_ITER_BOUND, _ITER_STEP = 4, 24
# A step is measured on the iteration's grid, clipped to 2^_STEP_BOUND units (a step that
# long is far from done): K squares below 2^(2 * 20 + 5) add up exactly.
_STEP_BOUND = 20
_MANTISSA = 52


def au_name(au: int) -> str:
    return f"AU{au:02d}"


@dataclass(frozen=True, slots=True)
class Solver:
    """The fit's precomputed matrices for ``n`` faces (see ``make_solver``).

    Attributes
    ----------
    basis : ndarray, shape (n, K, 136)
        The flattened AU basis of each face (its own pixels).
    gram : ndarray, shape (n, K, K)
        ``basis @ basis^T`` plus the lid ridge: the fit minimises
        ``w G w / 2 - w B d`` over ``w >= 0``.
    project : ndarray, shape (n, 136, K)
        Grid-scaled map from rounded displacements to ``alpha`` times the ADMM x-step's
        constant term.
    step : ndarray, shape (n, K, K)
        Grid-scaled ``alpha (rho (G_s + rho I)^-1 - I / 2)`` on the unit-diagonal
        normal equations: one over-relaxed iteration's map of ``|q|`` (see ``_admm``).
    unscale : ndarray, shape (n, K)
        Scaled weights to weights: ``1 / sqrt(diag G)`` in face units.
    to_units : ndarray, shape (n,)
        Pixels to face units (``1 / |c|`` of ``basis.to_face_units``).
    """

    basis: np.ndarray
    gram: np.ndarray
    project: np.ndarray
    step: np.ndarray
    unscale: np.ndarray
    to_units: np.ndarray

    @property
    def n_faces(self) -> int:
        return self.basis.shape[0]


def _exact_grid(m: np.ndarray, terms: int, bound: int, scale: int) -> np.ndarray:
    """``m`` (n, a, b) rounded so that ``x @ m`` is exact for integer ``x`` with
    ``|x| <= 2^bound`` summed over ``terms`` terms; returned times ``2^scale`` (exact).

    Every product is then an integer multiple of the matrix's grid step and every
    partial sum stays below 2^_MANTISSA of them, so float64 adds them without rounding.
    """
    top = np.abs(m).max(axis=(1, 2), keepdims=True)
    e = _MANTISSA - bound - np.ceil(np.log2(terms)) - np.ceil(np.log2(top))
    grid = np.exp2(e)
    return np.rint(m * grid) / grid * np.exp2(scale)


def make_solver(neutral: np.ndarray) -> Solver:
    """Precompute the fit for neutrals of shape (n, 68, 2) (or one (68, 2)).

    A face's matrices do not depend on the faces beside it (tested): the basis fits each
    face's units alone, and the rest is elementwise or one BLAS/LAPACK call per face of
    the same shape.
    """
    neutral = np.asarray(neutral, dtype=np.float64).reshape(-1, 68, 2)
    n = len(neutral)
    b = rb.au_basis(neutral).reshape(n, rb.K, 136)
    gram = b @ b.transpose(0, 2, 1)
    # A small ridge on the lid AUs: AU5 lifts the lid that AU45 and AU7 lower, and
    # tracker jitter would otherwise be read as large opposing pairs.
    ridge = np.array([RIDGE if au in RIDGE_AUS else 0.0 for au, _ in rb.COLUMNS])
    gram = gram + np.eye(rb.K) * ridge * np.diagonal(gram, axis1=1, axis2=2)[:, None, :]
    # face units make the grids independent of the image size
    _, c = rb.to_face_units(neutral)
    to_units = 1.0 / np.abs(c)
    units = b * to_units[:, None, None]
    diag = np.sqrt(np.diagonal(gram, axis1=1, axis2=2)) * to_units[:, None]  # (n, K)
    scaled = gram * (to_units[:, None, None] ** 2) / (diag[:, :, None] * diag[:, None, :])
    inverse = np.linalg.inv(scaled + RHO * np.eye(rb.K))  # (n, K, K), symmetric
    # x-step constant: inverse @ (B d / diag), as rows: d @ (B^T / diag) @ inverse,
    # from displacements on the 2^-_DISP_STEP grid to the iteration's 2^-_ITER_STEP grid
    project = (units.transpose(0, 2, 1) / diag[:, None, :]) @ inverse
    return Solver(
        basis=b,
        gram=gram,
        project=_exact_grid(
            ALPHA * project, 136, _DISP_BOUND + _DISP_STEP, _ITER_STEP - _DISP_STEP
        ),
        step=_exact_grid(
            ALPHA * (RHO * inverse - np.eye(rb.K) / 2), rb.K, _ITER_BOUND + _ITER_STEP, 0
        ),
        unscale=np.exp2(-_ITER_STEP) / diag,
        to_units=to_units,
    )


def solve_weights(disp: np.ndarray, solver: Solver) -> np.ndarray:
    """AU weights of neutral-relative displacements.

    Parameters
    ----------
    disp : ndarray, shape (n, T, 68, 2)
        Each face's aligned frames minus its neutral (``n`` = ``solver.n_faces``).
    solver : Solver

    Returns
    -------
    ndarray, shape (n, T, K), float64
        Non-negative weights per basis column (``basis.COLUMNS``), 1.0 = full intensity.
        A frame's weights depend on that frame and face only, bit for bit.
    """
    disp = np.asarray(disp)
    n, t = disp.shape[:2]
    if disp.shape[2:] != (68, 2) or n != solver.n_faces:
        raise ValueError(
            f"expected displacements of shape ({solver.n_faces}, T, 68, 2), got {disp.shape}"
        )
    out = np.empty((n, t, rb.K))
    limit = 2.0 ** (_DISP_BOUND + _DISP_STEP)
    # face units on the 2^-_DISP_STEP grid; scaling by a power of two is exact, so one
    # multiply by ``to_units * 2^_DISP_STEP`` gives the bits of the two
    scale = (solver.to_units * 2.0**_DISP_STEP)[:, None, None]
    for lo in range(0, t, CHUNK):
        d = np.multiply(disp[:, lo : lo + CHUNK].reshape(n, -1, 136), scale)  # float64
        np.clip(d, -limit, limit, out=d)
        const = np.rint(d, out=d) @ solver.project  # exact: integers times the grid
        out[:, lo : lo + CHUNK] = _admm(const, solver) * solver.unscale[:, None, :]
    return out


def _admm(const: np.ndarray, solver: Solver) -> np.ndarray:
    """Scaled NNLS weights (n, t, K), in 2^-_ITER_STEP units, from the x-step constant.

    Over-relaxed ADMM for ``min |.|^2 s.t. w >= 0`` with ``z = max(q, 0)`` and the scaled
    dual ``u = min(q, 0)`` kept in one array ``q``: then ``z - u = |q|``, so an iteration
    is ``x = c + rho M |q|`` and ``q += alpha (x - z)``. With ``z = (q + |q|) / 2`` that
    is ``q' = (1 - alpha / 2) q + alpha c + alpha (rho M - I / 2) |q|``: ``const`` is
    ``alpha c``, ``solver.step`` the matrix, and ``|q|`` is rounded onto the integer
    grid (exact matmul), which moves ``z`` by half a grid unit at most (and clipped at
    2^(_ITER_BOUND + _ITER_STEP), which no face's weights reach). The step
    ``q' - q`` bounds both residuals: the primal one is ``step / alpha`` and ``z``
    moves by at most ``|step|``, so a frame is done when its step is no longer than
    ``TOL``. Rows (frames) every face has finished leave the working arrays; a
    finished face's row keeps its value in ``out``.
    """
    n, t, k = const.shape
    out = np.zeros((n, t, k))
    rows = np.arange(t)
    live = np.ones((n, t), dtype=bool)  # per face and working row: still iterating
    tol = (TOL * 2.0**_ITER_STEP) ** 2
    limit = 2.0 ** (_ITER_BOUND + _ITER_STEP)
    step_limit = 2.0**_STEP_BOUND
    keep_q = 1.0 - ALPHA / 2
    ones = np.ones(k)
    q = np.zeros_like(const)
    a, x = np.empty_like(q), np.empty_like(q)
    for it in range(1, MAX_ITERATIONS + 1):
        np.abs(q, out=a)
        np.minimum(a, limit, out=a)
        np.matmul(np.rint(a, out=a), solver.step, out=x)  # exact: integers times the grid
        x += const
        last = it == MAX_ITERATIONS
        check = last or (it >= FIRST_CHECK and (it - FIRST_CHECK) % CHECK_EVERY == 0)
        if check:
            np.multiply(q, keep_q - 1.0, out=a)
            a += x  # the step q' - q
        q *= keep_q
        q += x
        if not check:
            continue
        # the step's squared length by a matmul (a max over K per row costs 5 passes),
        # exact like the iteration's: integers below 2^_STEP_BOUND squared and summed
        np.clip(a, -step_limit, step_limit, out=a)
        np.rint(a, out=a)
        new = live & (np.multiply(a, a, out=a) @ ones <= tol) if not last else live
        f, r = np.nonzero(new)
        out[f, rows[r]] = np.maximum(q[f, r], 0.0)
        live &= ~new
        keep = live.any(axis=0)
        left = np.count_nonzero(keep)
        if not left:
            break
        if left <= COMPACT * len(rows):  # finished rows leave (a copy) once enough have
            rows, live = rows[keep], live[:, keep]
            q, const = q[:, keep], const[:, keep]
            a, x = np.empty_like(q), np.empty_like(q)
    return out


def solve_aus(frames: np.ndarray, neutral: np.ndarray) -> np.ndarray:
    """AU weights of aligned landmark frames.

    Each face's matrices are built once (one solver for all when the faces share one
    neutral), and the frames are solved in batches of at most ``BATCH_FRAMES``; a frame's
    weights do not depend on the batch (``solve_weights``), so any cut of the faces or
    the frames, a bake chunk's included, gives the same bits.

    Parameters
    ----------
    frames : ndarray, shape (..., T, 68, 2)
        Frames head-aligned to their neutral (same frame and size as ``neutral``).
    neutral : ndarray, shape (..., 68, 2)
        One neutral per leading index (the face at rest).

    Returns
    -------
    ndarray, shape (..., T, K)
        Weights per basis column, 1.0 = full intensity.
    """
    frames = np.asarray(frames)  # float32 tracks stay float32 until a batch is solved
    neutral = np.asarray(neutral, dtype=np.float64)
    if frames.ndim < 3 or frames.shape[-2:] != (68, 2):
        raise ValueError(f"expected frames of shape (..., T, 68, 2), got {frames.shape}")
    lead, t = frames.shape[:-3], frames.shape[-3]
    neutral = np.broadcast_to(neutral, (*lead, 68, 2)).reshape(-1, 68, 2)
    flat = frames.reshape(-1, t, 68, 2)
    n = flat.shape[0]
    out = np.empty((n, t, rb.K))
    shared = make_solver(neutral[0]) if n > 1 and (neutral == neutral[0]).all() else None
    for f0 in range(0, n, FACE_GROUP):
        f1 = min(n, f0 + FACE_GROUP)
        solver = shared if shared is not None else make_solver(neutral[f0:f1])
        step = max(1, BATCH_FRAMES // (f1 - f0))
        for lo in range(0, t, step):
            disp = flat[f0:f1, lo : lo + step] - neutral[f0:f1, None]  # float64
            if shared is not None:  # the faces' frames as one face's
                disp = disp.reshape(1, -1, 68, 2)
            out[f0:f1, lo : lo + step] = solve_weights(disp, solver).reshape(f1 - f0, -1, rb.K)
    return out.reshape(*lead, t, rb.K)


def resynthesise(weights: np.ndarray, neutral: np.ndarray) -> np.ndarray:
    """Landmarks from AU weights: ``neutral + weights @ basis``, shape (..., T, 68, 2)."""
    b = rb.au_basis(neutral)  # (..., K, 68, 2)
    flat = b.reshape(*b.shape[:-3], 1, rb.K, 136)
    d = (np.asarray(weights)[..., None, :] @ flat)[..., 0, :]
    return np.asarray(neutral)[..., None, :, :] + d.reshape(*d.shape[:-1], 68, 2)


def bilateral(weights: np.ndarray) -> np.ndarray:
    """Per-AU intensity (0..1 scale) from sided weights: the stronger side.

    Returns shape (..., len(basis.BASIS_AUS)), in ``BASIS_AUS`` order. FACS scores a
    one-sided AU at its intensity, so the stronger side is the AU's intensity.
    """
    w = np.asarray(weights)
    cols = []
    for au in rb.BASIS_AUS:
        if au in rb.BILATERAL_ONLY:
            cols.append(w[..., rb.COLUMN_INDEX[(au, "B")]])
        else:
            cols.append(
                np.maximum(w[..., rb.COLUMN_INDEX[(au, "R")]], w[..., rb.COLUMN_INDEX[(au, "L")]])
            )
    return np.stack(cols, axis=-1)


def lip_gap(frames: np.ndarray, neutral: np.ndarray) -> np.ndarray:
    """How far the lips are parted beyond the neutral, in face units, shape (..., T)."""
    _, c = rb.to_face_units(np.asarray(neutral, dtype=np.float64).reshape(-1, 68, 2))
    scale = np.abs(c).reshape(np.shape(neutral)[:-2])
    inner = np.asarray(frames)[..., [67, 66, 65], 1] - np.asarray(frames)[..., [61, 62, 63], 1]
    rest = (
        np.asarray(neutral)[..., None, [67, 66, 65], 1]
        - np.asarray(neutral)[..., None, [61, 62, 63], 1]
    )
    return np.maximum(inner - rest, 0.0).mean(-1) / np.asarray(scale)[..., None]


#: Lip gap (face units) read as AU25 at full intensity: the gap the full jaw drop gives.
LIP_GAP_FULL = 0.08


def openface_aus(
    weights: np.ndarray, gap: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """OpenFace's AU columns from sided weights.

    Parameters
    ----------
    weights : ndarray, shape (..., K)
    gap : ndarray, shape (...), optional
        ``lip_gap`` of the same frames: AU25 (lips part) is the larger of its fitted
        field (the lips parted without the jaw) and the gap (parted by the jaw too, as
        FACS scores 25 with 26).

    Returns
    -------
    r : ndarray, shape (..., 17)
        Intensities 0-5 in ``OPENFACE_AU_R`` order; AU17, which the basis has no field
        for, is 0.
    c : ndarray, shape (..., 18)
        Presence 0/1 in ``OPENFACE_AU_C`` order (AU28 always 0).
    """
    per_au = dict(zip(rb.BASIS_AUS, np.moveaxis(bilateral(weights), -1, 0), strict=True))
    zero = np.zeros(np.shape(weights)[:-1])
    if gap is not None:
        per_au[25] = np.maximum(per_au[25], np.asarray(gap) / LIP_GAP_FULL)
    r = np.stack([np.clip(5.0 * per_au.get(au, zero), 0.0, 5.0) for au in OPENFACE_AU_R], -1)
    by_au = dict(zip(OPENFACE_AU_R, np.moveaxis(r, -1, 0), strict=True))
    c = np.stack([(by_au.get(au, zero) >= PRESENCE).astype(np.float64) for au in OPENFACE_AU_C], -1)
    return r, c


def align_to_neutral(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Remove head motion from a raw track (pixels), relative to its first frame.

    The same alignment as database preparation (``prepare.remove_head_motion``: a
    similarity on the stable landmarks, reweighted and smoothed over time).

    Parameters
    ----------
    frames : ndarray, shape (T, 68, 2)

    Returns
    -------
    aligned : ndarray, shape (T, 68, 2)
        Frames mapped onto the first frame's head position and size.
    neutral : ndarray, shape (68, 2)
        The first aligned frame, the face's neutral.
    head : ndarray, shape (T, 4)
        The head motion removed, per frame: roll (radians, y down, clockwise on
        screen), scale, x and y shift of the face centre (pixels).
    """
    from sim.data.prepare import STABLE_LANDMARKS, remove_head_motion
    from sim.data.procrustes import fit_similarity

    frames = np.asarray(frames, dtype=np.float64)
    aligned = remove_head_motion(frames, window=0)
    anchors = list(STABLE_LANDMARKS)
    sim = fit_similarity(aligned[:, anchors], frames[:, anchors])  # neutral frame -> raw
    centre = aligned[0].mean(axis=0)
    moved = sim.c * (centre[0] + 1j * centre[1]) + sim.t - (centre[0] + 1j * centre[1])
    head = np.stack([sim.rotation, sim.scale, moved.real, moved.imag], axis=-1)
    return aligned, aligned[0].copy(), head


def iod(neutral: np.ndarray) -> np.ndarray:
    """Inter-ocular distance (outer eye corners 36-45) of (..., 68, 2) faces, shape (...)."""
    n = np.asarray(neutral)
    return np.linalg.norm(n[..., 45, :] - n[..., 36, :], axis=-1)
