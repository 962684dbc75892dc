"""``crowdface mindmap show --format svg``: the PNG's picture as SVG text (no GL needed).

Same layout (``layout_mindmap``), colours and edge widths as the moderngl painter;
names are XML-escaped. Deterministic: same map, same bytes.
"""

from __future__ import annotations

from collections.abc import Sequence
from xml.sax.saxutils import escape

import numpy as np

from sim.behaviour.mindmap import MindMap
from sim.viewer.mindmap_layout import (
    ACTION,
    CHARACTER,
    E_ACTION,
    E_CHAIN,
    E_MOOD,
    EMOTION,
    layout_mindmap,
)
from sim.viewer.palette import BACKGROUND, emotion_colors

SIZE = 800
PER_ROW = 3
_R = {CHARACTER: 0.07, EMOTION: 0.05, ACTION: 0.028}


def _hex(c) -> str:
    return "#" + "".join(f"{int(round(float(v) * 255)):02x}" for v in c[:3])


def _one(mm: MindMap, ox: float, oy: float) -> list[str]:
    lay = layout_mindmap(mm)
    half = SIZE / 2
    inner = half * 0.72
    px = np.stack([ox + half + lay.pos[:, 0] * inner, oy + half + 20 - lay.pos[:, 1] * inner], 1)
    colors = [_hex(c) for c in emotion_colors(mm.emotions)]
    out = [
        f'<text x="{ox + 10:.1f}" y="{oy + 24:.1f}" class="title">'
        f"{escape(mm.name + (': ' + mm.description if mm.description else ''))}</text>"
    ]
    for (i, j), w, kind in zip(
        lay.edges.tolist(), lay.weight.tolist(), lay.edge_kind.tolist(), strict=True
    ):
        (x1, y1), (x2, y2) = px[i], px[j]
        if kind == E_MOOD:
            style = 'stroke="#737985" stroke-width="1"'
        elif kind == E_CHAIN:
            style = (
                'stroke="#ebebf2" stroke-width="1.5" stroke-dasharray="6 6" '
                'marker-end="url(#arrow)"'
            )
        else:
            home = lay.emotion_of[i if kind == E_ACTION else j]
            opacity = 0.8 if kind == E_ACTION else 0.55
            style = (
                f'stroke="{colors[home]}" stroke-opacity="{opacity}" stroke-width="{1 + 7 * w:.2f}"'
            )
        out.append(f'<line x1="{x1:.1f}" y1="{y1:.1f}" x2="{x2:.1f}" y2="{y2:.1f}" {style}/>')
    for i, (name, kind) in enumerate(zip(lay.names, lay.kind.tolist(), strict=True)):
        x, y = px[i]
        home = lay.emotion_of[i]
        col = "#d9dbe6" if home < 0 else colors[home]
        cls = "label"
        if kind in (CHARACTER, EMOTION):
            r = _R[kind] * half
            inner_fill = (
                ' stroke="#d9dbe6" stroke-width="6" fill="#1a1c24"'
                if kind == CHARACTER
                else f' fill="{col}"'
            )
            out.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="{r:.1f}"{inner_fill}/>')
            ly = y + r + 14
            anchor = "middle"
            lx = x
        else:
            r = (_R[ACTION] if kind == ACTION else 0.036) * half
            if kind == ACTION:
                out.append(
                    f'<circle cx="{x:.1f}" cy="{y:.1f}" r="{r:.1f}" fill="#1f2129" '
                    f'stroke="{col}" stroke-width="3"/>'
                )
                if lay.representative[i]:
                    out.append(
                        f'<circle cx="{x:.1f}" cy="{y:.1f}" r="{r * 1.6:.1f}" fill="none" '
                        'stroke="#ffcc40" stroke-width="2"/>'
                    )
                    cls = "rep"
            else:
                d = r * 1.2
                out.append(
                    f'<polygon points="{x:.1f},{y - d:.1f} {x + d:.1f},{y:.1f} {x:.1f},{y + d:.1f} '
                    f'{x - d:.1f},{y:.1f}" fill="#d9dbe6"/>'
                )
                cls = "dim"
            ux, uy = lay.pos[i] / max(float(np.hypot(*lay.pos[i])), 1e-9)
            lx, ly = x + ux * (r + 8), y - uy * (r + 8) + 4
            anchor = "end" if ux < -0.25 else "start" if ux > 0.25 else "middle"
            ly += 10 if uy < -0.25 else -6 if uy > 0.25 else 0
            if kind == ACTION:  # above or below, as in the PNG
                lx, anchor = x, "middle"
                ly = y - 1.6 * r - 4 if uy > 0 else y + 1.6 * r + 13
        out.append(
            f'<text x="{lx:.1f}" y="{ly:.1f}" text-anchor="{anchor}" class="{cls}">'
            f"{escape(name)}</text>"
        )
    p = mm.params
    out.append(
        f'<text x="{ox + 10:.1f}" y="{oy + SIZE + 30:.1f}" class="dim">decay {p.decay_duration:g}s '
        f"{p.decay_curve}; alpha {p.alpha:g}, beta {p.beta:g}, lambda {p.lam:g}, "
        f"fuzziness {p.fuzziness:g}; gold ring: representative; dashed: then</text>"
    )
    return out


def to_svg(maps: Sequence[MindMap]) -> str:
    """One SVG document with ``maps`` side by side (``PER_ROW`` a row)."""
    cols = min(len(maps), PER_ROW)
    rows = -(-len(maps) // PER_ROW)
    w, h = cols * SIZE, rows * (SIZE + 50)
    body = []
    for k, mm in enumerate(maps):
        body += _one(mm, (k % PER_ROW) * SIZE, (k // PER_ROW) * (SIZE + 50))
    head = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}">',
        '<defs><marker id="arrow" viewBox="0 0 10 10" refX="10" refY="5" '
        'markerWidth="8" markerHeight="8" orient="auto-start-reverse">'
        '<path d="M 0 0 L 10 5 L 0 10 z" fill="#ebebf2"/></marker>',
        "<style>text{font-family:monospace;font-size:13px;fill:#eef0f5}"
        ".title{font-size:16px}.dim{fill:#9ea3ad}.rep{fill:#ffcc40}</style></defs>",
        f'<rect width="{w}" height="{h}" fill="{_hex(BACKGROUND)}"/>',
    ]
    return "\n".join([*head, *body, "</svg>"]) + "\n"
