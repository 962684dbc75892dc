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
from sim.unique import distinct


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


class ActionChoice:
    """One mind map's performing actions as arrays, for ``choose_actions``.

    Attributes
    ----------
    weights : ndarray, shape (E, J), float64
        Edge weight of each emotion's actions in declaration order (NaN padding).
    codes : ndarray, shape (E, J), int32
        Their codes (``codes[name]``), -1 padding.
    fuzziness : float
        The mind map's.
    pairs : bool
        No mood has more than two candidates (every emotion's weights lie further
        apart than the fuzziness).
    ordered : bool
        Every emotion's actions are declared by ascending weight. Then the
        candidates of a mood are consecutive (``|weight - value|`` falls, then rises,
        along them, rounding included), so the k-th candidate is the first plus k.
    """

    def __init__(self, mindmap: MindMap, codes: dict[str, int]) -> None:
        per = [mindmap.actions_of(e) for e in mindmap.emotions]
        j = max([len(a) for a in per] + [1])
        self.weights = np.full((len(per), j), np.nan)
        self.codes = np.full((len(per), j), -1, np.int32)
        for e, actions in enumerate(per):
            self.weights[e, : len(actions)] = [a.weight for a in actions]
            self.codes[e, : len(actions)] = [codes[a.name] for a in actions]
        self.fuzziness = float(mindmap.params.fuzziness)
        self.ordered = all(
            all(a.weight <= b.weight for a, b in zip(acts, acts[1:], strict=False)) for acts in per
        )
        # weights further apart than the fuzziness (and then some, for rounding): at
        # most one candidate each side of a mood value, so a tie is always two
        gaps = [np.diff(np.sort([a.weight for a in acts])) for acts in per if len(acts) > 1]
        self.pairs = all(bool((g > self.fuzziness + 1e-9).all()) for g in gaps)


def choose_actions(
    choices: list[ActionChoice],
    mids: np.ndarray | None,
    moods: np.ndarray,
    rng: np.random.Generator,
) -> np.ndarray:
    """``choose_action`` for a batch: the action code each mood triggers, -1 for none.

    Parameters
    ----------
    choices : by mind map id.
    mids : array_like, shape (k,), int, or None
        Mind map of each row (None: there is one, ``choices[0]``).
    moods : array_like, shape (k, E)
        Moods after the stimulus.
    rng : numpy.random.Generator
        Draws among candidates within fuzziness, for the rows that have several, one
        scalar draw each in row order: the same draws, so the same choices, as
        ``choose_action`` row by row.

    Returns
    -------
    ndarray, shape (k,), int32
    """
    moods = np.asarray(moods)
    k = len(moods)
    if not k:
        return np.full(0, -1, np.int32)
    e = moods.argmax(axis=1)
    # the dominant emotion's value, float64 as the distances are (exact from float32)
    value = np.maximum.reduce(moods, axis=1, keepdims=True).astype(np.float64, copy=False)
    # each row's candidate weights and codes (k, J), gathered per mind map (NaN / -1 pad)
    if mids is not None:
        mids = np.asarray(mids)
    if mids is None or len(choices) == 1 or not (mids != mids[0]).any():
        c = choices[0 if mids is None or len(choices) == 1 else int(mids[0])]
        w = c.weights.take(e, axis=0)
        codes, at = c.codes.reshape(-1), e * c.codes.shape[1]  # flat, each row's first
        fuzz: float | np.ndarray = c.fuzziness
        ordered, pairs = c.ordered, c.pairs
    else:
        j = max(c.weights.shape[1] for c in choices)
        w = np.full((k, j), np.nan)
        codes = np.full((k, j), -1, np.int32)
        fuzz = np.zeros((k, 1))
        ordered, pairs = True, False
        for mid in distinct(mids).tolist():
            sel = np.flatnonzero(mids == mid)
            c = choices[mid]
            w[sel, : c.weights.shape[1]] = c.weights[e[sel]]
            codes[sel, : c.weights.shape[1]] = c.codes[e[sel]]
            fuzz[sel] = c.fuzziness
            ordered = ordered and c.ordered
        codes, at = codes.reshape(-1), np.arange(0, k * j, j)
    dist = np.abs(w - value)
    # fmin skips the NaN padding (nanmin, without its checks); an emotion without
    # actions has NaN in its first column and no candidate
    best = np.fmin.reduce(dist, axis=1, keepdims=True)
    # A tiny epsilon keeps exact ties in when fuzziness is 0 despite rounding.
    near = dist <= best + fuzz + 1e-12
    count = np.add.reduce(near, axis=1)  # int64 (``near.sum``, without its wrapper)
    pick = near.argmax(axis=1)
    many = (count > 1).nonzero()[0]  # ties within fuzziness: one draw each, row order
    if len(many):
        # one draw per row with bounds (n,) is the same stream as n scalar draws, and
        # as one bound for all of them where every tie is two
        draw = rng.integers(0, 2, len(many)) if pairs else rng.integers(0, count[many])
        if ordered:  # consecutive candidates: the draw-th after the first
            pick[many] += draw
        else:
            pick[many] = (near[many].cumsum(axis=1) > draw[:, None]).argmax(axis=1)
    # a row without candidates (its emotion has no action) has -1 in every column
    pick += at
    return np.where(count > 0, codes.take(pick), np.int32(-1))
