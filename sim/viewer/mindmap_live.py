"""Which part of a mind map one reaction used: the path the panel lights (pure numpy).

From one ``World.events`` record (the events.jsonl format: stimulus, how, copied_from,
mood before and after, action) and the map's ``MapLayout``: the stimulus node and its
edges, the emotions it moved, the dominant emotion, the action chosen with its edge and
its ``then:`` chain, and one line of text saying so, including when the fuzziness drew
the action among several near ties.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sim.behaviour.mindmap import MindMap
from sim.viewer.mindmap_layout import ACTION, E_ACTION, E_CHAIN, E_STIMULUS, STIMULUS, MapLayout


class ReactionPath(NamedTuple):
    """``nodes`` (N,) and ``edges`` (M,) bool over a layout; ``text`` one line."""

    nodes: np.ndarray
    edges: np.ndarray
    text: str


def fuzzy_candidates(mm: MindMap, emotion: int, value: float) -> list[str]:
    """Actions of emotion column ``emotion`` within ``fuzziness`` of the best fit to
    ``value`` (the set ``choose_action`` draws from), in declaration order."""
    acts = mm.actions_of(mm.emotions[emotion])
    if not acts:
        return []
    dist = np.abs(np.array([a.weight for a in acts]) - value)
    keep = dist <= dist.min() + mm.params.fuzziness + 1e-12
    return [a.name for a, k in zip(acts, keep, strict=True) if k]


def reaction_path(layout: MapLayout, mm: MindMap, event: dict) -> ReactionPath:
    """The nodes and edges ``event`` went through in ``mm`` laid out as ``layout``."""
    names = np.array(layout.names, dtype=object)
    nodes = np.zeros(len(names), bool)
    edges = np.zeros(len(layout.edges), bool)
    stim = np.flatnonzero((layout.kind == STIMULUS) & (names == event["stimulus"]))
    nodes[stim] = True
    if len(stim):
        edges |= (layout.edge_kind == E_STIMULUS) & np.isin(layout.edges[:, 0], stim)
    text = f"{event['stimulus']} ({event['how']}"
    text += f" from {event['copied_from']})" if event.get("copied_from") else ")"
    action = event.get("action")
    if "mood_after" in event:
        after = np.array([event["mood_after"][e] for e in mm.emotions])
        before = np.array([event["mood_before"][e] for e in mm.emotions])
        nodes[1 + np.flatnonzero(after - before > 1e-3)] = True  # emotions follow the centre
        j = int(np.argmax(after))
        nodes[1 + j] = True
        text += f" -> {mm.emotions[j]} {after[j]:.2f}"
        cands = fuzzy_candidates(mm, j, float(after[j]))
        if len(cands) > 1 and action:
            text += f" -> drew {action} of {', '.join(cands)}"
        else:
            text += f" -> {action or 'no action'}"
    if action and action in mm.actions:
        acts = np.flatnonzero((layout.kind == ACTION) & (names == action))
        nodes[acts] = True
        edges |= (layout.edge_kind == E_ACTION) & np.isin(layout.edges[:, 1], acts)
        chain = [a.name for a in mm.chain(action)]
        for a, b in zip(chain[:-1], chain[1:], strict=False):
            ia, ib = layout.index(ACTION, a), layout.index(ACTION, b)
            nodes[ib] = True
            link = (layout.edges[:, 0] == ia) & (layout.edges[:, 1] == ib)
            edges |= (layout.edge_kind == E_CHAIN) & link
    return ReactionPath(nodes, edges, text)
