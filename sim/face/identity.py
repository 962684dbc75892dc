"""Per-character identities: a neutral face of one's own and per-region retargeting.

An identity bank holds K neutral faces in the motion graphs' mean-face frame (the
prepared database's pixels) and, per facial region, the 2x2 linear map that carries a
displacement synthesised on the mean face onto that identity: the least-squares
linear map of the region's centred neutral from the mean face to the identity, so a
smile is wider on a wide mouth and taller on a tall one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.data import face_model as fm
from sim.data.procrustes import apply_similarity, fit_similarity
from sim.motion.regions import DEFAULT_REGIONS

#: Singular values of a region's retargeting map are kept in this range: a tracked
#: face with a collapsed region must not blow a displacement up.
RETARGET_GAIN = (0.6, 1.6)


@dataclass(slots=True)
class IdentityBank:
    """K identities.

    Attributes
    ----------
    neutral : ndarray, shape (K, L, 2), float32
        Neutral faces in the mean face's frame (pixels of the prepared database).
    retarget : ndarray, shape (K, R, 2, 2), float32
        Per-region map applied to displacements: ``d_id = retarget[r] @ d_mean``, for
        the regions ``regions`` (landmark index arrays) in order.
    regions : tuple of ndarray
    """

    neutral: np.ndarray
    retarget: np.ndarray
    regions: tuple[np.ndarray, ...]

    def __len__(self) -> int:
        return len(self.neutral)


def align_to(faces: np.ndarray, mean: np.ndarray) -> np.ndarray:
    """Similarity-align faces (K, L, 2) onto ``mean`` (L, 2): same place, size and roll."""
    return apply_similarity(fit_similarity(faces, mean[None]), faces).astype(np.float32)


def region_list(n_landmarks: int) -> tuple[np.ndarray, ...]:
    """The landmark index arrays retargeted one map each (the paper's five regions)."""
    if n_landmarks != 68:
        return (np.arange(n_landmarks),)
    return tuple(np.asarray(idx) for idx in DEFAULT_REGIONS.values())


def retarget_maps(
    neutral: np.ndarray, mean: np.ndarray, regions: tuple[np.ndarray, ...]
) -> np.ndarray:
    """Per-region displacement maps from ``mean`` onto each identity.

    Parameters
    ----------
    neutral : ndarray, shape (K, L, 2)
        Identity neutrals, already aligned onto ``mean``.
    mean : ndarray, shape (L, 2)
    regions : landmark index arrays (``region_list``).

    Returns
    -------
    ndarray, shape (K, R, 2, 2), float32
        The least-squares linear map of each region's centred neutral, mean -> identity
        (ridge towards the region's uniform scale; singular values in ``RETARGET_GAIN``).
    """
    neutral = np.asarray(neutral, np.float64)
    mean = np.asarray(mean, np.float64)
    out = np.zeros((len(neutral), len(regions), 2, 2))
    for r, idx in enumerate(regions):
        x = mean[idx] - mean[idx].mean(0)  # (Lr, 2)
        y = neutral[:, idx] - neutral[:, idx].mean(1, keepdims=True)  # (K, Lr, 2)
        if (x**2).sum() < 1e-9 * len(idx):
            out[:, r] = np.eye(2)  # a collapsed mean region (stand-in graphs): move as is
            continue
        s = np.sqrt((y**2).sum((1, 2)) / (x**2).sum())  # (K,) uniform scale
        ridge = 0.05 * (x**2).sum() / len(idx)
        gram = x.T @ x + ridge * np.eye(2)
        rhs = np.einsum("li,klj->kij", x, y) + ridge * s[:, None, None] * np.eye(2)
        a = np.linalg.solve(gram[None], rhs).transpose(0, 2, 1)  # (K, 2, 2): y = a @ x
        out[:, r] = clip_gain(a)
    return out.astype(np.float32)


def clip_gain(a: np.ndarray) -> np.ndarray:
    """``a`` (K, 2, 2) float64 with its singular values clipped to ``RETARGET_GAIN``.

    The result, cast to float32, is bit for bit that of the SVD route
    ``u @ (clip(s) * vt)`` (LAPACK, one call per matrix: most of a big build). A map
    whose singular values (closed form for 2x2) sit inside the range with a margin,
    and whose entries are not within ``_F32_SLACK`` of a float32 rounding boundary, is
    returned as it is: the SVD route would give it back within about 1e-15 of
    ``|a|``, which rounds to the same float32. Only the others go through the SVD.
    """
    p, q, r, t = a[:, 0, 0], a[:, 0, 1], a[:, 1, 0], a[:, 1, 1]
    big = 0.5 * np.hypot(p + t, q - r)  # s1 = big + small, s2 = |big - small|
    small = 0.5 * np.hypot(p - t, q + r)
    lo, hi = RETARGET_GAIN
    inside = (np.abs(big - small) > lo + _GAIN_MARGIN) & (big + small < hi - _GAIN_MARGIN)
    slack = _F32_SLACK * np.abs(a).max(axis=(1, 2), keepdims=True)
    steady = ((a - slack).astype(np.float32) == (a + slack).astype(np.float32)).all(axis=(1, 2))
    out = a.copy()
    svd = np.flatnonzero(~(inside & steady))
    if svd.size:
        u, sv, vt = np.linalg.svd(a[svd])
        out[svd] = u @ (np.clip(sv, lo, hi)[..., None] * vt)
    return out


#: Singular values this close to a ``RETARGET_GAIN`` bound take the SVD route (the
#: closed form is good to about 1e-15).
_GAIN_MARGIN = 1e-9
#: Relative distance (of a map's largest entry) an entry must keep from a float32
#: rounding boundary to skip the SVD route (which moves it by about 1e-15).
_F32_SLACK = 1e-12


def bank_from_faces(faces: np.ndarray, mean: np.ndarray) -> IdentityBank:
    """Identities from given neutral faces (K, 68, 2), any frame (aligned onto ``mean``)."""
    neutral = align_to(np.asarray(faces, np.float64), np.asarray(mean, np.float64))
    regions = region_list(neutral.shape[1])
    return IdentityBank(neutral, retarget_maps(neutral, mean, regions), regions)


def sample_faces(rng: np.random.Generator, k: int, mean: np.ndarray) -> np.ndarray:
    """K neutral faces with the spread and asymmetry of real people, in ``mean``'s frame.

    The database's face model (``face_model.sample_neutrals``, the same model that
    draws the built-in database's subjects); the model's mean face is placed on
    ``mean`` (68, 2) by one similarity, so each identity keeps its own size, shape and
    asymmetry relative to it.
    """
    faces = fm.sample_neutrals(rng, k)
    model_mean = fm.mean_neutral()[None]
    place = fit_similarity(model_mean, np.asarray(mean, np.float64)[None])
    return apply_similarity(place, faces)


#: Faces built per block by ``crowd_identities``: a block's float64 temporaries stay in
#: cache (a whole million-face crowd in float64 at once is gigabytes of page faults).
BLOCK = 1024


def crowd_identities(
    rng: np.random.Generator,
    n: int,
    mean: np.ndarray,
    given: dict[int, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Every character's neutral face and retargeting maps, built block by block.

    The same values, bit for bit, as ``sample_faces`` (drawn from ``rng`` in its
    order), faces ``given`` in their rows (``align_to``), cast to float32, then
    ``retarget_maps``: every draw is made first, then each block of ``BLOCK`` faces is
    built, placed and retargeted on its own (``CrowdIdentities``, made at once).

    Parameters
    ----------
    rng : draws ``n`` faces (68 landmarks; other layouts are the mean face).
    n : characters.
    mean : ndarray, shape (L, 2)
    given : row -> a neutral face (68, 2) in any frame, for the rows it names.

    Returns
    -------
    neutral : ndarray, shape (n, L, 2), float32
    retarget : ndarray, shape (n, R, 2, 2), float32
    """
    ids = CrowdIdentities(rng, n, mean, given)
    neutral = ids.neutral()
    return neutral, ids.retarget(neutral)


class CrowdIdentities:
    """``crowd_identities``' draws, made now; its faces, made when asked for.

    The draws advance ``rng`` as ``crowd_identities`` does (so every later draw of the
    world is the same), but only the generator states of each block are kept
    (``sim.data.replay``): a million faces cost a few kilobytes until someone reads
    their landmarks, and the build does not pay for building them.

    Parameters
    ----------
    rng, n, mean, given : as ``crowd_identities``.
    """

    def __init__(
        self,
        rng: np.random.Generator,
        n: int,
        mean: np.ndarray,
        given: dict[int, np.ndarray] | None = None,
    ) -> None:
        self.n = int(n)
        self.mean = np.asarray(mean, np.float32)
        self.regions = region_list(self.mean.shape[0])
        self.given = dict(given or {})
        # drawn now: replayed block by block when the faces are made
        self.draws = fm.neutral_draws(rng, n, BLOCK) if self.mean.shape[0] == 68 else None

    def neutral(self) -> np.ndarray:
        """(n, L, 2) float32: every face's neutral (a fresh array)."""
        mean32 = self.mean
        neutral = np.empty((self.n, *mean32.shape), np.float32)
        if self.draws is not None:
            draws = self.draws
            place = fit_similarity(fm.mean_neutral()[None], mean32.astype(np.float64)[None])
            for k in range(draws.blocks):
                faces = fm.neutrals_from(draws.block(k))
                neutral[draws.rows(k)] = apply_similarity(place, faces)
        else:
            neutral[:] = mean32
        if self.given:
            rows = np.array(sorted(self.given))
            neutral[rows] = align_to(np.stack([self.given[r] for r in rows]), mean32)
        return neutral

    def retarget(self, neutral: np.ndarray) -> np.ndarray:
        """(n, R, 2, 2) float32: the retargeting maps of ``neutral`` (``self.neutral()``)."""
        out = np.empty((self.n, len(self.regions), 2, 2), np.float32)
        for a in range(0, self.n, BLOCK):
            out[a : a + BLOCK] = retarget_maps(neutral[a : a + BLOCK], self.mean, self.regions)
        return out


def sample_bank(rng: np.random.Generator, k: int, mean: np.ndarray) -> IdentityBank:
    """K identities drawn from the face model (spread and asymmetry of real faces)."""
    faces = sample_faces(rng, k, mean).astype(np.float32)
    regions = region_list(faces.shape[1])
    return IdentityBank(faces, retarget_maps(faces, mean, regions), regions)
