#version 430
// Overlay quads (glyphs and solid boxes), one instance each, in screen pixels
// (origin top-left, y down).
in vec4 i_rect;   // x, y, w, h
in vec4 i_uv;     // atlas texel box: u0, v0, u1, v1
in vec4 i_color;
uniform vec2 u_viewport;
out vec2 v_uv;
flat out vec4 v_color;

void main() {
    vec2 c = vec2(gl_VertexID & 1, gl_VertexID >> 1);  // triangle strip corners
    vec2 px = i_rect.xy + c * i_rect.zw;
    v_uv = mix(i_uv.xy, i_uv.zw, c);
    v_color = i_color;
    gl_Position = vec4(px.x / u_viewport.x * 2.0 - 1.0, 1.0 - px.y / u_viewport.y * 2.0, 0.0, 1.0);
}
