#version 430
uniform sampler2D u_atlas;
in vec2 v_uv;
flat in vec4 v_color;
out vec4 f_color;

void main() {
    float a = texelFetch(u_atlas, ivec2(v_uv), 0).r * v_color.a;
    if (a <= 0.0) discard;
    f_color = vec4(v_color.rgb, a);
}
