"""Views of a mind map for authors: an indented text tree, Graphviz DOT, plain dicts.

The hierarchy is character -> emotions -> (performing actions, stimuli), with edge
weights; chains (``then:``) and representative actions are marked.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict
from typing import Any

from sim.behaviour.mindmap import MindMap


def _num(x: float) -> str:
    return f"{x:.3g}"


def _w(x: float) -> str:
    """A weight, two decimals unless it has more (aligned columns)."""
    return f"{x:.2f}" if abs(round(x, 2) - x) < 1e-12 else f"{x:.4g}"


def _stimuli_of(mm: MindMap, emotion: str) -> list[tuple[str, float]]:
    j = mm.emotion_index(emotion)
    return [(s, float(w[j])) for s, w in mm.stimuli.items() if w[j] > 0]


def _params_lines(mm: MindMap) -> list[str]:
    p = mm.params
    hints = f", hint every {_num(p.hint_interval)}s" if p.hint_interval else ", no hints"
    return [
        f"mood: alpha {_num(p.alpha)}, beta {_num(p.beta)}, lambda {_num(p.lam)}, form {p.form}",
        f"decay: {_num(p.decay_duration)}s {p.decay_curve}{hints}",
        f"fuzziness: {_num(p.fuzziness)}",
    ]


def to_text(mm: MindMap) -> str:
    """The map as an indented tree, one line per node, weights beside each edge."""
    head = f"{mm.name}" + (f": {mm.description}" if mm.description else "")
    lines = [head, *("  " + s for s in _params_lines(mm))]
    for emotion in mm.emotions:
        actions = mm.actions_of(emotion)
        stimuli = _stimuli_of(mm, emotion)
        if not actions and not stimuli:
            lines.append(f"  {emotion}  (no actions or stimuli)")
            continue
        lines.append(f"  {emotion}")
        if actions:
            lines.append("    actions")
            width = max(len(a.name) for a in actions)
            for a in actions:
                extra = ""
                if a.then:
                    extra += f"  then {_chain_text(mm, a.name)}"
                if mm.representative.get(emotion) == a.name:
                    extra += "  (representative)"
                lines.append(f"      {a.name:<{width}}  {_w(a.weight):>5}  [{a.label}]{extra}")
        if stimuli:
            lines.append("    stimuli")
            width = max(len(s) for s, _ in stimuli)
            for s, w in stimuli:
                lines.append(f"      {s:<{width}}  {_w(w):>5}")
    # all-zero stimuli hang under no emotion, but the author wrote them: show them
    if silent := [s for s, w in mm.stimuli.items() if not w.any()]:
        lines.append(f"  stimuli with no weights: {', '.join(silent)}")
    return "\n".join(lines) + "\n"


#: Steps of a ``then:`` chain shown beside an action (every action shows its own, so
#: showing whole chains would make the output grow with the square of their length).
CHAIN_SHOWN = 4


def _chain_text(mm: MindMap, name: str) -> str:
    """``b -> c -> d`` after action ``name``, at most ``CHAIN_SHOWN`` steps (then ``...``)."""
    names, nxt = [], mm.actions[name].then
    while nxt is not None and len(names) < CHAIN_SHOWN:
        names.append(nxt)
        nxt = mm.actions[nxt].then
    return " -> ".join(names) + (" -> ..." if nxt is not None else "")


def _q(s: str) -> str:
    """A DOT quoted string (backslashes, quotes and newlines escaped)."""
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


_HEAD = [
    "  rankdir=LR;",
    '  node [fontname="Helvetica"]; edge [fontname="Helvetica", fontsize=10];',
]


def _dot_body(mm: MindMap, prefix: str = "", indent: str = "  ") -> list[str]:
    """Nodes and edges of one map; node ids carry ``prefix`` (unique across maps)."""

    def n(kind: str, name: str) -> str:
        return _q(f"{prefix}{kind}:{name}")

    c = n("c", mm.name)
    out = [f"{c} [label={_q(mm.name)}, shape=doubleoctagon];"]
    for emotion in mm.emotions:
        e = n("e", emotion)
        out.append(f"{e} [label={_q(emotion)}, shape=ellipse];")
        out.append(f"{c} -> {e};")
        for a in mm.actions_of(emotion):
            bold = ", penwidth=2.5" if mm.representative.get(emotion) == a.name else ""
            out.append(
                f"{n('a', a.name)} [label={_q(a.name + chr(10) + '[' + a.label + ']')}, "
                "shape=box, style=rounded];"
            )
            out.append(f"{e} -> {n('a', a.name)} [label={_q(_w(a.weight))}{bold}];")
        for s, w in _stimuli_of(mm, emotion):
            out.append(f"{e} -> {n('s', s)} [label={_q(_w(w))}, dir=back];")
    for s in mm.stimuli:
        out.append(f"{n('s', s)} [label={_q(s)}, shape=diamond];")
    for a in mm.actions.values():
        if a.then:
            out.append(
                f"{n('a', a.name)} -> {n('a', a.then)} "
                '[label="then", style=dashed, constraint=false];'
            )
    return [indent + line for line in out]


def to_dot(mm: MindMap) -> str:
    """The map as a Graphviz digraph: character -> emotions -> actions and stimuli.

    Stimulus edges hang under their emotion but point at it (``dir=back``): a
    stimulus moves the emotion. Representative actions have bold edges; chains are
    dashed ``then`` edges between actions.
    """
    return "\n".join([f"digraph {_q(mm.name)} {{", *_HEAD, *_dot_body(mm), "}"]) + "\n"


def to_dot_all(maps: Iterable[MindMap], title: str = "mindmaps") -> str:
    """Several maps as one digraph, each rooted at its character node.

    ``dot`` renders one graph per output file, so a scene's maps go in one. Node ids
    are prefixed with the map's name, so maps sharing action or stimulus names stay
    apart. (No clusters: dot's ranking fails on clusters with ``constraint=false``.)
    """
    out = [f"digraph {_q(title)} {{", *_HEAD]
    for mm in maps:
        out.extend(_dot_body(mm, prefix=mm.name + "/"))
    out.append("}")
    return "\n".join(out) + "\n"


def to_dict(mm: MindMap) -> dict[str, Any]:
    """The map as plain JSON-ready data (stimulus weights listed where non-zero)."""
    return {
        "name": mm.name,
        "description": mm.description,
        "emotions": list(mm.emotions),
        "stimuli": {
            s: {e: float(w[i]) for i, e in enumerate(mm.emotions) if w[i] > 0}
            for s, w in mm.stimuli.items()
        },
        "actions": {n: asdict(a) for n, a in mm.actions.items()},
        "representative": dict(mm.representative),
        "params": asdict(mm.params),
    }
