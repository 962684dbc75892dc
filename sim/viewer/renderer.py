"""The crowd renderer: every face of the crowd in ONE instanced draw call.

Per-instance data lives in shader storage buffers: the faces (position and anchor), the
tints (RGBA8) and two weighted references per face into a frame store of (F, L) vec2
face pixels, from which the vertex shader composes the landmarks (``compose.glsl``,
numpy twin ``sim.framerefs.compose_refs``). ``draw_refs`` keeps the frame store on the
GPU (``write_frames`` uploads rows when they change: clip frames once, per-face rows at
an idle hop or a clip start), so a frame uploads 20 bytes per face plus the rows that
changed; ``draw`` takes ready poses (N, L, 2), uploads them as the store and draws
face i from row i. Positions and anchors are uploaded only when they change. The
vertex shader turns
``gl_VertexID`` into (primitive, corner) through a static primitive table (points, then
contour segments), so points and lines come out of the same call: each primitive is an
anti-aliased quad (4 indexed vertices). Faces under ``LINES_BELOW_PX`` on screen are
drawn in lines mode instead (GL_LINES, contour segments only, 2 vertices each), where
quads would be sub-pixel anyway: still one call, not instanced (an index buffer of
``face * L + landmark`` for every face: llvmpipe's per-instance cost was 85% of a
200-face lines draw), so each landmark is one index the vertex cache shares. Faces under
``IMPOSTOR_BELOW_PX`` are one tinted disc each (4 vertices): at that size nothing but
the mood colour reads, and rasterising 68 landmarks into a few pixels is what cost.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from sim.faceparams import LIFE_WORDS, FaceIdentities
from sim.framerefs import K, identity_refs
from sim.viewer.camera import Camera
from sim.viewer.contours import lod_segments, primitive_table
from sim.viewer.layout import Layout
from sim.viewer.palette import pack_rgba8
from sim.viewer.shaderlib import source

#: Indices per quad primitive (two triangles over 4 vertices).
VERTS_PER_PRIM = 6
FLAG_SELECTED = 1
#: Faces shorter than this on screen (pixels) are drawn in lines mode.
LINES_BELOW_PX = 32.0
#: Faces shorter than this on screen (pixels) are drawn as one disc each.
IMPOSTOR_BELOW_PX = 8.0
#: Bytes per face of the references (K int32 rows, K float32 weights).
REF_BYTES = 8 * K
#: Bytes per face of its packed life (``sim.faceparams.pack_life``).
LIFE_BYTES = 4 * LIFE_WORDS


def impostor_px(face_px: float) -> float:
    """Disc diameter in pixels for faces ``face_px`` pixels tall on screen."""
    return float(np.clip(0.8 * face_px, 1.5, IMPOSTOR_BELOW_PX))


def line_px(face_px: float) -> float:
    """Line width in pixels for faces ``face_px`` pixels tall on screen."""
    return float(np.clip(face_px / 110.0, 0.6, 2.2))


def point_px(face_px: float) -> float:
    """Point diameter in pixels for faces ``face_px`` pixels tall on screen."""
    return float(np.clip(face_px / 55.0, 1.0, 4.0))


class CrowdRenderer:
    """Draws N faces of L landmarks each.

    ``draw_calls`` counts the GL draw calls this renderer issued; ``last_upload_bytes``
    is what the last ``draw`` / ``draw_refs`` wrote to GL buffers (frame-store rows
    written since the draw before included), ``last_instances`` how many faces it drew
    (after culling) and ``last_mode`` "quads", "lines" or "impostors".
    """

    def __init__(self, ctx: Any, n_landmarks: int = 68) -> None:
        import moderngl

        self.ctx = ctx
        self.n_landmarks = int(n_landmarks)
        frag = source("crowd.frag.glsl")
        self.program = ctx.program(vertex_shader=source("crowd.vert.glsl"), fragment_shader=frag)
        # the same shader with the per-character face step (compose.glsl), for
        # ``draw_refs(life=...)``: a program of its own, not a switch (llvmpipe would
        # run a switched-off step for every vertex anyway)
        self.program_faces = ctx.program(
            vertex_shader=source("crowd.vert.glsl", ("COMPOSE_FACES",)), fragment_shader=frag
        )
        prims = primitive_table(self.n_landmarks)
        self.n_points = self.n_landmarks
        self.n_prims = len(prims)
        self._prims = ctx.buffer(prims.tobytes())
        quad = np.array([0, 1, 2, 0, 2, 3], np.uint32)
        corners = (4 * np.arange(self.n_prims, dtype=np.uint32)[:, None] + quad).ravel()
        self._index = ctx.buffer(corners.tobytes())
        self._poses = ctx.buffer(reserve=8, dynamic=True)  # frame store of ``draw``
        self._frames = ctx.buffer(reserve=8, dynamic=True)  # frame store of ``draw_refs``
        self.frame_rows = 0  # rows the ``draw_refs`` store holds
        self._faces = ctx.buffer(reserve=16, dynamic=True)
        self._tints = ctx.buffer(reserve=4, dynamic=True)
        self._refs = ctx.buffer(reserve=REF_BYTES, dynamic=True)
        self._identity = ctx.buffer(reserve=REF_BYTES)  # face i -> row i, for ``draw``
        self._identity_n = 0
        self._idents = ctx.buffer(reserve=16)  # ``set_identities``: constants per identity
        self._rules = ctx.buffer(reserve=24)  # and the per-landmark rule
        self._life = ctx.buffer(reserve=LIFE_BYTES, dynamic=True)
        self.identities = 0  # identities written
        self._ident_stride = 0
        self._segments = lod_segments(self.n_landmarks)  # (S, 2) lines-mode landmark pairs
        self._line_index = ctx.buffer(reserve=8, dynamic=True)  # ``line_indices`` for N faces
        self._line_faces = 0  # faces the line index covers
        # per program: (quads, lines) vertex arrays; impostors draw no landmarks
        self._vaos = {
            prog: (
                ctx.vertex_array(prog, [], index_buffer=self._index, index_element_size=4),
                ctx.vertex_array(prog, [], index_buffer=self._line_index, index_element_size=4),
            )
            for prog in (self.program, self.program_faces)
        }
        self.vao, self.vao_lines = self._vaos[self.program]
        self.vao_impostor = ctx.vertex_array(self.program, [])
        self._moderngl = moderngl
        self._written = 0  # frame-store bytes written since the last draw
        self._last_faces: np.ndarray | None = None  # what the faces buffer holds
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
        impostors: bool = True,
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
            Use lines mode for faces under ``LINES_BELOW_PX`` pixels tall, and (with
            ``impostors``) discs under ``IMPOSTOR_BELOW_PX``.
        cull : bool
            Upload and draw only the faces near the viewport.
        """
        poses, positions, colors = self._check(poses, positions, colors, layout)
        self.last_instances = len(poses)
        if cull:
            keep = self.visible(positions, camera, layout, viewport)
            if keep is not None:
                idx = np.nonzero(keep)[0]
                selected = _selected_in(idx, selected)
                poses, positions, colors = poses[idx], positions[idx], colors[idx]
                layout = replace(layout, anchors=layout.anchors[idx])
                self.last_instances = len(idx)
        n = self._upload(poses, positions, colors, layout, selected)
        self._render(n, camera, layout, viewport, points, lines, lod, impostors)

    def draw_refs(
        self,
        refs: np.ndarray,
        weights: np.ndarray,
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
        impostors: bool = True,
        life: np.ndarray | None = None,
    ) -> None:
        """Draw the crowd composed from the frame store (``write_frames``), one draw call.

        Parameters
        ----------
        refs : array_like, shape (N, K), int
            Frame-store rows per face (``sim.framerefs``), each below ``frame_rows``.
        weights : array_like, shape (N, K), float
            Their weights: face i = ``sum_k w[k] * frames[r[k]]``.
        positions, colors, camera, layout, viewport, selected, points, lines, lod, cull,
        impostors
            As in ``draw``.
        life : array_like, shape (N, LIFE_WORDS), uint32, optional
            Per face (``sim.faceparams.pack_life``): compose each character's face from
            its identity (``set_identities``) and life; without it the references'
            poses are drawn as they are.
        """
        r = np.asarray(refs)
        w = np.asarray(weights, np.float32)
        p = np.asarray(positions, np.float32)
        c = np.asarray(colors, np.float32)
        n = len(p)
        if r.shape != (n, K) or w.shape != (n, K):
            raise ValueError(
                f"expected refs and weights of shape ({n}, {K}), got {r.shape}, {w.shape}"
            )
        if c.shape != (n, 3) or layout.anchors.shape != (n, 2) or p.shape != (n, 2):
            raise ValueError(
                f"expected positions ({n}, 2), colors ({n}, 3) and {n} anchors, "
                f"got {p.shape}, {c.shape} and {layout.anchors.shape}"
            )
        if n and (r.min() < 0 or r.max() >= self.frame_rows):
            raise ValueError(
                f"expected refs in [0, {self.frame_rows}) (rows written), "
                f"got [{r.min()}, {r.max()}]"
            )
        if life is not None:
            life = self._check_life(life, n)
        self.last_instances = n
        if cull:
            keep = self.visible(p, camera, layout, viewport)
            if keep is not None:
                idx = np.nonzero(keep)[0]
                selected = _selected_in(idx, selected)
                r, w, p, c = r[idx], w[idx], p[idx], c[idx]
                life = None if life is None else life[idx]
                layout = replace(layout, anchors=layout.anchors[idx])
                self.last_instances = len(idx)
        packed = np.empty((len(p), 2 * K), np.int32)
        packed[:, :K] = r
        packed[:, K:] = w.view(np.int32)
        uploaded = self._write_faces(p, c, layout, selected)
        uploaded += self._write(self._refs, packed)
        if life is not None:
            uploaded += self._write(self._life, life)
        self.last_upload_bytes = uploaded + self._written
        self._written = 0
        self._render(
            len(p),
            camera,
            layout,
            viewport,
            points,
            lines,
            lod,
            impostors,
            frames=self._frames,
            compose=life is not None,
        )

    def set_identities(self, ids: FaceIdentities) -> None:
        """Write the identity constants ``draw_refs(life=...)`` composes faces from
        (once per world: 2L + 4R + 4 floats an identity, plus a rule per landmark)."""
        if ids.mean.shape != (self.n_landmarks, 2):
            raise ValueError(
                f"expected identities of {self.n_landmarks} landmarks, got {ids.mean.shape}"
            )
        consts = ids.constants()
        rules = np.empty((self.n_landmarks, 6), np.int32)
        rules[:, :2] = ids.mean.view(np.int32)
        rules[:, 2:] = ids.rules()[:, :4]
        self._written += self._write(self._idents, consts) + self._write(self._rules, rules)
        self.identities, self._ident_stride = len(consts), consts.shape[1]

    def _check_life(self, life, n: int) -> np.ndarray:
        life = np.ascontiguousarray(life, np.uint32)
        if life.shape != (n, LIFE_WORDS):
            raise ValueError(f"expected life of shape ({n}, {LIFE_WORDS}), got {life.shape}")
        ident = life[:, 0].view(np.int32)
        if n and (ident.min() < 0 or ident.max() >= self.identities):
            raise ValueError(
                f"expected identities in [0, {self.identities}) (set_identities), "
                f"got [{ident.min()}, {ident.max()}]"
            )
        return life

    def write_frames(self, start: int, frames: np.ndarray) -> None:
        """Write ``frames`` (M, L, 2) into rows ``start .. start + M`` of the store.

        The store grows as needed (rows already written are kept).
        """
        f = np.ascontiguousarray(frames, np.float32)
        if f.ndim != 3 or f.shape[1:] != (self.n_landmarks, 2):
            raise ValueError(f"expected frames of shape (M, {self.n_landmarks}, 2), got {f.shape}")
        if start < 0:
            raise ValueError(f"expected a start row >= 0, got {start}")
        end = start + len(f)
        row = self.n_landmarks * 8
        if end * row > self._frames.size:
            bigger = self.ctx.buffer(reserve=max(2 * self._frames.size, end * row), dynamic=True)
            if self.frame_rows:
                self.ctx.copy_buffer(bigger, self._frames, self.frame_rows * row)
            self._frames.release()
            self._frames = bigger
        if len(f):
            self._frames.write(f, offset=start * row)
            self._written += f.nbytes
        self.frame_rows = max(self.frame_rows, end)

    def write_frame_rows(self, rows: np.ndarray, frames: np.ndarray) -> None:
        """Write ``frames`` (M, L, 2) into the store's rows ``rows`` (M,), in runs."""
        rows = np.asarray(rows, np.int64)
        f = np.asarray(frames, np.float32)
        if len(rows) != len(f):
            raise ValueError(f"expected one frame per row, got {len(rows)} rows, {len(f)} frames")
        if not len(rows):
            return
        order = np.argsort(rows, kind="stable")
        rows, f = rows[order], f[order]
        breaks = np.flatnonzero(np.diff(rows) != 1) + 1
        for lo, hi in zip(np.r_[0, breaks], np.r_[breaks, len(rows)], strict=True):
            self.write_frames(int(rows[lo]), f[lo:hi])

    def _render(
        self,
        n,
        camera,
        layout,
        viewport,
        points,
        lines,
        lod,
        impostors,
        frames=None,
        compose=False,
    ) -> None:
        mgl = self._moderngl
        mode = self.mode(camera, layout) if lod else "quads"
        if mode == "impostors" and not impostors:
            mode = "lines" if self.lines_mode(camera, layout) else "quads"
        if mode == "lines" and not lines:
            mode = "quads"
        first = 0 if points and mode == "quads" else self.n_points
        count = (self.n_prims if lines else self.n_points) - first
        if n == 0 or (count <= 0 and mode != "impostors"):
            return
        program = self.program_faces if compose and mode != "impostors" else self.program
        vao, vao_lines = self._vaos[program]
        self.set_uniforms(self.program, camera, layout, viewport, mode=mode)
        if program is not self.program:
            self.set_uniforms(program, camera, layout, viewport, mode=mode)
            self.set_compose(program)
        self._bind(frames)
        self.ctx.enable(mgl.BLEND)
        self.ctx.blend_func = mgl.SRC_ALPHA, mgl.ONE_MINUS_SRC_ALPHA
        if mode == "impostors":
            self.ctx.enable(mgl.PROGRAM_POINT_SIZE)
            self.vao_impostor.render(mgl.POINTS, vertices=n)
        elif mode == "lines":
            self._cover_lines(n)
            vao_lines.render(mgl.LINES, vertices=2 * len(self._segments) * n)
        else:
            vao.render(
                mgl.TRIANGLES,
                vertices=count * VERTS_PER_PRIM,
                first=first * VERTS_PER_PRIM,
                instances=n,
            )
        self.last_mode = mode
        self.draw_calls += 1

    def _cover_lines(self, n: int) -> None:
        """Make the lines-mode index buffer hold ``line_indices`` for at least n faces."""
        if n <= self._line_faces:
            return
        faces = max(n, 2 * self._line_faces)  # grows by doubling: culling changes n
        idx = line_indices(self._segments, self.n_landmarks, faces)
        self._line_index.orphan(idx.nbytes)
        self._line_index.write(idx)
        self._line_faces = faces
        self.last_upload_bytes += idx.nbytes  # once per crowd size, like the identity refs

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
        """Whether faces are small enough on screen for lines mode (or impostors)."""
        return self.n_prims > self.n_points and layout.face_px(camera.zoom) < LINES_BELOW_PX

    def mode(self, camera: Camera, layout: Layout) -> str:
        """Level of detail for the faces' size on screen: "quads", "lines" or "impostors"."""
        px = layout.face_px(camera.zoom)
        if px < IMPOSTOR_BELOW_PX:
            return "impostors"
        return "lines" if self.lines_mode(camera, layout) else "quads"

    def set_uniforms(
        self,
        program: Any,
        camera: Camera,
        layout: Layout,
        viewport: tuple[int, int],
        *,
        lines_mode: bool = False,
        mode: str | None = None,
    ) -> None:
        """Camera, layout and line widths into ``program`` (the crowd shader or a copy).

        ``mode`` ("quads", "lines", "impostors") wins over ``lines_mode``.
        """
        face_h = layout.face_px(camera.zoom)
        mode = mode or ("lines" if lines_mode else "quads")
        values = {
            "u_cam_center": tuple(float(v) for v in camera.center),
            "u_zoom": float(camera.zoom),
            "u_viewport": (float(viewport[0]), float(viewport[1])),
            "u_face_scale": float(layout.face_scale),
            "u_landmarks": self.n_landmarks,
            "u_line_px": line_px(face_h),
            "u_point_px": point_px(face_h),
            "u_lines_mode": mode == "lines",
            "u_impostor_mode": mode == "impostors",
            "u_impostor_px": impostor_px(face_h),
        }
        for name, value in values.items():
            if name in program:
                program[name].value = value

    def set_compose(self, program: Any) -> None:
        """The identity layout into ``program`` (one compiled with ``COMPOSE_FACES``)."""
        if "u_ident_stride" in program:
            program["u_ident_stride"].value = self._ident_stride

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

    def _bind(self, frames=None) -> None:
        """Bind the buffers: ``frames`` given, the ``draw_refs`` store and references;
        else the ``draw`` poses, face i drawn from row i."""
        if frames is None:
            frames, refs = self._poses, self._identity
        else:
            refs = self._refs
        frames.bind_to_storage_buffer(0)
        self._faces.bind_to_storage_buffer(1)
        self._tints.bind_to_storage_buffer(2)
        self._prims.bind_to_storage_buffer(3)
        refs.bind_to_storage_buffer(4)
        self._idents.bind_to_storage_buffer(5)
        self._rules.bind_to_storage_buffer(6)
        self._life.bind_to_storage_buffer(7)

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
        uploaded = self._write_faces(p, c, layout, selected) + self._write(self._poses, q)
        if self._identity_n < n:  # face i -> row i, written once per crowd size
            refs, weights = identity_refs(n)
            packed = np.concatenate([refs, weights.view(np.int32)], axis=1)
            uploaded += self._write(self._identity, packed)
            self._identity_n = n
        self.last_upload_bytes = uploaded
        return n

    def _write_faces(self, p, c, layout: Layout, selected: int | None) -> int:
        n = len(p)
        faces = np.empty((n, 4), np.float32)
        faces[:, :2] = p
        faces[:, 2:] = layout.anchors
        flags = np.zeros(n, np.uint32)
        if selected is not None and 0 <= selected < n:
            flags[selected] = FLAG_SELECTED
        # positions and anchors rarely change (characters stand; culling moves with
        # the camera): upload them only when they did
        uploaded = 0
        if self._last_faces is None or not np.array_equal(faces, self._last_faces):
            uploaded += self._write(self._faces, faces)
            self._last_faces = faces
        return uploaded + self._write(self._tints, pack_rgba8(c, flags))

    @staticmethod
    def _write(buf, arr: np.ndarray) -> int:
        arr = np.ascontiguousarray(arr)
        if buf.size < arr.nbytes:
            buf.orphan(arr.nbytes)
        if arr.nbytes:
            buf.write(arr)
        return arr.nbytes

    def release(self) -> None:
        for obj in (
            *(vao for pair in self._vaos.values() for vao in pair),
            self.vao_impostor,
            self._line_index,
            self._index,
            self._poses,
            self._frames,
            self._refs,
            self._identity,
            self._idents,
            self._rules,
            self._life,
            self._faces,
            self._tints,
            self._prims,
            self.program,
            self.program_faces,
        ):
            obj.release()


def line_indices(segments: np.ndarray, n_landmarks: int, n_faces: int) -> np.ndarray:
    """Lines-mode index buffer: ``face * L + landmark`` for each segment end of each face.

    Parameters
    ----------
    segments : array_like, shape (S, 2), int
        Landmark pairs (``contours.contour_segments``).
    n_landmarks, n_faces : int

    Returns
    -------
    ndarray, shape (n_faces * S * 2,), uint32
    """
    ends = np.asarray(segments, np.uint32).ravel()
    base = np.arange(n_faces, dtype=np.uint32)[:, None] * np.uint32(n_landmarks)
    return (base + ends[None]).ravel()


def _selected_in(idx: np.ndarray, selected: int | None) -> int | None:
    """Index of face ``selected`` among the kept faces ``idx`` (sorted), or None."""
    if selected is None:
        return None
    hit = np.searchsorted(idx, selected)
    return int(hit) if hit < len(idx) and idx[hit] == selected else None
