"""The crowd renderer: every face of the crowd in ONE instanced draw call.

Per-instance data lives in shader storage buffers: the poses (N * L vec2, face pixels),
the faces (position and anchor) and the tints (RGBA8). The vertex shader turns
``gl_VertexID`` into (primitive, corner) through a static primitive table (points, then
contour segments), so points and lines come out of the same call: each primitive is an
anti-aliased quad (4 indexed vertices). Faces under ``LINES_BELOW_PX`` on screen are
drawn in lines mode instead (GL_LINES, contour segments only, 2 vertices each), where
quads would be sub-pixel anyway: still one call, indexed by landmark so each landmark
is shaded once (68 vertices a face instead of 524 in quads mode).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from sim.viewer.camera import Camera
from sim.viewer.contours import primitive_table
from sim.viewer.layout import Layout
from sim.viewer.palette import pack_rgba8
from sim.viewer.shaderlib import source

#: Indices per quad primitive (two triangles over 4 vertices).
VERTS_PER_PRIM = 6
FLAG_SELECTED = 1
#: Faces shorter than this on screen (pixels) are drawn in lines mode.
LINES_BELOW_PX = 32.0


def line_px(face_px: float) -> float:
    """Line width in pixels for faces ``face_px`` pixels tall on screen."""
    return float(np.clip(face_px / 110.0, 0.6, 2.2))


def point_px(face_px: float) -> float:
    """Point diameter in pixels for faces ``face_px`` pixels tall on screen."""
    return float(np.clip(face_px / 55.0, 1.0, 4.0))


class CrowdRenderer:
    """Draws N faces of L landmarks each.

    ``draw_calls`` counts the GL draw calls this renderer issued; ``last_upload_bytes``
    is what the last ``draw`` wrote to GL buffers, ``last_instances`` how many faces it
    drew (after culling) and ``last_mode`` "quads" or "lines".
    """

    def __init__(self, ctx: Any, n_landmarks: int = 68) -> None:
        import moderngl

        self.ctx = ctx
        self.n_landmarks = int(n_landmarks)
        self.program = ctx.program(
            vertex_shader=source("crowd.vert.glsl"), fragment_shader=source("crowd.frag.glsl")
        )
        prims = primitive_table(self.n_landmarks)
        self.n_points = self.n_landmarks
        self.n_prims = len(prims)
        self._prims = ctx.buffer(prims.tobytes())
        quad = np.array([0, 1, 2, 0, 2, 3], np.uint32)
        corners = (4 * np.arange(self.n_prims, dtype=np.uint32)[:, None] + quad).ravel()
        self._index = ctx.buffer(corners.tobytes())
        self._poses = ctx.buffer(reserve=8, dynamic=True)
        self._faces = ctx.buffer(reserve=16, dynamic=True)
        self._tints = ctx.buffer(reserve=4, dynamic=True)
        self.vao = ctx.vertex_array(
            self.program, [], index_buffer=self._index, index_element_size=4
        )
        segments = prims[self.n_points :].astype(np.uint32)
        self._line_index = ctx.buffer(segments.tobytes() if len(segments) else b"\0" * 8)
        self.vao_lines = ctx.vertex_array(
            self.program, [], index_buffer=self._line_index, index_element_size=4
        )
        self._moderngl = moderngl
        self.draw_calls = 0
        self.last_upload_bytes = 0
        self.last_mode = "quads"
        self.last_instances = 0

    def draw(
        self,
        poses: np.ndarray,
        positions: np.ndarray,
        colors: np.ndarray,
        camera: Camera,
        layout: Layout,
        viewport: tuple[int, int],
        *,
        selected: int | None = None,
        points: bool = True,
        lines: bool = True,
        lod: bool = True,
        cull: bool = True,
    ) -> None:
        """Draw the crowd into the bound framebuffer (one draw call).

        Parameters
        ----------
        poses : array_like, shape (N, L, 2)
            Landmarks, face pixels (y down).
        positions : array_like, shape (N, 2)
            World positions (y up).
        colors : array_like, shape (N, 3)
            Tints in [0, 1] (``palette.mood_colors``).
        camera, layout, viewport
            View, face placement and framebuffer size in pixels.
        selected : int, optional
            Face drawn highlighted.
        points, lines : bool
            Which primitives to draw (still one call: a sub-range of the table).
        lod : bool
            Use lines mode for faces under ``LINES_BELOW_PX`` pixels tall.
        cull : bool
            Upload and draw only the faces near the viewport.
        """
        mgl = self._moderngl
        poses, positions, colors = self._check(poses, positions, colors, layout)
        self.last_instances = len(poses)
        if cull:
            keep = self.visible(positions, camera, layout, viewport)
            if keep is not None:
                idx = np.nonzero(keep)[0]
                if selected is not None:
                    hit = np.searchsorted(idx, selected)
                    selected = int(hit) if hit < len(idx) and idx[hit] == selected else None
                poses, positions, colors = poses[idx], positions[idx], colors[idx]
                layout = replace(layout, anchors=layout.anchors[idx])
                self.last_instances = len(idx)
        n = self._upload(poses, positions, colors, layout, selected)
        lines_mode = lod and lines and self.lines_mode(camera, layout)
        first = 0 if points and not lines_mode else self.n_points
        count = (self.n_prims if lines else self.n_points) - first
        if n == 0 or count <= 0:
            return
        self.set_uniforms(self.program, camera, layout, viewport, lines_mode=lines_mode)
        self._bind()
        self.ctx.enable(mgl.BLEND)
        self.ctx.blend_func = mgl.SRC_ALPHA, mgl.ONE_MINUS_SRC_ALPHA
        if lines_mode:
            self.vao_lines.render(mgl.LINES, vertices=2 * count, instances=n)
        else:
            self.vao.render(
                mgl.TRIANGLES,
                vertices=count * VERTS_PER_PRIM,
                first=first * VERTS_PER_PRIM,
                instances=n,
            )
        self.last_mode = "lines" if lines_mode else "quads"
        self.draw_calls += 1

    @staticmethod
    def visible(
        positions: np.ndarray, camera: Camera, layout: Layout, viewport: tuple[int, int]
    ) -> np.ndarray | None:
        """(N,) bool of faces that may touch the viewport, or None when all may."""
        w, h = viewport
        lo = camera.screen_to_world(np.array([0.0, float(h)]), viewport)
        hi = camera.screen_to_world(np.array([float(w), 0.0]), viewport)
        margin = 1.5 * layout.half_extent * layout.face_scale  # head motion leaves the box
        p = np.asarray(positions)
        keep = np.all((p >= lo - margin) & (p <= hi + margin), axis=1)
        return None if keep.all() else keep

    def lines_mode(self, camera: Camera, layout: Layout) -> bool:
        """Whether faces are small enough on screen for lines mode."""
        return self.n_prims > self.n_points and layout.face_px(camera.zoom) < LINES_BELOW_PX

    def set_uniforms(
        self,
        program: Any,
        camera: Camera,
        layout: Layout,
        viewport: tuple[int, int],
        *,
        lines_mode: bool = False,
    ) -> None:
        """Camera, layout and line widths into ``program`` (the crowd shader or a copy)."""
        face_h = layout.face_px(camera.zoom)
        values = {
            "u_cam_center": tuple(float(v) for v in camera.center),
            "u_zoom": float(camera.zoom),
            "u_viewport": (float(viewport[0]), float(viewport[1])),
            "u_face_scale": float(layout.face_scale),
            "u_landmarks": self.n_landmarks,
            "u_line_px": line_px(face_h),
            "u_point_px": point_px(face_h),
            "u_lines_mode": bool(lines_mode),
        }
        for name, value in values.items():
            if name in program:
                program[name].value = value

    def upload(
        self,
        poses: np.ndarray,
        positions: np.ndarray,
        colors: np.ndarray,
        layout: Layout,
        selected: int | None = None,
    ) -> int:
        """Write the per-instance buffers and bind them; return N (``draw`` does this)."""
        n = self._upload(poses, positions, colors, layout, selected)
        self._bind()
        return n

    def _bind(self) -> None:
        self._poses.bind_to_storage_buffer(0)
        self._faces.bind_to_storage_buffer(1)
        self._tints.bind_to_storage_buffer(2)
        self._prims.bind_to_storage_buffer(3)

    def _check(self, poses, positions, colors, layout: Layout):
        q = np.asarray(poses, dtype=np.float32)
        n = q.shape[0] if q.ndim == 3 else -1
        if q.ndim != 3 or q.shape[1:] != (self.n_landmarks, 2):
            raise ValueError(f"expected poses of shape (N, {self.n_landmarks}, 2), got {q.shape}")
        p = np.asarray(positions, np.float32)
        c = np.asarray(colors, np.float32)
        if p.shape != (n, 2) or c.shape != (n, 3) or layout.anchors.shape != (n, 2):
            raise ValueError(
                f"expected positions ({n}, 2), colors ({n}, 3) and {n} anchors for {n} poses, "
                f"got {p.shape}, {c.shape} and {layout.anchors.shape}"
            )
        return q, p, c

    def _upload(self, poses, positions, colors, layout: Layout, selected: int | None) -> int:
        q, p, c = self._check(poses, positions, colors, layout)
        q = np.ascontiguousarray(q)
        n = len(q)
        if n == 0:
            self.last_upload_bytes = 0
            return 0
        faces = np.empty((n, 4), np.float32)
        faces[:, :2] = p
        faces[:, 2:] = layout.anchors
        flags = np.zeros(n, np.uint32)
        if selected is not None and 0 <= selected < n:
            flags[selected] = FLAG_SELECTED
        tints = pack_rgba8(c, flags)
        self.last_upload_bytes = 0
        for buf, arr in ((self._poses, q), (self._faces, faces), (self._tints, tints)):
            if buf.size < arr.nbytes:
                buf.orphan(arr.nbytes)
            buf.write(arr)
            self.last_upload_bytes += arr.nbytes
        return n

    def release(self) -> None:
        for obj in (
            self.vao,
            self.vao_lines,
            self._line_index,
            self._index,
            self._poses,
            self._faces,
            self._tints,
            self._prims,
            self.program,
        ):
            obj.release()
