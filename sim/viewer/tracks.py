"""Run tracks for rendering: validation, the poster tick, resampling to video frames."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from sim.errors import InputError
from sim.recorder import TRACK_KEYS as KEYS  # the renderer reads every tracks.npz key
from sim.viewer.palette import FULL


def read_tracks(tracks: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The arrays of a ``tracks.npz`` mapping, checked against each other.

    Raises
    ------
    InputError
        A key is missing or a shape disagrees with ``poses`` (T, N, L, 2).
    """
    missing = [k for k in KEYS if k not in tracks]
    if missing:
        raise InputError(
            f"expected tracks with keys {', '.join(KEYS)}; missing {', '.join(missing)}",
            param="tracks",
        )
    t = {k: np.asarray(tracks[k]) for k in KEYS}  # an NpzFile re-reads on every access
    p, m, pos, times = t["poses"], t["moods"], t["positions"], t["times"]
    if p.ndim != 4 or p.shape[3] != 2 or p.shape[0] == 0:
        raise InputError(
            f"expected poses of shape (T, N, L, 2) with T >= 1, got {p.shape}", param="tracks"
        )
    T, N = p.shape[:2]
    E = len(t["emotions"])
    checks: Sequence[tuple[str, tuple, tuple]] = (
        ("moods", m.shape, (T, N, E)),
        ("positions", pos.shape, (N, 2)),
        ("names", t["names"].shape, (N,)),
        ("times", times.shape, (T,)),
    )
    for key, got, want in checks:
        if got != want:
            raise InputError(
                f"expected {key} of shape {want} to match poses {p.shape}, got {got}",
                param="tracks",
            )
    if T > 1 and not np.all(np.diff(times) > 0):
        raise InputError("expected strictly increasing times", param="tracks")
    t["poses"] = p.astype(np.float32, copy=False)
    t["moods"] = m.astype(np.float32, copy=False)
    t["positions"] = pos.astype(np.float32, copy=False)
    return t


def poster_tick(poses: np.ndarray, moods: np.ndarray) -> int:
    """The tick where the most faces are reacting (earliest on ties).

    Parameters
    ----------
    poses : array_like, shape (T, N, L, 2)
    moods : array_like, shape (T, N, E)

    Returns
    -------
    int
        argmax over t of sum over faces of ``tanh(d / 4 px) + min(1, c / FULL)``,
        d = mean landmark distance from the face's first pose, c = largest change of one
        mood component from the face's first mood (a crowd resting in a strong mood is
        not reacting; one that swaps emotions is).
    """
    p = np.asarray(poses)
    m = np.asarray(moods, np.float32)
    score = np.zeros(len(p), np.float64)
    for s in range(0, len(p), 64):  # chunks keep temporaries small for long runs
        d = np.linalg.norm(p[s : s + 64].astype(np.float32) - p[0].astype(np.float32), axis=-1)
        score[s : s + 64] += np.tanh(np.nan_to_num(d).mean(axis=-1) / 4.0).sum(axis=-1)
        if m.shape[-1]:
            change = np.abs(np.nan_to_num(m[s : s + 64] - m[0])).max(axis=-1)
            score[s : s + 64] += np.clip(change / FULL, 0.0, 1.0).sum(axis=-1)
    return int(np.argmax(score)) if len(score) else 0


def bracket(times: np.ndarray, ft: float) -> tuple[int, float]:
    """Index i with times[i] <= ft < times[i+1] and the blend weight towards i+1."""
    i = int(np.clip(np.searchsorted(times, ft, side="right") - 1, 0, len(times) - 1))
    if i + 1 >= len(times):
        return i, 0.0
    span = times[i + 1] - times[i]
    return i, float(np.clip((ft - times[i]) / span, 0.0, 1.0)) if span > 0 else 0.0
