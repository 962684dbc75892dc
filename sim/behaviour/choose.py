"""Which performing action a mood triggers, and which hint a decaying mood plays.

The dominant emotion is the argmax of the mood (the first in emotion order on exact
ties, so the choice never depends on anything but the mood). Among the actions hanging
from it, the one whose edge weight is closest to the mood value wins; every action
within ``fuzziness`` of that best distance is a candidate, and the seeded rng draws
one of them (in declaration order, so a seed gives one answer).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.behaviour.mindmap import Action, MindMap


def _mood_row(mindmap: MindMap, mood: Any) -> np.ndarray:
    m = np.asarray(mood, dtype=np.float64)
    if m.shape != (len(mindmap.emotions),):
        raise ValueError(
            f"mood: expected shape ({len(mindmap.emotions)},) for mind map "
            f"{mindmap.name!r}, got {m.shape}"
        )
    return m


def dominant_emotion(mindmap: MindMap, mood: Any) -> str:
    """The emotion with the highest mood value (first in order on ties); mood (E,)."""
    return mindmap.emotions[int(np.argmax(_mood_row(mindmap, mood)))]


def choose_action(
    mindmap: MindMap,
    mood: Any,
    rng: np.random.Generator,
    fuzziness: float | None = None,
) -> Action | None:
    """The performing action that ``mood`` triggers, or None if its emotion has none.

    Parameters
    ----------
    mindmap : MindMap
    mood : array_like, shape (E,)
        The character's mood after the stimulus.
    rng : numpy.random.Generator
        Draws among candidates within ``fuzziness``; untouched when there is one.
    fuzziness : float, optional
        Tolerance on the distance ``|weight - mood value|``; default the mind map's.

    Returns
    -------
    Action or None
        The chosen action; follow ``Action.then`` (or ``MindMap.chain``) for its chain.
    """
    m = _mood_row(mindmap, mood)
    e = int(np.argmax(m))
    actions = mindmap.actions_of(mindmap.emotions[e])
    if not actions:
        return None
    fuzz = mindmap.params.fuzziness if fuzziness is None else float(fuzziness)
    if fuzz < 0:
        raise ValueError(f"fuzziness must be >= 0, got {fuzz}")
    dist = np.abs(np.array([a.weight for a in actions]) - m[e])
    # A tiny epsilon keeps exact ties in when fuzziness is 0 despite rounding.
    candidates = np.flatnonzero(dist <= dist.min() + fuzz + 1e-12)
    if candidates.size == 1:
        return actions[int(candidates[0])]
    return actions[int(candidates[rng.integers(candidates.size)])]
