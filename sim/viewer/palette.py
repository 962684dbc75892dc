"""Mood colours: each face is tinted by its dominant mood, grey when the mood is flat."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

BACKGROUND = (0.07, 0.08, 0.10)
NEUTRAL = (0.72, 0.72, 0.72)

#: Linear RGB in [0, 1] of the CK+ emotions; other emotion names get hues by index.
EMOTION_COLORS: dict[str, tuple[float, float, float]] = {
    "anger": (0.93, 0.24, 0.20),
    "contempt": (0.72, 0.42, 0.88),
    "disgust": (0.44, 0.78, 0.22),
    "fear": (0.20, 0.80, 0.78),
    "happiness": (1.00, 0.84, 0.22),
    "sadness": (0.28, 0.50, 0.98),
    "surprise": (1.00, 0.55, 0.12),
}

#: Dominance (max minus mean of a face's mood vector) below this counts as flat.
FLAT = 0.02
#: Dominance at which the tint is fully saturated.
FULL = 0.30


def emotion_colors(emotions: Sequence[str]) -> np.ndarray:
    """Colours of ``emotions``, shape (E, 3) float32 (unknown names: evenly spaced hues)."""
    out = np.empty((len(emotions), 3), np.float32)
    for i, name in enumerate(emotions):
        if name in EMOTION_COLORS:
            out[i] = EMOTION_COLORS[name]
        else:
            out[i] = _hue(i / max(len(emotions), 1))
    return out


def mood_colors(moods: np.ndarray, emotions: Sequence[str]) -> np.ndarray:
    """Tint of every face from its mood.

    Parameters
    ----------
    moods : array_like, shape (N, E)
        Mood intensities, one column per emotion.
    emotions : sequence of str, length E

    Returns
    -------
    ndarray, shape (N, 3), float32
        ``NEUTRAL`` blended towards the dominant emotion's colour by how much it
        dominates (``max - mean``): exactly ``NEUTRAL`` when that is below ``FLAT``.
    """
    m = np.asarray(moods, np.float32)
    if m.ndim != 2 or m.shape[1] != len(emotions):
        raise ValueError(
            f"expected moods of shape (N, {len(emotions)}) for {len(emotions)} emotions, "
            f"got {m.shape}"
        )
    grey = np.asarray(NEUTRAL, np.float32)
    if m.shape[1] == 0 or m.shape[0] == 0:
        return np.broadcast_to(grey, (m.shape[0], 3)).copy()
    m = np.nan_to_num(m)
    dom = m.argmax(axis=1)
    strength = m.max(axis=1) - (m.mean(axis=1) if m.shape[1] > 1 else 0.0)
    t = np.sqrt(np.clip((strength - FLAT) / (FULL - FLAT), 0.0, 1.0))
    t[strength < FLAT] = 0.0
    colors = emotion_colors(emotions)[dom]
    return (grey + t[:, None] * (colors - grey)).astype(np.float32)


def pack_rgba8(rgb: np.ndarray, flags: np.ndarray | None = None) -> np.ndarray:
    """Pack (N, 3) colours in [0, 1] and (N,) flag bytes into (N,) uint32 (little-endian RGBA)."""
    c = np.clip(np.round(np.asarray(rgb, np.float32) * 255.0), 0, 255).astype(np.uint32)
    a = np.zeros(len(c), np.uint32) if flags is None else np.asarray(flags, np.uint32) & 0xFF
    return c[:, 0] | (c[:, 1] << 8) | (c[:, 2] << 16) | (a << 24)


def _hue(h: float) -> tuple[float, float, float]:
    # HSV with s = 0.65, v = 0.95.
    k = (np.array([5.0, 3.0, 1.0]) + h * 6.0) % 6.0
    rgb = 0.95 - 0.95 * 0.65 * np.clip(np.minimum(k, 4.0 - k), 0.0, 1.0)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]))
