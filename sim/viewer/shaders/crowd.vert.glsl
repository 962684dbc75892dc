#version 430
// The whole crowd in one instanced draw: instance = face, 6 vertices per primitive.
// Primitive k of a face is prim[k] = (a, b): a point when a == b, else a contour
// segment; both are screen-space quads with round ends, so one draw covers both.
layout(std430, binding = 0) readonly buffer Poses { vec2 pose[]; };  // N * L, face px
layout(std430, binding = 1) readonly buffer Faces { vec4 face[]; };  // xy position, zw anchor
layout(std430, binding = 2) readonly buffer Tints { uint tint[]; };  // RGBA8; A bit 0 = selected
layout(std430, binding = 3) readonly buffer Prims { ivec2 prim[]; };

#include "transform.glsl"

uniform int u_landmarks;
uniform float u_line_px;   // line width, window pixels
uniform float u_point_px;  // point diameter, window pixels

out vec2 v_px;          // (along, across) the primitive, pixels from its first end
flat out float v_len;   // segment length, pixels (0 for a point)
flat out float v_core;  // half the drawn width, pixels
flat out vec3 v_color;

// (t along a -> b, side): two triangles.
const vec2 CORNERS[6] = vec2[6](
    vec2(0.0, -1.0), vec2(1.0, -1.0), vec2(1.0, 1.0),
    vec2(0.0, -1.0), vec2(1.0, 1.0), vec2(0.0, 1.0));

void main() {
    ivec2 p = prim[gl_VertexID / 6];
    vec2 c = CORNERS[gl_VertexID % 6];
    vec4 f = face[gl_InstanceID];
    int base = gl_InstanceID * u_landmarks;
    vec2 a = world_to_window(face_to_world(pose[base + p.x], f.zw, f.xy));
    vec2 b = world_to_window(face_to_world(pose[base + p.y], f.zw, f.xy));

    uint t = tint[gl_InstanceID];
    bool selected = ((t >> 24) & 1u) != 0u;
    float width = (p.x == p.y ? u_point_px : u_line_px) * (selected ? 1.75 : 1.0);
    float core = 0.5 * width;
    float half_w = core + 0.5;  // plus half a pixel of anti-aliased rim

    vec2 d = b - a;
    float len = length(d);
    vec2 dir = len > 1e-4 ? d / len : vec2(1.0, 0.0);
    vec2 n = vec2(-dir.y, dir.x);
    float along = c.x * (len + 2.0 * half_w) - half_w;
    vec2 pos = a + dir * along + n * (c.y * half_w);

    v_px = vec2(along, c.y * half_w);
    v_len = len;
    v_core = core;
    vec3 rgb = unpackUnorm4x8(t).rgb;
    v_color = selected ? mix(rgb, vec3(1.0), 0.45) : rgb;
    gl_Position = vec4(pos / u_viewport * 2.0 - 1.0, 0.0, 1.0);
}
