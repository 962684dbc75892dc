// A face's landmark k is the weighted sum of two frame-store rows:
// pose = w.x * frames[ref.x] + w.y * frames[ref.y]. The numpy twin is sim/framerefs.py;
// tests compare them by transform feedback.
layout(std430, binding = 0) readonly buffer Frames { vec2 frames[]; };  // rows * L, face px
struct FaceRef { ivec2 ref; vec2 w; };
layout(std430, binding = 4) readonly buffer Refs { FaceRef face_ref[]; };

uniform int u_landmarks;

vec2 landmark(int face, int k) {
    FaceRef r = face_ref[face];
    return r.w.x * frames[r.ref.x * u_landmarks + k] + r.w.y * frames[r.ref.y * u_landmarks + k];
}
