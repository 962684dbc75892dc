#version 430
// The whole crowd in one instanced draw: instance = face. Primitive k of a face is
// prim[k] = (a, b): a point when a == b, else a contour segment. Quads mode: each is a
// screen-space quad with round ends (4 indexed vertices, 6 indices), so points and
// lines come out of one draw. Lines mode (small faces): GL_LINES, contour segments
// only, not instanced (llvmpipe pays about 20 us per instance of an instanced draw):
// the index buffer gives gl_VertexID = face * L + landmark, so each landmark of a face
// is one index the vertex cache can share between its two segments.
// Impostor mode (tiny faces): one tinted disc per face, drawn as one GL point per face
// (face = gl_VertexID, no instancing): llvmpipe shades vertices on one thread, so
// the fewer the better.
// Landmarks come composed from the frame store (compose.glsl).
layout(std430, binding = 1) readonly buffer Faces { vec4 face[]; };  // xy position, zw anchor
layout(std430, binding = 2) readonly buffer Tints { uint tint[]; };  // RGBA8; A bit 0 = selected
layout(std430, binding = 3) readonly buffer Prims { ivec2 prim[]; };

#include "transform.glsl"
#include "compose.glsl"

uniform bool u_lines_mode;
uniform bool u_impostor_mode;
uniform float u_impostor_px;  // disc diameter, window pixels
uniform float u_line_px;   // line width, window pixels
uniform float u_point_px;  // point diameter, window pixels

out vec2 v_px;          // (along, across) the primitive, pixels from its first end
flat out float v_len;   // segment length, pixels (0 for a point)
flat out float v_core;  // half the drawn width, pixels
flat out vec3 v_color;

// Quad corners (t along a -> b, side), indexed 0 1 2 / 0 2 3 by the index buffer.
const vec2 CORNERS[4] = vec2[4](
    vec2(0.0, -1.0), vec2(1.0, -1.0), vec2(1.0, 1.0), vec2(0.0, 1.0));

void main() {
    int id = u_impostor_mode ? gl_VertexID
           : u_lines_mode ? gl_VertexID / u_landmarks
           : gl_InstanceID;
    vec4 f = face[id];
    uint t = tint[id];
    bool selected = ((t >> 24) & 1u) != 0u;
    vec3 rgb = unpackUnorm4x8(t).rgb;
    v_color = selected ? mix(rgb, vec3(1.0), 0.45) : rgb;
    if (u_impostor_mode) {
        float r = 0.5 * u_impostor_px + 0.5;  // plus half a pixel of soft rim
        v_px = vec2(0.0);  // the fragment shader takes the offset from gl_PointCoord
        v_len = 0.0;
        v_core = 0.5 * u_impostor_px;
        gl_PointSize = 2.0 * r;
        gl_Position = vec4(world_to_window(f.xy) / u_viewport * 2.0 - 1.0, 0.0, 1.0);
        return;
    }
    if (u_lines_mode) {
        int k = gl_VertexID - id * u_landmarks;
        vec2 w = world_to_window(face_to_world(landmark(id, k), f.zw, f.xy));
        v_px = vec2(0.0);
        v_len = 0.0;
        v_core = 1e6;  // no soft rim: alpha 1
        gl_Position = vec4(w / u_viewport * 2.0 - 1.0, 0.0, 1.0);
        return;
    }
    ivec2 p = prim[gl_VertexID / 4];
    vec2 c = CORNERS[gl_VertexID % 4];
    vec2 a = world_to_window(face_to_world(landmark(gl_InstanceID, p.x), f.zw, f.xy));
    vec2 b = world_to_window(face_to_world(landmark(gl_InstanceID, p.y), f.zw, f.xy));

    float width = (p.x == p.y ? u_point_px : u_line_px) * (selected ? 1.75 : 1.0);
    float core = 0.5 * width;
    float half_w = core + 0.5;  // plus half a pixel of soft rim

    vec2 d = b - a;
    float len = length(d);
    vec2 dir = len > 1e-4 ? d / len : vec2(1.0, 0.0);
    vec2 n = vec2(-dir.y, dir.x);
    float along = c.x * (len + 2.0 * half_w) - half_w;
    vec2 pos = a + dir * along + n * (c.y * half_w);

    v_px = vec2(along, c.y * half_w);
    v_len = len;
    v_core = core;
    gl_Position = vec4(pos / u_viewport * 2.0 - 1.0, 0.0, 1.0);
}
