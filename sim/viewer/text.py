"""Overlay text and boxes (help, readout, errors) from the 5x7 bitmap font.

Quads are collected on the CPU and drawn in one instanced call per ``flush``.
Coordinates are screen pixels, origin top-left, y down.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.viewer.font5x7 import BLOCK, CELL_H, CELL_W, atlas
from sim.viewer.shaderlib import source

Color = tuple[float, float, float, float]


def text_size(text: str, scale: int = 2) -> tuple[int, int]:
    """Pixel size of ``text`` (several lines allowed) at ``scale``."""
    lines = text.split("\n")
    return max(len(s) for s in lines) * CELL_W * scale, len(lines) * CELL_H * scale


class TextOverlay:
    """Collects glyph and box quads; ``flush(viewport)`` draws them all in one call."""

    def __init__(self, ctx: Any) -> None:
        import moderngl

        self.ctx = ctx
        self.program = ctx.program(
            vertex_shader=source("text.vert.glsl"), fragment_shader=source("text.frag.glsl")
        )
        img = atlas()
        self.texture = ctx.texture((img.shape[1], img.shape[0]), 1, img.tobytes())
        self.texture.filter = moderngl.NEAREST, moderngl.NEAREST
        self._buf = ctx.buffer(reserve=48 * 64, dynamic=True)
        self.vao = ctx.vertex_array(
            self.program, [(self._buf, "4f 4f 4f /i", "i_rect", "i_uv", "i_color")]
        )
        self._quads: list[np.ndarray] = []
        self.draw_calls = 0

    def box(self, x: float, y: float, w: float, h: float, color: Color) -> None:
        """A solid box."""
        u = BLOCK * CELL_W
        self._quads.append(np.array([[x, y, w, h, u, 0, u + CELL_W, CELL_H, *color]], np.float32))

    def text(self, text: str, x: float, y: float, color: Color, scale: int = 2) -> None:
        """``text`` with its top-left corner at ``(x, y)``; ``\\n`` starts a new line."""
        rows = []
        for j, line in enumerate(text.split("\n")):
            codes = np.frombuffer(line.encode("ascii", "replace"), np.uint8).astype(np.float32)
            codes[(codes < 32) | (codes > 126)] = ord("?")
            keep = codes != 32
            i = np.nonzero(keep)[0].astype(np.float32)
            q = np.empty((len(i), 12), np.float32)
            q[:, 0] = x + i * CELL_W * scale
            q[:, 1] = y + j * CELL_H * scale
            q[:, 2] = CELL_W * scale
            q[:, 3] = CELL_H * scale
            q[:, 4] = codes[keep] * CELL_W
            q[:, 5] = 0
            q[:, 6] = q[:, 4] + CELL_W
            q[:, 7] = CELL_H
            q[:, 8:] = color
            rows.append(q)
        self._quads += rows

    def flush(self, viewport: tuple[int, int]) -> None:
        """Draw everything collected since the last flush (one draw call), then forget it."""
        import moderngl

        quads = np.concatenate(self._quads) if self._quads else np.zeros((0, 12), np.float32)
        self._quads = []
        if len(quads) == 0:
            return
        if self._buf.size < quads.nbytes:
            self._buf.orphan(quads.nbytes)
        self._buf.write(quads)
        self.program["u_viewport"].value = (float(viewport[0]), float(viewport[1]))
        self.program["u_atlas"].value = 0
        self.texture.use(0)
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        self.vao.render(moderngl.TRIANGLE_STRIP, vertices=4, instances=len(quads))
        self.draw_calls += 1

    def release(self) -> None:
        for obj in (self.vao, self._buf, self.texture, self.program):
            obj.release()
