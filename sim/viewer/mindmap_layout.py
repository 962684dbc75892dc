"""Where the nodes of a mind map go: the paper's hierarchy as rings (pure numpy).

The character sits at the centre, its emotional nodes on an inner ring, performing
actions on a middle ring and stimuli on the outer ring (paper sec. 6). Each emotion
owns an angular sector, as wide as the nodes hanging from it need; its actions are
spread across its sector, and each stimulus sits in the sector of the emotion it
moves most. Nothing is random: the same map gives the same picture. Coordinates are
unit-disc coordinates (x right, y up), scaled by whoever draws them.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from sim.behaviour.mindmap import MindMap

#: Node kinds (``MapLayout.kind``).
CHARACTER, EMOTION, ACTION, STIMULUS = 0, 1, 2, 3
#: Edge kinds (``MapLayout.edge_kind``): centre-emotion, emotion->action,
#: stimulus->emotion, then: chain action->action.
E_MOOD, E_ACTION, E_STIMULUS, E_CHAIN = 0, 1, 2, 3
#: Ring radii of emotions, actions and stimuli.
RINGS = (0.36, 0.66, 0.92)


@dataclass(frozen=True)
class MapLayout:
    """Node positions and edges of one mind map.

    Attributes
    ----------
    names : tuple of str, length N
        Node names (the character node carries the map's name).
    kind : ndarray, shape (N,), int8
        ``CHARACTER``, ``EMOTION``, ``ACTION`` or ``STIMULUS``.
    pos : ndarray, shape (N, 2), float64
        Unit-disc coordinates.
    edges : ndarray, shape (M, 2), int64
        Node indices ``(from, to)``: stimulus -> emotion, emotion -> action,
        action -> next action, character -> emotion.
    weight : ndarray, shape (M,), float64
        Edge weights in [0, 1] (1 for chains and the character's edges).
    edge_kind : ndarray, shape (M,), int8
    emotion_of : ndarray, shape (N,), int64
        Emotion column each node belongs to (-1 for the character; a stimulus: the
        emotion it moves most; copied nodes count as stimuli).
    representative : ndarray, shape (N,), bool
        Actions flagged as their emotion's representative.
    copied : tuple of str, length N
        For stimuli copied from another character: who from (else "").
    """

    names: tuple[str, ...]
    kind: np.ndarray
    pos: np.ndarray
    edges: np.ndarray
    weight: np.ndarray
    edge_kind: np.ndarray
    emotion_of: np.ndarray
    representative: np.ndarray
    copied: tuple[str, ...]

    def index(self, kind: int, name: str) -> int:
        """The node ``name`` of ``kind``; KeyError if absent."""
        for i, (k, n) in enumerate(zip(self.kind.tolist(), self.names, strict=True)):
            if k == kind and n == name:
                return i
        raise KeyError(f"no node {name!r} of kind {kind}")

    def count(self, kind: int) -> int:
        return int(np.count_nonzero(self.kind == kind))


def _spread(lo: float, hi: float, n: int) -> np.ndarray:
    """``n`` angles spread evenly inside ``[lo, hi]`` (centred cells)."""
    return lo + (hi - lo) * (np.arange(n) + 0.5) / max(n, 1)


def layout_mindmap(mm: MindMap, copied: Iterable[tuple[str, np.ndarray, str]] = ()) -> MapLayout:
    """Lay ``mm`` out as rings (see the module docstring).

    Parameters
    ----------
    mm : MindMap
    copied : iterable of (name, weights (E,), source name)
        Stimuli a character copied from others (shown as extra stimulus nodes).
    """
    ems = mm.emotions
    e = len(ems)
    stim_names = list(mm.stimuli)
    stim_w = [np.asarray(mm.stimuli[s], np.float64) for s in stim_names]
    sources = [""] * len(stim_names)
    for name, w, source in copied:
        if name not in mm.stimuli:
            stim_names.append(name)
            stim_w.append(np.asarray(w, np.float64))
            sources.append(source)
    # a stimulus hangs in the sector of the emotion it moves most (first on ties)
    stim_home = np.array([int(np.argmax(w)) for w in stim_w], np.int64)
    actions = list(mm.actions.values())
    act_home = np.array([mm.emotion_index(a.emotion) for a in actions], np.int64)
    n_act = np.bincount(act_home, minlength=e) if actions else np.zeros(e, np.int64)
    n_stim = np.bincount(stim_home, minlength=e) if stim_names else np.zeros(e, np.int64)
    need = np.maximum(np.maximum(n_act, n_stim), 1).astype(np.float64) + 0.5
    edges_deg = np.concatenate([[0.0], np.cumsum(need)]) / need.sum() * 2 * np.pi
    start = np.pi / 2 + (edges_deg[1] - edges_deg[0]) / 2  # first emotion at the top
    lo, hi = start - edges_deg[:-1], start - edges_deg[1:]  # clockwise
    mid = (lo + hi) / 2

    names: list[str] = [mm.name]
    kind = [CHARACTER]
    angle = [0.0]
    radius = [0.0]
    home = [-1]
    names += list(ems)
    kind += [EMOTION] * e
    angle += mid.tolist()
    radius += [RINGS[0]] * e
    home += list(range(e))
    for j in range(e):
        mine = [i for i, h in enumerate(act_home.tolist()) if h == j]
        for i, a in zip(mine, _spread(lo[j], hi[j], len(mine)).tolist(), strict=True):
            names.append(actions[i].name)
            kind.append(ACTION)
            angle.append(a)
            radius.append(RINGS[1])
            home.append(j)
    for j in range(e):
        mine = [i for i, h in enumerate(stim_home.tolist()) if h == j]
        for i, a in zip(mine, _spread(lo[j], hi[j], len(mine)).tolist(), strict=True):
            names.append(stim_names[i])
            kind.append(STIMULUS)
            angle.append(a)
            radius.append(RINGS[2])
            home.append(j)
    ang, rad = np.asarray(angle), np.asarray(radius)
    pos = np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
    kind_a = np.asarray(kind, np.int8)
    at = {(k, n): i for i, (k, n) in enumerate(zip(kind, names, strict=True))}

    edges, weight, ekind = [], [], []
    for j in range(e):
        edges.append((0, 1 + j))
        weight.append(1.0)
        ekind.append(E_MOOD)
    for a in actions:
        edges.append((at[EMOTION, a.emotion], at[ACTION, a.name]))
        weight.append(a.weight)
        ekind.append(E_ACTION)
    for s, w in zip(stim_names, stim_w, strict=True):
        for j in np.flatnonzero(w > 0).tolist():
            edges.append((at[STIMULUS, s], 1 + j))
            weight.append(float(w[j]))
            ekind.append(E_STIMULUS)
    for a in actions:
        if a.then is not None:
            edges.append((at[ACTION, a.name], at[ACTION, a.then]))
            weight.append(1.0)
            ekind.append(E_CHAIN)
    rep = np.zeros(len(names), bool)
    for aname in mm.representative.values():
        rep[at[ACTION, aname]] = True
    copied_from = [""] * len(names)
    for s, src in zip(stim_names, sources, strict=True):
        copied_from[at[STIMULUS, s]] = src
    return MapLayout(
        names=tuple(names),
        kind=kind_a,
        pos=pos,
        edges=np.asarray(edges, np.int64).reshape(-1, 2),
        weight=np.asarray(weight, np.float64),
        edge_kind=np.asarray(ekind, np.int8),
        emotion_of=np.asarray(home, np.int64),
        representative=rep,
        copied=tuple(copied_from),
    )


def nearest_edge(
    layout: MapLayout, xy: np.ndarray, pos: np.ndarray | None = None
) -> tuple[int, float]:
    """The edge closest to point ``xy`` (2,) and its distance (point-to-segment).

    ``pos`` (N, 2) overrides the layout's node positions (e.g. in pixels). Returns
    ``(-1, inf)`` when there are no edges.
    """
    p = layout.pos if pos is None else np.asarray(pos, np.float64)
    if len(layout.edges) == 0:
        return -1, float("inf")
    a, b = p[layout.edges[:, 0]], p[layout.edges[:, 1]]
    ab = b - a
    t = np.clip(
        np.einsum("ij,ij->i", np.asarray(xy) - a, ab)
        / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12),
        0,
        1,
    )
    d = np.hypot(*(a + t[:, None] * ab - np.asarray(xy)).T)
    k = int(np.argmin(d))
    return k, float(d[k])


def nearest_node(
    layout: MapLayout, xy: np.ndarray, pos: np.ndarray | None = None
) -> tuple[int, float]:
    """The node closest to ``xy`` (2,) and its distance."""
    p = layout.pos if pos is None else np.asarray(pos, np.float64)
    d = np.hypot(*(p - np.asarray(xy)).T)
    k = int(np.argmin(d))
    return k, float(d[k])
