"""What a stimulus means to a character who may never have met it (paper sec. 6.1).

Lookup order for stimulus ``name`` reaching a receiver:

1. ``world``: weights carried by a world stimulus (an explosion), used as they are,
   whatever the receiver's mind map says about that name: it is one event, felt alike
   by everyone it reaches;
2. ``known``: the receiver's own mind map (a stimulus, or one of its own performing
   actions read as a stimulus: one-hot on the action's emotion times its weight);
3. ``learned``: what this receiver copied before (its own ``learned`` dict);
4. ``copied``: the source character's mind map (its stimulus, what it learned, or
   its performing action as a stimulus), copied so the receiver reacts as the source
   would. The caller keeps the copy in the receiver's ``learned`` dict
   (``learned[name] = weights``), per character: many characters share one MindMap,
   which is never changed;
5. nobody knows it: ``(None, None)``, for the caller to report.

Weights are (E,) float64 arrays over the receiver's emotions, read-only. A copy is a
fresh array (safe to keep); emotions are matched by name when the source's mind map
orders them differently (emotions the receiver lacks are dropped).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from sim.behaviour.mindmap import MindMap

#: Values of the ``how`` result, in lookup order.
HOW: tuple[str, ...] = ("world", "known", "learned", "copied")


def _frozen(w: np.ndarray) -> np.ndarray:
    w = np.array(w, dtype=np.float64)  # always a copy
    w.setflags(write=False)
    return w


def _remap(w: np.ndarray, src: tuple[str, ...], dst: tuple[str, ...]) -> np.ndarray:
    if src == dst:
        return _frozen(w)
    index = {e: i for i, e in enumerate(src)}
    out = np.zeros(len(dst))
    for j, e in enumerate(dst):
        if e in index:
            out[j] = w[index[e]]
    return _frozen(out)


def _check_weights(w: np.ndarray, n: int, what: str) -> np.ndarray:
    w = np.asarray(w, dtype=np.float64)
    if w.shape != (n,):
        raise ValueError(f"{what}: expected shape ({n},), got {w.shape}")
    if not np.all((w >= 0.0) & (w <= 1.0)):
        raise ValueError(f"{what}: weights must be in [0, 1], got {w.tolist()}")
    return w


def resolve_stimulus(
    name: str,
    receiver: MindMap,
    learned: Mapping[str, np.ndarray],
    source: MindMap | None = None,
    source_learned: Mapping[str, np.ndarray] | None = None,
    world_weights: np.ndarray | None = None,
) -> tuple[np.ndarray | None, str | None]:
    """Weights of stimulus ``name`` for ``receiver``, and how they were found.

    Parameters
    ----------
    name : str
        The stimulus (or the name of the action a neighbour performed).
    receiver : MindMap
        The receiving character's mind map.
    learned : mapping of str to ndarray, shape (E,)
        What this receiver copied before (over ``receiver.emotions``).
    source : MindMap, optional
        The mind map of the character the stimulus came from.
    source_learned : mapping, optional
        What the source copied before (over ``source.emotions``).
    world_weights : ndarray, shape (E,), optional
        Weights a world stimulus carries (over ``receiver.emotions``).

    Returns
    -------
    (weights, how)
        ``weights`` (E,) read-only float64 and ``how`` in ``HOW``, or ``(None, None)``
        when nobody knows the stimulus.
    """
    n = len(receiver.emotions)
    if world_weights is not None:
        return _frozen(_check_weights(world_weights, n, f"world stimulus {name!r}")), "world"
    own = receiver.as_stimulus(name)
    if own is not None:
        return own, "known"
    if name in learned:
        return _frozen(_check_weights(learned[name], n, f"learned stimulus {name!r}")), "learned"
    if source is not None:
        if name in source.stimuli:
            w = source.stimuli[name]
        elif source_learned is not None and name in source_learned:
            w = source_learned[name]
        else:
            w = source.as_stimulus(name)
        if w is not None:
            return _remap(w, source.emotions, receiver.emotions), "copied"
    return None, None
