"""FACS action units from 68-point landmarks: a per-region non-negative least-squares fit.

Each frame's displacement from the face's own neutral is explained as a non-negative
combination of the AU basis (``sim.rig.basis``): ``d ~ sum_k w_k B_k``, ``w >= 0``.
The AUs are grouped by the region they mainly move, and each side of the face is its
own block (``basis.blocks``); the fit is block coordinate descent on the joint least
squares: each block in turn is solved *exactly* given the others, by evaluating the
least-squares solution of every subset of its AUs (at most 2^6 here) and keeping the
feasible one of least residual, which is the block's NNLS optimum. All of it runs on
the normal equations (``B^T d`` and ``B^T B``), vectorised over frames and faces:
no per-frame Python loop.

Intensities: 1.0 is the basis at full intensity (FACS "E"); OpenFace's 0-5 scale is
``5 * w`` clipped to [0, 5], and an AU counts as present (``_c``) from 1.0 (FACS "A").
Inputs must be head-aligned to the neutral (``align_to_neutral`` for raw tracks).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

from sim.rig import basis as rb

#: OpenFace 2's intensity AUs (``AUxx_r``) and presence AUs (``AUxx_c``), its order.
OPENFACE_AU_R: tuple[int, ...] = (1, 2, 4, 5, 6, 7, 9, 10, 12, 14, 15, 17, 20, 23, 25, 26, 45)
OPENFACE_AU_C: tuple[int, ...] = (1, 2, 4, 5, 6, 7, 9, 10, 12, 14, 15, 17, 20, 23, 25, 26, 28, 45)
#: OpenFace-scale intensity from which an AU counts as present (FACS trace "A").
PRESENCE = 1.0
#: Block coordinate-descent sweeps at most (later sweeps change weights by < 1e-3).
SWEEPS = 10
#: Ridge weight, relative to each basis column's squared norm.
RIDGE = 0.05
RIDGE_AUS = frozenset({5, 7, 45})
#: A subset's solution counts as non-negative down to this (float32 rounding).
FEASIBLE_TOL = 1e-5
#: Over-relaxation of the later sweeps (projected SOR): the two sides of the face share
#: the midline landmarks, and plain block descent converges slowly across them.
RELAX = 1.3
#: A sweep that changes no weight by more than this ends the descent.
CONVERGED = 1e-3
#: Frames per chunk: keeps the per-subset arrays in cache.
CHUNK = 2048


def au_name(au: int) -> str:
    return f"AU{au:02d}"


@dataclass(frozen=True, slots=True)
class Block:
    """One block of the fit (a region on one side) for ``n`` faces.

    Attributes
    ----------
    cols : ndarray, shape (Kb,)
        Its basis columns.
    masks : ndarray, shape (S, Kb), bool
        Every subset of its columns (S = 2^Kb; subset 0 is the empty one).
    solve : ndarray, shape (n, Kb, Kb * S)
        ``c_b @ solve`` reshaped to (Kb, S) holds every subset's least-squares solution
        (zeros outside the subset).
    quad : ndarray, shape (n, Kb * Kb, S)
        ``outer(c_b, c_b) @ quad``: every subset's ``c_S^T G_S^-1 c_S``, the residual
        its solution removes.
    inverse : ndarray, shape (n, S, Kb, Kb)
        The subsets' padded inverses ``G_S^-1`` (for re-checking a known subset).
    gram : ndarray, shape (n, Kb, Kb)
    """

    cols: np.ndarray
    masks: np.ndarray
    solve: np.ndarray
    quad: np.ndarray
    inverse: np.ndarray
    gram: np.ndarray


@dataclass(frozen=True, slots=True)
class Solver:
    """The fit's precomputed matrices for ``n`` faces (see ``make_solver``).

    Attributes
    ----------
    basis : ndarray, shape (n, K, 136)
        The flattened AU basis of each face.
    gram : ndarray, shape (n, K, K)
        ``basis @ basis^T`` (plus the lid ridge).
    blocks : list of Block
    """

    basis: np.ndarray
    gram: np.ndarray
    blocks: list[Block]

    @property
    def n_faces(self) -> int:
        return self.basis.shape[0]


def make_solver(neutral: np.ndarray) -> Solver:
    """Precompute the fit for neutrals of shape (n, 68, 2) (or one (68, 2))."""
    neutral = np.asarray(neutral, dtype=np.float64).reshape(-1, 68, 2)
    n = len(neutral)
    b = rb.au_basis(neutral).reshape(n, rb.K, 136)
    gram = b @ b.transpose(0, 2, 1)
    # A small ridge on the lid AUs: AU5 lifts the lid that AU45 and AU7 lower, and
    # tracker jitter would otherwise be read as large opposing pairs.
    ridge = np.array([RIDGE if au in RIDGE_AUS else 0.0 for au, _ in rb.COLUMNS])
    gram = gram + np.eye(rb.K) * ridge * np.diagonal(gram, axis1=1, axis2=2)[:, None, :]
    # the fit runs in float32 (twice the speed); weights are 0..1, so rounding is ~1e-6
    f32 = np.float32
    out = []
    for cols in rb.blocks():
        kb = len(cols)
        g = gram[:, cols][:, :, cols]  # (n, Kb, Kb)
        masks = np.array(list(product((0, 1), repeat=kb)), dtype=bool)  # (S, Kb)
        inv = np.zeros((n, masks.shape[0], kb, kb))
        for s, m in enumerate(masks):
            idx = np.flatnonzero(m)
            if idx.size:
                inv[:, s, idx[:, None], idx[None, :]] = np.linalg.inv(g[:, idx][:, :, idx])
        # x_S = G_S^-1 c (symmetric), laid out so the subset axis is last: the
        # feasibility test then runs over contiguous rows
        flat = inv.transpose(0, 2, 3, 1).reshape(n, kb, kb * masks.shape[0])
        quad = inv.transpose(0, 2, 3, 1).reshape(n, kb * kb, masks.shape[0])
        out.append(
            Block(cols, masks, flat.astype(f32), quad.astype(f32), inv.astype(f32), g.astype(f32))
        )
    return Solver(basis=b, gram=gram.astype(f32), blocks=out)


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
    """
    disp = np.asarray(disp, dtype=np.float64)
    n, t = disp.shape[:2]
    if disp.shape[2:] != (68, 2) or n != solver.n_faces:
        raise ValueError(
            f"expected displacements of shape ({solver.n_faces}, T, 68, 2), got {disp.shape}"
        )
    out = np.empty((n, t, rb.K))
    bt = solver.basis.transpose(0, 2, 1)  # (n, 136, K)
    for lo in range(0, t, CHUNK):
        c = (disp[:, lo : lo + CHUNK].reshape(n, -1, 136) @ bt).astype(np.float32)
        out[:, lo : lo + CHUNK] = _block_descent(c, solver)
    return out


def _enumerate(rhs: np.ndarray, block: Block) -> tuple[np.ndarray, np.ndarray]:
    """Exact block NNLS by trying every subset: (n, t, Kb) -> weights and subset index."""
    kb = len(block.cols)
    x = (rhs @ block.solve).reshape(*rhs.shape[:-1], kb, -1)  # (n, t, Kb, S)
    ok = x[..., 0, :] >= -FEASIBLE_TOL  # (n, t, S): all of a subset's weights >= 0
    for k in range(1, kb):  # a loop over Kb rows beats a strided reduce
        ok &= x[..., k, :] >= -FEASIBLE_TOL
    outer = (rhs[..., :, None] * rhs[..., None, :]).reshape(*rhs.shape[:-1], kb * kb)
    score = outer @ block.quad  # >= 0: the residual each subset's solution removes
    # an infeasible subset scores 0, as the (always feasible) empty subset 0 does, and
    # argmax keeps the first of equal scores
    best = np.argmax(score * ok, axis=-1)
    return np.take_along_axis(x, best[..., None, None], axis=-1)[..., 0], best


def _recheck(rhs: np.ndarray, block: Block, best: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Re-solve on the last sweep's subsets; returns weights and where that stays optimal.

    A subset's solution is the block's NNLS optimum when it is non-negative and no
    column outside it would lower the residual (KKT: gradient <= 0 there).
    """
    n = rhs.shape[0]
    inv = block.inverse[np.arange(n)[:, None], best]  # (n, t, Kb, Kb)
    x = np.einsum("ntk,ntkj->ntj", rhs, inv)
    grad = rhs - x @ block.gram  # (n, t, Kb); gram symmetric
    inside = block.masks[best]
    ok = np.where(inside, x >= -FEASIBLE_TOL, grad <= FEASIBLE_TOL * (1 + np.abs(rhs))).all(-1)
    return x, ok


def _block_descent(c: np.ndarray, solver: Solver) -> np.ndarray:
    """Block coordinate descent on ``min |d - w B|^2, w >= 0`` from ``c = B d``.

    After each sweep, frames whose weights moved less than ``CONVERGED`` are done; the
    next sweep runs on the others only.
    """
    n, t, _ = c.shape
    w = np.zeros_like(c)
    subsets: list[np.ndarray | None] = [None] * len(solver.blocks)
    todo = np.arange(t)
    for sweep in range(SWEEPS):
        whole = todo.size == t
        cc, ww = (c, w) if whole else (c[:, todo], w[:, todo])
        ss = subsets if whole else [None if x is None else x[:, todo] for x in subsets]
        before = ww.copy()
        _sweep(cc, ww, ss, solver, relax=RELAX if sweep else 1.0)
        if whole:
            w, subsets = ww, ss
        else:
            w[:, todo] = ww
            for k, x in enumerate(ss):
                if x is not None:
                    subsets[k][:, todo] = x
        todo = todo[np.abs(ww - before).max(axis=(0, 2)) >= CONVERGED]
        if todo.size == 0:
            break
    return np.maximum(w, 0.0)


def _sweep(
    c: np.ndarray, w: np.ndarray, subsets: list[np.ndarray | None], solver: Solver, relax: float
) -> None:
    """One pass over the blocks, updating ``w`` and each block's subsets in place."""
    gram = solver.gram
    for b, block in enumerate(solver.blocks):
        cols = block.cols
        old = w[..., cols].copy()
        # the block's right-hand side given every other block's current weights
        w[..., cols] = 0.0
        rhs = c[..., cols] - w @ gram[:, :, cols]  # (n, t, Kb)
        if len(cols) == 1:  # one AU: the clipped 1D least squares
            x = np.maximum(rhs / block.gram[:, :, 0][:, None], 0.0)
        else:  # most frames keep last sweep's subset: only the others are searched
            if subsets[b] is None:  # first sweep: guess the unconstrained solution's support
                full = rhs @ block.inverse[:, -1]  # subset S-1 holds every column
                bits = 1 << np.arange(len(cols) - 1, -1, -1)  # product() order of masks
                subsets[b] = ((full > 0) * bits).sum(-1)
            x, ok = _recheck(rhs, block, subsets[b])
            redo = np.nonzero(~ok)
            if redo[0].size and solver.n_faces == 1:
                xr, br = _enumerate(rhs[redo][None], block)
                x[redo], subsets[b][redo] = xr[0], br[0]
            elif redo[0].size:
                x, subsets[b] = _enumerate(rhs, block)
        w[..., cols] = x if relax == 1.0 else np.maximum(old + relax * (x - old), 0.0)


def solve_aus(frames: np.ndarray, neutral: np.ndarray) -> np.ndarray:
    """AU weights of aligned landmark frames.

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
    frames = np.asarray(frames)  # float32 tracks stay float32 until a chunk is solved
    neutral = np.asarray(neutral, dtype=np.float64)
    if frames.ndim < 3 or frames.shape[-2:] != (68, 2):
        raise ValueError(f"expected frames of shape (..., T, 68, 2), got {frames.shape}")
    lead, t = frames.shape[:-3], frames.shape[-3]
    neutral = np.broadcast_to(neutral, (*lead, 68, 2)).reshape(-1, 68, 2)
    flat = frames.reshape(-1, t, 68, 2)
    solver = make_solver(neutral)
    out = np.empty((flat.shape[0], t, rb.K))
    step = max(CHUNK, CHUNK * 64 // flat.shape[0])  # bounded memory for long crowd takes
    for lo in range(0, t, step):
        disp = flat[:, lo : lo + step].astype(np.float64) - neutral[:, None]
        out[:, lo : lo + step] = solve_weights(disp, solver)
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
