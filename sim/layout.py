"""Scene -> layout rows: one row per character, in scene order (named, then crowds).

Pure numpy: what every character starts with, drawn from the world's one rng in a
fixed order (crowd by crowd: positions, personality, mood), so the same scene and
seed give the same rows.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sim import crowd_layouts
from sim.rows import PerBlock, RowBlock, RowNames, Rows
from sim.scene.schema import CrowdSpec, Scene


@dataclass(slots=True)
class Layout:
    """The starting rows of a scene's N characters (E emotions).

    Attributes
    ----------
    rows : the row blocks (``sim.rows.Rows``): a named character or a crowd each.
    names : N unique names (crowd members are ``crowd-001`` ...), made when read.
    crowd : per row, the generated crowd it belongs to, or None.
    mindmap_id : (N,) int16, index into ``mindmaps`` (the scene's mind map names).
    position : (N, 2) float32 metres.
    personality, mood, context : (N, E) float32.
    radius : (N,) float32 perception radius, metres.
    affection : per row, source name -> (E,) weights (one mapping per block).

    ``sim.assembly`` adopts the arrays as the world's table columns (no copy): once a
    world is built from it they are the live state, not the start.
    """

    rows: Rows
    mindmaps: list[str]
    mindmap_id: np.ndarray
    position: np.ndarray
    personality: np.ndarray
    mood: np.ndarray
    context: np.ndarray
    radius: np.ndarray

    @property
    def n(self) -> int:
        return self.rows.n

    @property
    def names(self) -> RowNames:
        return self.rows.names

    @property
    def crowd(self) -> Sequence[str | None]:
        return PerBlock(self.rows, [b.crowd for b in self.rows.blocks])

    @property
    def affection(self) -> Sequence[dict[str, np.ndarray]]:
        return PerBlock(self.rows, [b.affection for b in self.rows.blocks])


def layout_rows(scene: Scene, rng: np.random.Generator) -> Layout:
    """The rows of ``scene``'s characters, crowd values drawn from ``rng``.

    Built per block (a named character, a crowd), never per crowd member.
    """
    e = len(scene.emotions)
    blocks: list[RowBlock] = []
    pos, pers, mood, own_ctx, radius = [], [], [], [], []
    for c in scene.characters:
        row = len(blocks)
        blocks.append(RowBlock(row, row + 1, c.name, None, c.mindmap, c.affection))
        pos.append(np.asarray(c.position, np.float32)[None])
        pers.append(c.personality[None])
        mood.append(c.mood[None])
        own_ctx.append(None if c.context is None else c.context[None])
        radius.append(c.perception_radius)
    row = len(blocks)
    for cr in scene.crowds:
        blocks.append(RowBlock(row, row + cr.count, cr.name, cr.name, cr.mindmap, cr.affection))
        row += cr.count
        pos.append(crowd_positions(cr, rng))
        p = rng.uniform(cr.personality_lo, cr.personality_hi, (cr.count, e)).astype(np.float32)
        pers.append(p)
        if cr.mood_lo is None:
            mood.append(p)  # concatenated: a copy of its own
        else:
            mood.append(rng.uniform(cr.mood_lo, cr.mood_hi, (cr.count, e)).astype(np.float32))
        own_ctx.append(None if cr.context is None else cr.context)
        radius.append(cr.perception_radius)
    rows = Rows(blocks)
    n = rows.n
    position = np.concatenate(pos, dtype=np.float32) if pos else np.zeros((0, 2), np.float32)
    context = np.zeros((n, e), np.float32)
    # background context: the last listed zone holding the character wins; own beats zones
    for zone in scene.contexts:
        context[zone.contains(position.astype(np.float64))] = zone.weights
    for block, chunk in zip(rows.blocks, own_ctx, strict=True):
        if chunk is not None:
            context[block.start : block.stop] = chunk
    mindmaps = list(scene.mindmaps)
    default_r = scene.perception.radius
    return Layout(
        rows=rows,
        mindmaps=mindmaps,
        mindmap_id=rows.per_row([mindmaps.index(b.mindmap) for b in rows.blocks], np.int16),
        position=position,
        personality=_rows(pers, e),
        mood=_rows(mood, e),
        context=context,
        radius=rows.per_row([default_r if r is None else r for r in radius], np.float32),
    )


def _rows(chunks: list[np.ndarray], e: int) -> np.ndarray:
    return np.concatenate(chunks, dtype=np.float32) if chunks else np.zeros((0, e), np.float32)


def crowd_positions(cr: CrowdSpec, rng: np.random.Generator) -> np.ndarray:
    """Positions (count, 2) float32 of a crowd's members."""
    n, (cx, cy), (w, h) = cr.count, cr.center, cr.size
    if cr.layout == "scatter":
        return crowd_layouts.scatter(n, cr.center, cr.size, rng).astype(np.float32)
    if cr.layout == "clusters":
        return crowd_layouts.clusters(n, cr.center, cr.size, rng, cr.groups).astype(np.float32)
    if cr.layout == "rows":
        return crowd_layouts.rows(n, cr.center, cr.size, rng, cr.jitter).astype(np.float32)
    if cr.layout == "ring":
        a = 2 * np.pi * np.arange(n) / n
        xy = np.stack([cx + cr.radius * np.cos(a), cy + cr.radius * np.sin(a)], 1)
    elif cr.layout == "random":
        xy = np.stack(
            [rng.uniform(cx - w / 2, cx + w / 2, n), rng.uniform(cy - h / 2, cy + h / 2, n)], 1
        )
    else:
        cols = max(1, int(np.ceil(np.sqrt(n * (w / h if h > 0 else n)))))
        rows = int(np.ceil(n / cols))
        gx = np.linspace(cx - w / 2, cx + w / 2, cols) if cols > 1 else np.array([cx])
        gy = np.linspace(cy + h / 2, cy - h / 2, rows) if rows > 1 else np.array([cy])
        xx, yy = np.meshgrid(gx, gy)  # filled from the top row down, left to right
        xy = np.stack([xx.ravel(), yy.ravel()], 1)[:n]
    return xy.astype(np.float32)
