"""Views of a mind map for authors: an indented text tree, Graphviz DOT, plain dicts.

The hierarchy is character -> emotions -> (performing actions, stimuli), with edge
weights; chains (``then:``) and representative actions are marked.
"""

from __future__ import annotations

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
                    extra += f"  then {' -> '.join(x.name for x in mm.chain(a.name)[1:])}"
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


def _q(s: str) -> str:
    """A DOT quoted string (backslashes, quotes and newlines escaped)."""
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def to_dot(mm: MindMap) -> str:
    """The map as a Graphviz digraph: character -> emotions -> actions and stimuli.

    Stimulus edges hang under their emotion but point at it (``dir=back``): a
    stimulus moves the emotion. Representative actions have bold edges; chains are
    dashed ``then`` edges between actions.
    """
    out = [
        f"digraph {_q(mm.name)} {{",
        "  rankdir=LR;",
        '  node [fontname="Helvetica"]; edge [fontname="Helvetica", fontsize=10];',
        f"  {_q('c:' + mm.name)} [label={_q(mm.name)}, shape=doubleoctagon];",
    ]
    for emotion in mm.emotions:
        e = _q("e:" + emotion)
        out.append(f"  {e} [label={_q(emotion)}, shape=ellipse];")
        out.append(f"  {_q('c:' + mm.name)} -> {e};")
        for a in mm.actions_of(emotion):
            bold = ", penwidth=2.5" if mm.representative.get(emotion) == a.name else ""
            out.append(
                f"  {_q('a:' + a.name)} [label={_q(a.name + chr(10) + '[' + a.label + ']')}, "
                "shape=box, style=rounded];"
            )
            out.append(f"  {e} -> {_q('a:' + a.name)} [label={_q(_w(a.weight))}{bold}];")
        for s, w in _stimuli_of(mm, emotion):
            out.append(f"  {e} -> {_q('s:' + s)} [label={_q(_w(w))}, dir=back];")
    for s in mm.stimuli:
        out.append(f"  {_q('s:' + s)} [label={_q(s)}, shape=diamond];")
    for a in mm.actions.values():
        if a.then:
            out.append(
                f"  {_q('a:' + a.name)} -> {_q('a:' + a.then)} "
                '[label="then", style=dashed, constraint=false];'
            )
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
