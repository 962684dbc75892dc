#version 430
in vec2 v_px;
flat in float v_len;
flat in float v_core;
flat in vec3 v_color;
out vec4 f_color;
uniform bool u_impostor_mode;  // GL points: the offset from the disc centre is gl_PointCoord's

void main() {
    // Distance to the segment (a point when v_len = 0): round ends, 1 px soft rim.
    vec2 px = u_impostor_mode ? (gl_PointCoord * 2.0 - 1.0) * (v_core + 0.5) : v_px;
    float outside = max(max(-px.x, px.x - v_len), 0.0);
    float alpha = clamp(v_core + 0.5 - length(vec2(outside, px.y)), 0.0, 1.0);
    if (alpha <= 0.0) discard;
    f_color = vec4(v_color, alpha);
}
