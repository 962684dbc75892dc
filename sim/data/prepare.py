"""Preparation of a motion database for graph building (paper sec. 4).

``prepare(db)`` runs, in this order, all steps vectorised over every frame of every
sequence at once (the only Python loops are over regions and over distinct sequence
lengths):

1. **Head motion removal.** Each frame is mapped onto its sequence's neutral (frame 0)
   by the least-squares similarity (rotation, scale, translation) estimated on
   landmarks that expressions barely move (``STABLE_LANDMARKS``: nose bridge, eye
   corners, the jaw contour's ends by the ears), each weighted by how well it follows
   the rigid motion in that sequence. Fitting on every landmark would absorb
   expression motion, e.g. read a jaw drop as the head tilting. The per-frame
   transforms are smoothed over time (Savitzky-Golay, ``HEAD_WINDOW`` frames): with
   ten anchors, tracker jitter would otherwise shake the whole face about as much as
   the head motion being removed.
2. **Alignment between samples.** Translation, rotation and scale are removed using
   each sample's neutral pose: one similarity per sample and region, from the sample's
   neutral region shape to the region's generalised-Procrustes mean, applied to every
   frame of the sample. Region means are anchored to the whole-face mean, itself
   anchored to the plain average neutral, so the common face frame stays in image
   pixels (y down) at the database's typical position and size. Landmarks outside
   every region follow the sample's whole-face similarity.
3. **Reduction** (optional): keep only the landmarks in ``reduce``.
4. **Cleaning** (optional): every landmark coordinate track is replaced by its
   least-squares sigmoid fit (``sim.data.sigmoid``), one batched fit per sequence
   length. Blinks and other non-monotone motion are removed by this on purpose: the
   database keeps the neutral-to-peak movement only, as in the paper.
5. **Reversed copies** (optional): every sequence is appended once more, peak to
   neutral, with ``reversed=True``, so that clips can return to neutral.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

from sim.data.procrustes import (
    fit_similarity,
    generalised_procrustes,
    to_complex,
    to_real,
)
from sim.data.sequence import MotionDB, Sequence
from sim.data.sigmoid import fit_sigmoid
from sim.errors import DatabaseError, InputError
from sim.motion.regions import DEFAULT_REGIONS, check_regions

#: iBUG-68 landmarks that facial expressions barely move, on which head motion is
#: estimated: the top ends of the jaw contour by the ears (0, 16; the jaw hinges below
#: them, and their distance gives rotation and scale a long lever), the nose bridge
#: (27-30) and the outer/inner eye corners (36, 39, 42, 45). Each sequence reweights
#: them (``remove_head_motion``): the lower bridge moves with AU 9 (nose wrinkler) and
#: the contour ends slide when the head turns out of plane.
STABLE_LANDMARKS: tuple[int, ...] = (0, 16, 27, 28, 29, 30, 36, 39, 42, 45)
#: Savitzky-Golay window (frames) and order for smoothing the per-frame head motion:
#: head motion is slow, tracker jitter on the few anchors is not.
HEAD_WINDOW = 15
HEAD_ORDER = 2


def prepare(
    db: MotionDB,
    *,
    regions: Mapping[str, Iterable[int]] = DEFAULT_REGIONS,
    clean: bool = True,
    reduce: Iterable[int] | None = None,
    append_reversed: bool = True,
    anchors: Iterable[int] | None = None,
    retarget: bool = False,
    iterations: int = 3,
    head_window: int = HEAD_WINDOW,
) -> MotionDB:
    """Align, optionally clean and reduce a database, and append reversed copies.

    Parameters
    ----------
    db : MotionDB
        Forward (neutral-to-peak) sequences, frames (T, L, 2) in image pixels.
    regions : mapping of str to landmark indices
        Facial regions, aligned between samples one by one (indices into ``db``'s L).
    clean : bool
        Replace each landmark coordinate track by its least-squares sigmoid fit.
    reduce : iterable of int, optional
        Original landmark indices to keep, in output order. Each region keeps only its
        kept landmarks, renumbered to their positions in ``reduce``; a region that
        keeps none is dropped. Alignment runs on all landmarks before reduction.
    append_reversed : bool
        Append a peak-to-neutral copy of every sequence (``reversed=True``, same
        label and subject, source suffixed ``#reversed``).
    anchors : iterable of int, optional
        Landmarks the head motion is estimated on; default ``STABLE_LANDMARKS`` for a
        68-point layout, every landmark otherwise.
    retarget : bool
        Also re-base every sample on the mean neutral face: its frames become
        ``mean_neutral + (aligned frame - aligned own neutral)``, so every sample
        starts exactly at the mean neutral (subject shape differences that a
        similarity cannot remove are dropped; displacements are kept).
    iterations : int
        Generalised Procrustes iterations.
    head_window : int
        Frames over which the head motion estimate is smoothed (0: per frame).

    Returns
    -------
    MotionDB
        Frames float32 (T, L', 2) in the common face frame (absolute pixels, y down):
        the forward sequences in input order, then their reversed copies in the same
        order. ``meta`` is ``db.meta`` plus ``mean_neutral`` ((L', 2) float32: mean of the
        aligned neutral frames, before cleaning), ``landmarks`` ((L',) int64: the
        original index of every output landmark), ``regions`` (name -> tuple of output
        indices) and ``prepared`` (the options used).
    """
    seqs = list(db.sequences)
    table, anchor_idx, keep = _check_options(
        db, seqs, regions, anchors, head_window, iterations, reduce
    )
    lengths = np.array([s.n_frames for s in seqs])
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    frames = np.concatenate([s.frames for s in seqs]).astype(np.float64)
    z, mean_neutral = _align(frames, lengths, starts, table, anchor_idx, head_window, iterations)
    if retarget:
        seq_of = np.repeat(np.arange(len(seqs)), lengths)
        z += (mean_neutral - z[starts])[seq_of]
    out = to_real(z[:, keep])
    if clean:
        _clean_inplace(out, starts, lengths)
    prepared = [
        Sequence(out[a : a + n].astype(np.float32), s.label, s.subject, s.source)
        for s, a, n in zip(seqs, starts, lengths, strict=True)
    ]
    if append_reversed:
        prepared += [
            Sequence(p.frames[::-1].copy(), p.label, p.subject, f"{p.source}#reversed", True)
            for p in prepared
        ]
    meta = dict(db.meta)
    meta.update(
        mean_neutral=to_real(mean_neutral[keep], np.float32),
        landmarks=keep.astype(np.int64),
        regions=remap_regions(table, keep),
        prepared={
            "clean": clean,
            "reduce": None if reduce is None else keep.tolist(),
            "append_reversed": append_reversed,
            "anchors": anchor_idx.tolist(),
            "retarget": retarget,
            "iterations": iterations,
            "head_window": head_window,
        },
    )
    return MotionDB(prepared, meta)


def _check_options(db, seqs, regions, anchors, head_window, iterations, reduce):
    """Stage 1 of ``prepare``: the options, checked against the database.

    Returns the region table, the anchor landmarks and the landmarks to keep.
    """
    where = db.meta.get("spec", "db")
    if any(s.reversed for s in seqs):
        raise DatabaseError(
            "the database already holds reversed copies (is it prepared already?); "
            "expected forward sequences only",
            where,
        )
    n_lm = db.n_landmarks
    for name, idx in regions.items():  # the usual cause: a database of another layout
        beyond = [i for i in idx if isinstance(i, int | np.integer) and i >= n_lm]
        if beyond:
            raise DatabaseError(
                f"region {name!r} needs landmark {max(beyond)}, but the database has {n_lm} "
                "landmarks per frame (expected the iBUG 68-point layout, or regions for this one)",
                where,
            )
    table = check_regions(regions, n_lm)
    anchor_idx = _indices(
        anchors, n_lm, "anchors", default=STABLE_LANDMARKS if n_lm == 68 else range(n_lm)
    )
    if anchor_idx.size < 2:
        raise InputError(
            f"expected at least 2 anchor landmarks, got {anchor_idx.size}", param="anchors"
        )
    if isinstance(head_window, bool) or not isinstance(head_window, int) or head_window < 0:
        raise InputError(
            f"expected a non-negative frame count, got {head_window!r}", param="head_window"
        )
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise InputError(
            f"expected a positive iteration count, got {iterations!r}", param="iterations"
        )
    keep = _indices(reduce, n_lm, "reduce", default=range(n_lm), ordered=True)
    return table, anchor_idx, keep


def _align(
    frames: np.ndarray,
    lengths: np.ndarray,
    starts: np.ndarray,
    table: dict,
    anchor_idx: np.ndarray,
    head_window: int,
    iterations: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Stages 2-3 of ``prepare``: head motion removed, samples aligned by region.

    ``frames`` (F, L, 2) float64, all sequences end to end (``starts``, ``lengths``).
    Returns the aligned frames as complex (F, L) and their mean neutral, complex (L,).
    """
    seq_of = np.repeat(np.arange(len(lengths)), lengths)  # (F,) sequence of every frame
    z = to_complex(remove_head_motion(frames, lengths, anchor_idx, head_window))
    _, c, t = align_regions(to_real(z[starts]), table, iterations)
    z = c[seq_of] * z + t[seq_of]
    return z, z[starts].mean(axis=0)


def remove_head_motion(
    frames: np.ndarray,
    lengths: np.ndarray | None = None,
    anchors: Iterable[int] = STABLE_LANDMARKS,
    window: int = HEAD_WINDOW,
    reweight: bool = True,
) -> np.ndarray:
    """Map every frame onto its sequence's first frame by a similarity fitted on ``anchors``.

    Parameters
    ----------
    frames : ndarray, shape (N, L, 2)
        Frames of one sequence, or of several sequences concatenated.
    lengths : ndarray of int, shape (S,), optional
        Frame counts of the concatenated sequences (sum N); default one sequence.
    anchors : iterable of int
        Landmarks the similarity is estimated on.
    window : int
        Savitzky-Golay window (frames, order ``HEAD_ORDER``) smoothing the per-frame
        transforms of each sequence over time; shortened to fit short sequences;
        0 (or a window too short for the order) keeps the raw per-frame fits.
    reweight : bool
        Refit once with each anchor weighted by the inverse of its mean squared
        residual over the sequence (floored at a quarter of the anchors' mean): an
        anchor that does not follow the rigid motion in this sequence (moved by the
        expression, or by a head turn a 2D similarity cannot express) counts less.

    Returns
    -------
    ndarray, shape (N, L, 2), float64
        The frames without rigid head motion relative to their sequence's first frame.
    """
    frames = np.asarray(frames, dtype=np.float64)
    lengths = np.array([len(frames)]) if lengths is None else np.asarray(lengths, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    part = to_complex(frames[:, np.asarray(list(anchors), dtype=np.int64)])  # (N, A)
    target = part[np.repeat(starts, lengths)]
    pts, ref = to_real(part), to_real(target)
    sim = fit_similarity(pts, ref)
    c, t = (
        _smooth_in_time(sim.c, starts, lengths, window),
        _smooth_in_time(sim.t, starts, lengths, window),
    )
    c, t = _follow_fast_motion(sim.c, sim.t, c, t, part, target, starts, lengths)
    if reweight:
        err = np.abs(c[:, None] * part + t[:, None] - target) ** 2
        var = np.add.reduceat(err, starts, axis=0) / lengths[:, None]  # (S, A)
        var = np.maximum(var, 0.25 * var.mean(axis=1, keepdims=True)) + 1e-12
        sim = fit_similarity(pts, ref, np.repeat(1.0 / var, lengths, axis=0))
        c = _smooth_in_time(sim.c, starts, lengths, window)
        t = _smooth_in_time(sim.t, starts, lengths, window)
        c, t = _follow_fast_motion(sim.c, sim.t, c, t, part, target, starts, lengths)
    z = to_complex(frames)
    return to_real(c[:, None] * z + t[:, None])


#: A smoothed head transform is replaced by the frame's own fit where it leaves the
#: anchors this many times (squared) further off than the own fit, or than the
#: sequence's typical (median) own-fit residual, whichever is larger: jitter is what
#: smoothing is for; a fast real head movement (a nod within a few samples of a track
#: sampled at 15 fps) is not, and smoothing it away leaves it in the face as expression.
FAST_MOTION_FACTOR = 4.0


def _follow_fast_motion(
    c_raw: np.ndarray,
    t_raw: np.ndarray,
    c: np.ndarray,
    t: np.ndarray,
    part: np.ndarray,
    target: np.ndarray,
    starts: np.ndarray,
    lengths: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame (N,) transforms: smoothed, or the raw fit where smoothing lags motion."""
    err_raw = (np.abs(c_raw[:, None] * part + t_raw[:, None] - target) ** 2).mean(axis=1)
    err = (np.abs(c[:, None] * part + t[:, None] - target) ** 2).mean(axis=1)
    typical = np.repeat(
        [np.median(err_raw[a : a + n]) for a, n in zip(starts, lengths, strict=True)], lengths
    )
    fast = err > FAST_MOTION_FACTOR * np.maximum(err_raw, typical)
    return np.where(fast, c_raw, c), np.where(fast, t_raw, t)


def _smooth_in_time(
    x: np.ndarray, starts: np.ndarray, lengths: np.ndarray, window: int
) -> np.ndarray:
    """Savitzky-Golay smoothing of a complex per-frame series within each sequence."""
    from scipy.signal import savgol_filter  # ~1 s to import: only when preparing

    if window <= HEAD_ORDER:
        return x
    out = x.copy()
    for n, rows in _by_length(starts, lengths):
        w = min(window, n - (1 - n % 2))  # odd, <= n
        if w > HEAD_ORDER:
            block = x[rows]
            out[rows] = savgol_filter(block.real, w, HEAD_ORDER, axis=1) + 1j * savgol_filter(
                block.imag, w, HEAD_ORDER, axis=1
            )
    return out


def _by_length(starts: np.ndarray, lengths: np.ndarray):
    """Yield ``(n, rows)``: each distinct length and the (S_n, n) frame rows of its sequences."""
    for n in np.unique(lengths):
        yield int(n), starts[lengths == n][:, None] + np.arange(n)


def align_regions(
    neutrals: np.ndarray, regions: Mapping[str, np.ndarray], iterations: int = 3
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-region generalised Procrustes of the samples' neutral faces.

    Parameters
    ----------
    neutrals : ndarray, shape (S, L, 2)
        One neutral face per sample.
    regions : mapping of str to int ndarray
        Disjoint landmark index sets (see ``sim.motion.regions.check_regions``).
    iterations : int
        Generalised Procrustes iterations (whole face, then each region).

    Returns
    -------
    mean : ndarray, shape (L, 2), float64
        Mean neutral face: region means, whole-face mean elsewhere.
    c, t : ndarray, shape (S, L), complex128
        Per sample and landmark similarity ``x' = c x + t`` (constant over a region).
    """
    neutrals = np.asarray(neutrals, dtype=np.float64)
    n_seq, n_lm, _ = neutrals.shape
    face_mean, face = generalised_procrustes(neutrals, neutrals.mean(axis=0), iterations)
    c = np.repeat(face.c[:, None], n_lm, axis=1)
    t = np.repeat(face.t[:, None], n_lm, axis=1)
    mean = face_mean.copy()
    for idx in regions.values():
        region_mean, sim = generalised_procrustes(neutrals[:, idx], face_mean[idx], iterations)
        c[:, idx] = sim.c[:, None]
        t[:, idx] = sim.t[:, None]
        mean[idx] = region_mean
    return mean, c, t


def remap_regions(
    regions: Mapping[str, Iterable[int]], keep: Iterable[int]
) -> dict[str, tuple[int, ...]]:
    """Regions in the indexing of a reduced landmark set.

    A region keeps the landmarks that are in ``keep``, each renumbered to its
    position in ``keep``; regions that keep none are left out.
    """
    pos = {int(k): i for i, k in enumerate(keep)}
    out = {}
    for name, idx in regions.items():
        new = tuple(sorted(pos[i] for i in map(int, idx) if i in pos))
        if new:
            out[name] = new
    return out


def _clean_inplace(frames: np.ndarray, starts: np.ndarray, lengths: np.ndarray) -> None:
    """Sigmoid-fit every coordinate track: one batched fit per distinct sequence length."""
    n_lm = frames.shape[1]
    for n, rows in _by_length(starts, lengths):
        block = frames[rows]  # (S_n, n, L, 2)
        tracks = block.transpose(1, 0, 2, 3).reshape(n, -1)
        fitted = fit_sigmoid(tracks).reshape(n, len(rows), n_lm, 2).transpose(1, 0, 2, 3)
        frames[rows] = fitted


def _indices(
    values: Iterable[int] | None,
    n_lm: int,
    what: str,
    *,
    default: Iterable[int],
    ordered: bool = False,
) -> np.ndarray:
    """Validate a landmark index list (``reduce`` / ``anchors``) -> int64 array."""
    if values is None:
        return np.asarray(list(default), dtype=np.int64)
    items = list(values)
    bad = [v for v in items if isinstance(v, bool) or not isinstance(v, int | np.integer)]
    if bad:
        raise InputError(f"expected landmark indices (integers), got {bad[0]!r}", param=what)
    arr = np.asarray(items, dtype=np.int64)
    if arr.size == 0:
        raise InputError("expected at least one landmark index, got none", param=what)
    if arr.min() < 0 or arr.max() >= n_lm:
        raise InputError(
            f"landmark indices must lie in 0..{n_lm - 1}, got {int(arr.min())}..{int(arr.max())}",
            param=what,
        )
    uniq, counts = np.unique(arr, return_counts=True)
    if (counts > 1).any():
        raise InputError(f"landmark {int(uniq[counts > 1][0])} is listed twice", param=what)
    return arr if ordered else uniq
