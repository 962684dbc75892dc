#version 430
// RGB frame -> planar yuv420p bytes (BT.709, limited range), one byte per output texel:
// rows [0, H) are Y of image rows top to bottom, then the U plane (W/2 x H/2 bytes,
// H/4 rows of W) and the V plane. H.264 wants exactly these bytes, so ffmpeg only
// encodes (no colour conversion) and half as many bytes are read back.
uniform sampler2D u_rgb;  // the frame, GL rows (bottom first)
uniform ivec2 u_size;     // W, H (both even)
out float f_byte;

vec3 texel(int x, int image_row) {
    return texelFetch(u_rgb, ivec2(x, u_size.y - 1 - image_row), 0).rgb;
}

void main() {
    int x = int(gl_FragCoord.x), r = int(gl_FragCoord.y);
    int w = u_size.x, h = u_size.y;
    if (r < h) {
        vec3 c = texel(x, r);
        f_byte = (16.0 + 219.0 * dot(c, vec3(0.2126, 0.7152, 0.0722))) / 255.0;
        return;
    }
    int plane = (r - h) / (h / 4);  // 0: U, 1: V
    int i = ((r - h) % (h / 4)) * w + x;
    int cx = 2 * (i % (w / 2)), cy = 2 * (i / (w / 2));
    vec3 c = 0.25 * (texel(cx, cy) + texel(cx + 1, cy) + texel(cx, cy + 1) + texel(cx + 1, cy + 1));
    vec3 k = plane == 0 ? vec3(-0.1146, -0.3854, 0.5) : vec3(0.5, -0.4542, -0.0458);
    f_byte = (128.0 + 224.0 * dot(c, k)) / 255.0;
}
