"""A recording's face in its own frame: rigid alignment, the actor's neutral, IOD units.

Shared by segmentation, apex cutting, out-of-plane filtering and the quality report.
"""

from __future__ import annotations

import numpy as np

from sim.data.procrustes import apply_similarity, fit_similarity

#: Landmarks expressions barely move (as ``sim.data.prepare.STABLE_LANDMARKS``): the
#: rigid head motion of a recording is fitted on them.
RIGID: tuple[int, ...] = (0, 16, 27, 28, 29, 30, 36, 39, 42, 45)
RIGHT_EYE = slice(36, 42)
LEFT_EYE = slice(42, 48)
NOSE_TIP = 30
#: Regions whose displacement measures expression (eyes left out: blinks are not one).
EXPRESSIVE: dict[str, slice] = {"eyebrows": slice(17, 27), "mouth": slice(48, 68)}


def iod(frame: np.ndarray) -> float:
    """Inter-ocular distance of one (68, 2) frame: between the two eye centres (px)."""
    return float(np.linalg.norm(frame[LEFT_EYE].mean(0) - frame[RIGHT_EYE].mean(0)))


def align(frames: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Map every frame onto ``reference`` by a similarity fitted on ``RIGID``.

    Parameters
    ----------
    frames : ndarray, shape (T, 68, 2)
    reference : ndarray, shape (68, 2)

    Returns
    -------
    ndarray, shape (T, 68, 2), float64
    """
    rigid = list(RIGID)
    sim = fit_similarity(frames[:, rigid].astype(np.float64), reference[rigid])
    return apply_similarity(sim, frames)


#: Medians over frames use at most this many, evenly spaced (a 10-minute take has
#: 18,000): the neutral of a recording does not need every frame.
MEDIAN_FRAMES = 1500


def median_frame(frames: np.ndarray) -> np.ndarray:
    """Per-landmark median over (at most ``MEDIAN_FRAMES`` evenly spaced) frames, (L, 2)."""
    step = max(1, -(-len(frames) // MEDIAN_FRAMES))
    return np.median(frames[::step], axis=0)


def neutral_of(aligned: np.ndarray, calm: np.ndarray | None = None) -> np.ndarray:
    """The actor's neutral: per-landmark median of the calm frames (default all), (68, 2)."""
    pick = aligned if calm is None or not calm.any() else aligned[calm]
    return median_frame(pick)


def region_displacement(aligned: np.ndarray, neutral: np.ndarray) -> dict[str, np.ndarray]:
    """Mean landmark distance from ``neutral`` per ``EXPRESSIVE`` region, (T,) in IOD."""
    d = np.linalg.norm(aligned - neutral, axis=-1) / iod(neutral)
    return {name: d[:, s].mean(axis=1) for name, s in EXPRESSIVE.items()}


def corner_asymmetry(aligned: np.ndarray, neutral: np.ndarray) -> np.ndarray:
    """(T,) difference in IOD between how far the two lip corners (48, 54) moved."""
    moved = np.linalg.norm(aligned[:, [48, 54]] - neutral[[48, 54]], axis=-1)
    return np.abs(moved[:, 0] - moved[:, 1]) / iod(neutral)
