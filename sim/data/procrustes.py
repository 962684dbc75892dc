"""Batched 2D similarity fits (closed-form Procrustes) and generalised Procrustes means.

A 2D similarity (rotation, uniform scale, translation; no reflection) is stored as two
complex numbers: ``x' = c * x + t`` with points read as ``x + 1j * y``, ``c = s * e^(i
theta)``. The least-squares ``c`` has a closed form (the 2D case of Umeyama's SVD
solution), so fitting millions of frames is a few array reductions, no SVD and no loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True, slots=True)
class Similarity:
    """A batch of 2D similarity transforms ``x' = c * x + t`` (complex form).

    Parameters
    ----------
    c : ndarray, shape (...,), complex128
        Scale times ``exp(1j * rotation)``.
    t : ndarray, shape (...,), complex128
        Translation.
    """

    c: np.ndarray
    t: np.ndarray

    @property
    def scale(self) -> np.ndarray:
        """Uniform scale, shape (...,)."""
        return np.abs(self.c)

    @property
    def rotation(self) -> np.ndarray:
        """Rotation in radians (image axes, y down)."""
        return np.angle(self.c)

    @property
    def translation(self) -> np.ndarray:
        """Translation as a real (..., 2) array."""
        return np.stack([self.t.real, self.t.imag], axis=-1)


def to_complex(points: np.ndarray) -> np.ndarray:
    """(..., n, 2) real points -> (..., n) complex128."""
    p = np.asarray(points, dtype=np.float64)
    return p[..., 0] + 1j * p[..., 1]


def to_real(z: np.ndarray, dtype: npt.DTypeLike = np.float64) -> np.ndarray:
    """(..., n) complex points -> (..., n, 2) real array of ``dtype``."""
    out = np.empty(z.shape + (2,), dtype=dtype)
    out[..., 0] = z.real
    out[..., 1] = z.imag
    return out


def fit_similarity(
    src: np.ndarray, dst: np.ndarray, weights: np.ndarray | None = None
) -> Similarity:
    """Least-squares similarity mapping ``src`` onto ``dst``, batched over leading axes.

    Minimises ``sum_j w_j |c * src_j + t - dst_j|^2`` in closed form. A degenerate
    ``src`` (all points equal, or a single point) gets ``c = 1``: translation only.

    Parameters
    ----------
    src, dst : ndarray, shape (..., n, 2)
        Corresponding points; leading axes broadcast against each other.
    weights : ndarray, shape (n,) or (..., n), optional
        Non-negative point weights (default all ones), possibly per batch item.

    Returns
    -------
    Similarity
        ``c`` and ``t`` of shape ``broadcast(src, dst).shape[:-2]``.
    """
    zs, zd = to_complex(src), to_complex(dst)
    if zs.shape[-1] != zd.shape[-1]:
        raise ValueError(f"src and dst need the same point count, got {zs.shape} and {zd.shape}")
    if weights is None:
        w = np.full(zs.shape[-1], 1.0 / zs.shape[-1])
        ms, md = zs @ w, zd @ w
        cs, cd = zs - ms[..., None], zd - md[..., None]
        num = (np.conj(cs) * cd) @ w
        den = (cs.real**2 + cs.imag**2) @ w
    else:
        w = np.asarray(weights, dtype=np.float64)
        w = w / w.sum(axis=-1, keepdims=True)
        ms, md = (zs * w).sum(-1), (zd * w).sum(-1)
        cs, cd = zs - ms[..., None], zd - md[..., None]
        num = (np.conj(cs) * cd * w).sum(-1)
        den = ((cs.real**2 + cs.imag**2) * w).sum(-1)
    ok = den > 1e-12 * (1.0 + np.abs(ms) ** 2)
    c = np.where(ok, num / np.where(ok, den, 1.0), 1.0 + 0j)
    return Similarity(c=c, t=md - c * ms)


def apply_similarity(sim: Similarity, points: np.ndarray) -> np.ndarray:
    """Apply ``sim`` to (..., n, 2) points; ``sim``'s shape broadcasts against ``...``."""
    z = to_complex(points)
    return to_real(sim.c[..., None] * z + sim.t[..., None])


def generalised_procrustes(
    shapes: np.ndarray, reference: np.ndarray, iterations: int = 3, tol: float = 1e-6
) -> tuple[np.ndarray, Similarity]:
    """Generalised Procrustes mean of ``shapes``, anchored to ``reference``.

    Every shape is aligned (one similarity each) to the current mean; the mean of the
    aligned shapes is then itself aligned to ``reference``, which pins the mean's
    position, size and orientation (plain GPA leaves them free and shrinks the mean).

    Parameters
    ----------
    shapes : ndarray, shape (N, n, 2)
    reference : ndarray, shape (n, 2)
        Fixes the frame of the mean; the first iteration aligns to it directly.
    iterations : int
        At most this many re-estimations of the mean (stops early below ``tol`` px).

    Returns
    -------
    mean : ndarray, shape (n, 2), float64
        Mean of the shapes after their final alignment.
    sim : Similarity, shape (N,)
        The transform of each shape onto the mean.
    """
    ref = np.asarray(reference, dtype=np.float64)
    target = ref
    sim = fit_similarity(shapes, target)
    for _ in range(max(iterations, 1)):
        mean = apply_similarity(sim, shapes).mean(axis=0)
        new_target = apply_similarity(fit_similarity(mean, ref), mean)
        shift = float(np.sqrt(((new_target - target) ** 2).sum(-1).mean()))
        target = new_target
        sim = fit_similarity(shapes, target)
        if shift < tol:
            break
    return apply_similarity(sim, shapes).mean(axis=0), sim
