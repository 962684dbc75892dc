"""``crowdface mindmap show --format png``: mind maps drawn offscreen (EGL) into a PNG."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from sim.behaviour.mindmap import MindMap
from sim.viewer.mindmap_draw import PanelView
from sim.viewer.png import write_png

#: One map's cell, pixels (labels at scale 2 need about this much room).
CELL = (1000, 1000)
#: Maps per row when a scene's maps share one picture.
PER_ROW = 3


def render_mindmaps(
    maps: Sequence[MindMap],
    path: str | Path,
    *,
    personality: Mapping[str, np.ndarray] | None = None,
    cell: tuple[int, int] = CELL,
) -> Path:
    """Draw ``maps`` side by side (``PER_ROW`` a row) and write a PNG atomically.

    ``personality`` gives bars to show per map name (e.g. a scene's mean personality
    of the characters using it).

    Raises
    ------
    ViewerError
        "no EGL: ..." (the same one-line error as ``crowdface run --render``).
    """
    from sim.viewer.context import create_offscreen, release_offscreen
    from sim.viewer.mindmap_draw import MindMapPainter
    from sim.viewer.mindmap_layout import layout_mindmap
    from sim.viewer.offscreen import Canvas

    cols = min(len(maps), PER_ROW)
    rows = -(-len(maps) // PER_ROW)
    size = (cols * cell[0], rows * cell[1])
    scale = 2 if min(cell) >= 800 else 1
    ctx = create_offscreen()
    try:
        canvas = Canvas(ctx, size)
        painter = MindMapPainter(ctx)
        canvas.begin()
        for k, mm in enumerate(maps):
            rect = ((k % PER_ROW) * cell[0], (k // PER_ROW) * cell[1], *cell)
            pers = None if personality is None else personality.get(mm.name)
            view = PanelView(
                title=f"{mm.name}" + (f": {mm.description}" if mm.description else ""),
                personality=pers,
                lines=[
                    *([] if pers is not None else ["personality: per character, in the scene"]),
                    "ring: representative action   dashed arrow: then: chain",
                    "diamond: stimulus   edge width: weight",
                ],
            )
            painter.draw(layout_mindmap(mm), mm, rect, size, view, scale=scale)
        image = canvas.read()
        painter.release()
        canvas.release()
    finally:
        release_offscreen(ctx)
    return write_png(path, image)
