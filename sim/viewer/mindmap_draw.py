"""Drawing a mind map with moderngl: rings of nodes, weighted edges, bars, labels.

``MindMapPainter.draw`` collects flat triangles (one draw call) and text (the
project's ``TextOverlay``, one more) for a ``MapLayout`` inside a pixel rectangle;
``crowdface mindmap show --format png`` and the viewer's mind-map panel both use it,
so the picture is the same in both. Screen pixels, origin top-left, y down.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim.behaviour.decay import decay_fraction
from sim.behaviour.mindmap import MindMap
from sim.viewer.font5x7 import CELL_H, CELL_W
from sim.viewer.mindmap_layout import (
    ACTION,
    CHARACTER,
    E_ACTION,
    E_CHAIN,
    E_MOOD,
    EMOTION,
    STIMULUS,
    MapLayout,
)
from sim.viewer.palette import emotion_colors
from sim.viewer.shapes import Shapes

Rect = tuple[float, float, float, float]  # x, y, w, h
WHITE = (0.93, 0.94, 0.96, 1.0)
DIM = (0.62, 0.64, 0.68, 1.0)
GOLD = (1.0, 0.80, 0.25, 1.0)
COPIED = (1.0, 0.45, 0.85, 1.0)
RED = (1.0, 0.42, 0.38, 1.0)
PANEL = (0.05, 0.055, 0.07, 1.0)
TRACK = (0.25, 0.26, 0.3, 1.0)
SELECT = (0.35, 0.85, 1.0, 1.0)


@dataclass
class PanelView:
    """What is drawn beside the map itself (plain values; all optional)."""

    title: str = ""
    mood: np.ndarray | None = None  # (E,) of the character shown
    personality: np.ndarray | None = None  # (E,)
    lit_nodes: np.ndarray | None = None  # (N,) bool: the last reaction's path
    lit_edges: np.ndarray | None = None  # (M,) bool
    glow: float = 0.0  # 1 just after a reaction, fading to 0
    reaction: str = ""  # one line about the last reaction
    selected_node: int | None = None
    selected_edge: int | None = None
    status: str = ""
    error: str = ""
    lines: list[str] = field(default_factory=list)  # extra hint lines at the bottom


def map_square(rect: Rect, scale: int) -> tuple[float, float, float]:
    """Centre x, y and half-size (pixels) of the map's square inside ``rect``."""
    x, y, w, h = rect
    info = info_height(scale)
    side = max(min(w, h - info - 22 * scale), 10.0)
    return x + w / 2, y + 22 * scale + side / 2, side / 2


def info_height(scale: int) -> int:
    return 108 * scale


def node_pixels(layout: MapLayout, rect: Rect, scale: int) -> np.ndarray:
    """Pixel positions (N, 2) of the layout's nodes inside ``rect``."""
    cx, cy, half = map_square(rect, scale)
    inner = half * 0.80  # room for the outer labels
    return np.stack([cx + layout.pos[:, 0] * inner, cy - layout.pos[:, 1] * inner], axis=1)


def node_radius(kind: int, half: float) -> float:
    return half * {CHARACTER: 0.07, EMOTION: 0.05, ACTION: 0.028, STIMULUS: 0.03}[kind]


def _rgba(c, a: float = 1.0) -> tuple[float, float, float, float]:
    return (float(c[0]), float(c[1]), float(c[2]), a)


class MindMapPainter:
    """Draws a mind map (and its panel extras) into a rectangle of the bound framebuffer."""

    def __init__(self, ctx: Any) -> None:
        from sim.viewer.text import TextOverlay

        self.shapes = Shapes(ctx)
        self.text = TextOverlay(ctx)

    def release(self) -> None:
        self.shapes.release()
        self.text.release()

    def draw(
        self,
        layout: MapLayout,
        mm: MindMap,
        rect: Rect,
        viewport: tuple[int, int],
        view: PanelView | None = None,
        scale: int = 1,
    ) -> None:
        """Draw ``layout`` of ``mm`` inside ``rect`` and flush (two draw calls)."""
        v = view or PanelView()
        s, t = self.shapes, self.text
        x, y, w, h = rect
        s.box(x, y, w, h, PANEL)
        title_chars = int((w - 16) // (CELL_W * scale))
        t.text((v.title or mm.name)[:title_chars], x + 8, y + 6, WHITE, scale=scale)
        px = node_pixels(layout, rect, scale)
        _, _, half = map_square(rect, scale)
        colors = emotion_colors(mm.emotions)
        lit_e = v.lit_edges if v.lit_edges is not None else np.zeros(len(layout.edges), bool)
        lit_n = v.lit_nodes if v.lit_nodes is not None else np.zeros(len(layout.names), bool)
        glow = float(np.clip(v.glow, 0.0, 1.0))
        self._edges(layout, px, half, colors, lit_e, glow, v.selected_edge)
        self._nodes(layout, px, half, colors, lit_n, glow, v.selected_node, scale)
        self._info(mm, rect, v, colors, scale)
        s.flush(viewport)
        t.flush(viewport)

    def _edges(self, layout, px, half, colors, lit, glow, selected) -> None:
        s = self.shapes
        base = max(half / 220.0, 0.6)
        for k, ((i, j), wgt, kind) in enumerate(
            zip(
                layout.edges.tolist(),
                layout.weight.tolist(),
                layout.edge_kind.tolist(),
                strict=True,
            )
        ):
            a, b = px[i], px[j]
            if kind == E_MOOD:
                col, width = (0.45, 0.47, 0.52, 0.6), base
            elif kind == E_CHAIN:
                col, width = (0.92, 0.92, 0.95, 0.9), 1.5 * base
            else:
                home = layout.emotion_of[i if kind == E_ACTION else j]
                col = _rgba(colors[home], 0.55 if kind != E_ACTION else 0.8)
                width = base * (1.0 + 7.0 * wgt)
            if lit[k] and glow > 0:
                s.segment(a, b, width + 6 * base, (1.0, 1.0, 1.0, 0.35 * glow))
                col = (*col[:3], min(1.0, col[3] + 0.45 * glow))
            if k == selected:
                s.segment(a, b, width + 5 * base, SELECT)
            if kind == E_CHAIN:
                self._arrow(a, b, node_radius(ACTION, half), width, col)
            else:
                s.segment(a, b, width, col)

    def _arrow(self, a, b, r_end: float, width: float, col) -> None:
        """A dashed arrow from ``a`` to ``b``, stopping at the target's rim."""
        d = b - a
        length = float(np.hypot(*d))
        if length < 1e-6:
            return
        u = d / length
        end = b - u * (r_end + 2)
        dash = max(6.0, width * 4)
        n_dash = max(int((length - r_end) / (2 * dash)), 1)
        k = np.arange(n_dash)[:, None]
        p0 = a + u * (2 * k * dash)
        p1 = a + u * np.minimum(2 * k * dash + dash, length - r_end - 2)
        self.shapes.segments(p0, p1, width, col)
        n = np.array([-u[1], u[0]])
        head = max(8.0, width * 5)
        self.shapes.triangles(
            [end, end - u * head + n * head / 2, end - u * head - n * head / 2], col
        )

    def _nodes(self, layout, px, half, colors, lit, glow, selected, scale) -> None:
        s = self.shapes
        self._plates: list[tuple[float, float, float, float]] = []
        for i, (name, kind) in enumerate(zip(layout.names, layout.kind.tolist(), strict=True)):
            c = px[i]
            r = node_radius(kind, half)
            home = layout.emotion_of[i]
            col = (0.85, 0.86, 0.9, 1.0) if home < 0 else _rgba(colors[home])
            if lit[i] and glow > 0:
                s.polygon(c, r * 1.9, (1.0, 1.0, 1.0, 0.3 * glow))
            if i == selected:
                s.ring(c, r * 1.5, max(2.0, r * 0.25), SELECT)
            label_col = WHITE
            if kind == CHARACTER:
                s.polygon(c, r, col)
                s.polygon(c, r * 0.7, (0.1, 0.11, 0.14, 1.0))
            elif kind == EMOTION:
                s.polygon(c, r, col)
            elif kind == ACTION:
                s.polygon(c, r, (0.12, 0.13, 0.16, 1.0))
                s.ring(c, r, max(1.5, r * 0.35), col)
                if layout.representative[i]:
                    s.ring(c, r * 1.6, max(1.5, r * 0.25), GOLD)
                    label_col = GOLD
            else:
                fill = COPIED if layout.copied[i] else (0.85, 0.86, 0.9, 1.0)
                s.polygon(c, r * 1.2, fill, sides=4, turn=np.pi / 2)  # a diamond
                label_col = COPIED if layout.copied[i] else DIM
            label = name + (f" (from {layout.copied[i]})" if layout.copied[i] else "")
            self._label(label, c, r, layout.pos[i], kind, label_col, scale)
        for plate in self._plates:
            s.box(*plate, (0.05, 0.055, 0.07, 0.72))

    def _label(self, label: str, c, r: float, unit, kind: int, color, scale: int) -> None:
        cw, ch = CELL_W * scale, CELL_H * scale
        width = len(label) * cw
        if kind == CHARACTER:
            x, y = c[0] - width / 2, c[1] + r + 4
        elif kind == EMOTION:
            x, y = c[0] - width / 2, c[1] + r + 3
        elif kind == ACTION:  # above or below, away from the centre: clear of stimulus labels
            x = c[0] - width / 2
            y = c[1] - 1.6 * r - 2 - ch if unit[1] > 0 else c[1] + 1.6 * r + 2
        else:  # stimuli: the label sits outside the node, away from the centre
            ux, uy = unit / max(float(np.hypot(*unit)), 1e-9)
            gap = r + 4 * scale
            x = c[0] + ux * gap - (width if ux < -0.25 else width / 2 if ux <= 0.25 else 0)
            y = (
                c[1]
                - uy * gap
                - ch / 2
                + (ch / 2 + 2 if uy < -0.25 else -ch / 2 - 2 if uy > 0.25 else 0)
            )
        # a dark plate under the label keeps it readable where edges cross it
        self._plates.append((x - 2, y - 1, width + 3, ch + 1))
        self.text.text(label, float(x), float(y), color, scale=scale)

    def _info(self, mm: MindMap, rect: Rect, v: PanelView, colors, scale: int) -> None:
        s, t = self.shapes, self.text
        x, y, w, h = rect
        ch = CELL_H * scale
        top = y + h - info_height(scale) + 4 * scale
        p = mm.params
        # decay curve: the mood's way back to personality over the duration
        gw, gh = 90 * scale, 34 * scale
        gx, gy = x + 10, top + ch + 4
        decay_label = f"decay {p.decay_duration:g}s {p.decay_curve}"
        t.text(decay_label, gx, top, DIM, scale=scale)
        s.box(gx, gy, gw, gh, TRACK)
        u = np.linspace(0.0, 1.0, 32)
        curve = 1.0 - decay_fraction(u, p.decay_curve)
        s.polyline(np.stack([gx + u * gw, gy + gh - curve * gh], 1), 1.5 * scale, WHITE)
        # mood model parameters as small bars
        bx = gx + max(gw, (len(decay_label) + 1) * CELL_W * scale) + 10 * scale
        t.text("mood model", bx, top, DIM, scale=scale)
        bars = (("alpha", p.alpha), ("beta", p.beta), ("lambda", p.lam), ("fuzz", p.fuzziness))
        for k, (name, val) in enumerate(bars):
            yy = gy + k * (gh / 4)
            t.text(name, bx, yy, DIM, scale=scale)
            s.box(bx + 7 * CELL_W * scale, yy + 1, 40 * scale, gh / 4 - 3, TRACK)
            s.box(bx + 7 * CELL_W * scale, yy + 1, 40 * scale * val, gh / 4 - 3, WHITE)
        # personality and mood: one bar per emotion, in the emotion's colour
        cx = bx + 7 * CELL_W * scale + 40 * scale + 14 * scale
        for title, vec in (("personality", v.personality), ("mood", v.mood)):
            if vec is None:
                continue
            t.text(title, cx, top, DIM, scale=scale)
            e = len(mm.emotions)
            bw = max(min(10 * scale, (w - (cx - x) - 10) / max(2 * e, 1)), 2)
            for j in range(e):
                val = float(np.clip(vec[j], 0.0, 1.0))
                s.box(cx + j * (bw + 2), gy, bw, gh, TRACK)
                s.box(cx + j * (bw + 2), gy + gh * (1 - val), bw, gh * val, _rgba(colors[j]))
            cx += max(e * (bw + 2), len(title) * CELL_W * scale) + 12 * scale
        ly = gy + gh + 6 * scale
        for text, col in (
            (v.reaction, WHITE),
            (v.error, RED),
            (v.status, DIM),
            *((ln, DIM) for ln in v.lines),
        ):
            if text and ly + ch <= y + h:
                t.text(text[: int((w - 16) // (CELL_W * scale))], x + 10, ly, col, scale=scale)
                ly += ch + 2
