"""Shader maths checked by transform feedback against the numpy camera."""

from __future__ import annotations

import moderngl
import numpy as np
import pytest
from viewer_helpers import known_pose

from sim.viewer.camera import Camera, face_to_world
from sim.viewer.contours import lod_segments, primitive_table
from sim.viewer.layout import make_layout
from sim.viewer.renderer import VERTS_PER_PRIM, CrowdRenderer, line_px, point_px
from sim.viewer.shaderlib import source

pytestmark = pytest.mark.gl

_TRANSFORM_VS = """#version 430
layout(std430, binding = 0) readonly buffer Poses { vec2 pose[]; };
layout(std430, binding = 1) readonly buffer Faces { vec4 face[]; };
%s
uniform int u_landmarks;
out vec2 out_window;
void main() {
    vec4 f = face[gl_VertexID / u_landmarks];
    out_window = world_to_window(face_to_world(pose[gl_VertexID], f.zw, f.xy));
}
"""


def _crowd(n, seed):
    rng = np.random.default_rng(seed)
    poses = known_pose()[None] + rng.normal(0.0, 5.0, (n, 68, 2)).astype(np.float32)
    positions = rng.uniform(-20.0, 20.0, (n, 2)).astype(np.float32)
    layout = make_layout(positions, poses)
    cam = Camera(center=rng.uniform(-5.0, 5.0, 2), zoom=float(rng.uniform(5.0, 80.0)))
    return poses, positions, layout, cam


def _window_px(cam, poses, positions, layout, viewport):
    """numpy: face pixels -> GL window pixels (origin bottom-left)."""
    world = face_to_world(poses, positions, layout.anchors, layout.face_scale)
    s = cam.world_to_screen(world, viewport)
    return np.stack([s[..., 0], viewport[1] - s[..., 1]], axis=-1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_face_to_window_transform_matches_numpy(ctx, seed):
    n, viewport = 50, (1280, 720)
    poses, positions, layout, cam = _crowd(n, seed)
    renderer = CrowdRenderer(ctx)
    renderer.upload(poses, positions, np.ones((n, 3)), layout)
    prog = ctx.program(
        vertex_shader=_TRANSFORM_VS % source("transform.glsl"), varyings=["out_window"]
    )
    renderer.set_uniforms(prog, cam, layout, viewport)
    out = ctx.buffer(reserve=n * 68 * 8)
    vao = ctx.vertex_array(prog, [])
    vao.transform(out, moderngl.POINTS, vertices=n * 68)
    got = np.frombuffer(out.read(), np.float32).reshape(n, 68, 2)
    want = _window_px(cam, poses, positions, layout, viewport)
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-3 * max(1.0, np.abs(want).max() / 1e3))
    for obj in (vao, out, prog):
        obj.release()
    renderer.release()


def test_crowd_vertex_shader_quads_match_numpy(ctx):
    """The real crowd shader: point quads centred on landmarks, segment quads on midpoints,
    each as wide as the line width plus the 1 px rim."""
    n, viewport = 7, (640, 480)
    poses, positions, layout, cam = _crowd(n, 3)
    renderer = CrowdRenderer(ctx)
    renderer.upload(poses, positions, np.ones((n, 3)), layout, selected=None)
    prog = ctx.program(vertex_shader=source("crowd.vert.glsl"), varyings=["gl_Position"])
    renderer.set_uniforms(prog, cam, layout, viewport)
    prims = primitive_table(68)
    verts = len(prims) * VERTS_PER_PRIM
    out = ctx.buffer(reserve=n * verts * 16)
    vao = ctx.vertex_array(prog, [], index_buffer=renderer._index, index_element_size=4)
    vao.transform(out, moderngl.TRIANGLES, vertices=verts, instances=n)
    ndc = np.frombuffer(out.read(), np.float32).reshape(n, len(prims), VERTS_PER_PRIM, 4)
    px = (ndc[..., :2] + 1.0) / 2.0 * np.asarray(viewport, np.float32)
    want = _window_px(cam, poses, positions, layout, viewport)  # (n, 68, 2)
    centres = px.mean(axis=2)
    np.testing.assert_allclose(centres[:, :68], want, atol=0.01)
    mids = (want[:, prims[68:, 0]] + want[:, prims[68:, 1]]) / 2.0
    np.testing.assert_allclose(centres[:, 68:], mids, atol=0.01)
    face_h = 2.0 * layout.half_extent[1] * cam.zoom * layout.face_scale
    width = np.linalg.norm(px[:, :, 5] - px[:, :, 0], axis=-1)  # corners (0, +1) and (0, -1)
    np.testing.assert_allclose(width[:, :68], point_px(face_h) + 1.0, atol=1e-3)
    np.testing.assert_allclose(width[:, 68:], line_px(face_h) + 1.0, atol=1e-3)
    for obj in (vao, out, prog):
        obj.release()
    renderer.release()


def test_lines_mode_vertices_are_the_segment_ends(ctx):
    n, viewport = 5, (800, 600)
    poses, positions, layout, cam = _crowd(n, 4)
    renderer = CrowdRenderer(ctx)
    renderer.upload(poses, positions, np.ones((n, 3)), layout)
    prog = ctx.program(vertex_shader=source("crowd.vert.glsl"), varyings=["gl_Position"])
    renderer.set_uniforms(prog, cam, layout, viewport, lines_mode=True)
    segs = lod_segments(68)
    renderer._cover_lines(n)
    out = ctx.buffer(reserve=n * len(segs) * 2 * 16)
    vao = ctx.vertex_array(prog, [], index_buffer=renderer._line_index, index_element_size=4)
    vao.transform(out, moderngl.LINES, vertices=2 * len(segs) * n)  # not instanced
    ndc = np.frombuffer(out.read(), np.float32).reshape(n, len(segs), 2, 4)
    px = (ndc[..., :2] + 1.0) / 2.0 * np.asarray(viewport, np.float32)
    want = _window_px(cam, poses, positions, layout, viewport)
    np.testing.assert_allclose(px[:, :, 0], want[:, segs[:, 0]], atol=0.01)
    np.testing.assert_allclose(px[:, :, 1], want[:, segs[:, 1]], atol=0.01)
    for obj in (vao, out, prog):
        obj.release()
    renderer.release()
