// Face pixels (y down) -> world units (y up) -> GL window pixels (origin bottom-left).
// The numpy twin is sim/viewer/camera.py; tests compare them by transform feedback.
uniform vec2 u_cam_center;  // world point at the viewport centre
uniform float u_zoom;       // window pixels per world unit
uniform vec2 u_viewport;    // window size, pixels
uniform float u_face_scale; // world units per face pixel

vec2 face_to_world(vec2 face, vec2 anchor, vec2 position) {
    return position + (face - anchor) * vec2(1.0, -1.0) * u_face_scale;
}

vec2 world_to_window(vec2 world) {
    return (world - u_cam_center) * u_zoom + 0.5 * u_viewport;
}
