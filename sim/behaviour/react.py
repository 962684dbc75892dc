"""One character's whole reaction to one stimulus: resolve, eq. 2-4, choose, chain.

The crowd systems do the same steps in bulk on columnar pools; this is the one-row
reference (used by tests and by tools that poke a single character).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.behaviour.choose import choose_action
from sim.behaviour.knowledge import resolve_stimulus
from sim.behaviour.mindmap import Action, MindMap
from sim.behaviour.mood import ptraits, stimulus_vector, update_mood


@dataclass(frozen=True)
class Reaction:
    """What a stimulus did: the new mood (E,), the eq. 2 stimulus (E,), how the
    stimulus was found (``sim.behaviour.knowledge.HOW``) and the actions to play, in
    firing order (the chosen one, then its ``then:`` chain; empty if none)."""

    mood: np.ndarray
    stimulus: np.ndarray
    how: str
    actions: tuple[Action, ...]


def react(
    receiver: MindMap,
    mood: Any,
    personality: Any,
    name: str,
    rng: np.random.Generator,
    *,
    learned: dict[str, np.ndarray],
    source: MindMap | None = None,
    source_learned: dict[str, np.ndarray] | None = None,
    world_weights: np.ndarray | None = None,
    affect: Any = None,
    context: Any = None,
) -> Reaction | None:
    """React to stimulus ``name``; None when nobody knows it (the caller reports it).

    A stimulus copied from ``source`` is stored in ``learned`` (the receiver's own
    dict), so the receiver knows it from then on. ``mood``, ``personality``,
    ``affect`` (towards the source) and ``context`` are (E,) vectors.
    """
    weights, how = resolve_stimulus(name, receiver, learned, source, source_learned, world_weights)
    if weights is None:
        return None
    if how == "copied":
        learned[name] = weights
    p = receiver.params
    # no source, no affection term in eq. 2 (as the crowd's StimulusSystem does)
    stim = stimulus_vector(weights, affect, p.lam if source is not None else 0.0)
    traits = ptraits(np.asarray(personality, dtype=np.float64), context)
    new = update_mood(
        np.asarray(mood, dtype=np.float64), stim, traits, alpha=p.alpha, beta=p.beta, form=p.form
    )
    action = choose_action(receiver, new, rng)
    actions = () if action is None else tuple(receiver.chain(action.name))
    return Reaction(mood=new, stimulus=stim, how=how, actions=actions)
