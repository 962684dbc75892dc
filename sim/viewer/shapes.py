"""Flat-coloured triangles for overlays: thick segments, discs, rings, boxes, polylines.

Collected on the CPU (numpy) and drawn in one call per ``flush``; screen pixels, origin
top-left, y down (``shaders/shapes.*.glsl``). The mind-map picture is drawn with it;
anything else that needs lines or discs over the crowd can use it too.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.viewer.shaderlib import source


class Shapes:
    """Flat triangles collected on the CPU, drawn in one call by ``flush``."""

    def __init__(self, ctx: Any) -> None:
        self.ctx = ctx
        self.program = ctx.program(
            vertex_shader=source("shapes.vert.glsl"), fragment_shader=source("shapes.frag.glsl")
        )
        self._buf = ctx.buffer(reserve=24 * 3 * 1024, dynamic=True)
        self.vao = ctx.vertex_array(self.program, [(self._buf, "2f 4f", "in_px", "in_color")])
        self._tris: list[np.ndarray] = []

    def triangles(self, xy: np.ndarray, color) -> None:
        """Triangles ``xy`` (3k, 2) pixels in one colour."""
        xy = np.asarray(xy, np.float32).reshape(-1, 2)
        out = np.empty((len(xy), 6), np.float32)
        out[:, :2] = xy
        out[:, 2:] = color
        self._tris.append(out)

    def segment(self, a, b, width: float, color) -> None:
        self.segments(np.asarray(a)[None], np.asarray(b)[None], width, color)

    def segments(self, a: np.ndarray, b: np.ndarray, width: float, color) -> None:
        """Thick segments ``a[k] -> b[k]``, shapes (K, 2), as two triangles each."""
        a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
        d = b - a
        n = np.stack([-d[:, 1], d[:, 0]], 1)
        n *= (width / 2) / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
        self.triangles(np.stack([a + n, a - n, b + n, b + n, a - n, b - n], 1), color)

    def polygon(self, center, radius: float, color, sides: int = 24, turn: float = 0.0) -> None:
        """A filled regular polygon (a disc with many sides, a diamond with 4)."""
        t = turn + 2 * np.pi * np.arange(sides + 1) / sides
        ring = np.asarray(center) + radius * np.stack([np.cos(t), np.sin(t)], 1)
        c = np.repeat(np.asarray(center, np.float64)[None], sides, 0)
        self.triangles(np.stack([c, ring[:-1], ring[1:]], 1), color)

    def ring(self, center, radius: float, width: float, color, sides: int = 28) -> None:
        t = 2 * np.pi * np.arange(sides + 1) / sides
        u = np.stack([np.cos(t), np.sin(t)], 1)
        o, i = center + (radius + width / 2) * u, center + (radius - width / 2) * u
        quads = np.stack([o[:-1], i[:-1], o[1:], o[1:], i[:-1], i[1:]], 1)
        self.triangles(quads, color)

    def box(self, x: float, y: float, w: float, h: float, color) -> None:
        self.triangles(
            [(x, y), (x, y + h), (x + w, y), (x + w, y), (x, y + h), (x + w, y + h)], color
        )

    def polyline(self, xy: np.ndarray, width: float, color) -> None:
        self.segments(xy[:-1], xy[1:], width, color)

    def flush(self, viewport: tuple[int, int]) -> None:
        import moderngl

        tris = np.concatenate(self._tris) if self._tris else np.zeros((0, 6), np.float32)
        self._tris = []
        if not len(tris):
            return
        if self._buf.size < tris.nbytes:
            self._buf.orphan(tris.nbytes)
        self._buf.write(tris)
        self.program["u_viewport"].value = (float(viewport[0]), float(viewport[1]))
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        self.vao.render(moderngl.TRIANGLES, vertices=len(tris))

    def release(self) -> None:
        for obj in (self.vao, self._buf, self.program):
            obj.release()
