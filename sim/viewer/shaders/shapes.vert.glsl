#version 430
// Flat-coloured triangles in screen pixels (origin top-left, y down).
in vec2 in_px;
in vec4 in_color;
uniform vec2 u_viewport;
out vec4 v_color;

void main() {
    v_color = in_color;
    gl_Position = vec4(in_px.x / u_viewport.x * 2.0 - 1.0, 1.0 - in_px.y / u_viewport.y * 2.0, 0.0, 1.0);
}
