"""Offscreen render benchmarks: the crowd at 1280x720 through EGL (llvmpipe here).

``render_ms_1k`` / ``render_ms_10k``: one frame of 1,000 / 10,000 faces: tints from
moods, the per-frame upload (poses, faces, tints), the one instanced draw and
``ctx.finish()`` (a sync without readback). Poses alternate between two arrays so no
frame reuses the previous upload. ``render_upload_bytes_10k``: bytes written to GL
buffers per frame at 10,000 faces. Records carry the GL renderer string, the draw
mode (faces of ~18 px at 1k and ~6 px at 10k are drawn in lines mode) and face height.
``render_ms_1k_quads``: the 1k frame with lines mode off (every point and segment an
anti-aliased quad, what faces of 32 px and more get).
"""

from __future__ import annotations

import numpy as np

from sim.bench.core import Bench, Record, median_time

SIZE = (1280, 720)


def _crowd(n: int, seed: int = 0):
    from sim.data.labels import EMOTIONS
    from sim.viewer.contours import template_face

    rng = np.random.default_rng(seed)
    face = template_face()
    poses = [(face[None] + rng.normal(0.0, 2.0, (n, 68, 2))).astype(np.float32) for _ in range(2)]
    cols = int(np.ceil(np.sqrt(n * SIZE[0] / SIZE[1])))
    grid = np.arange(n)
    positions = np.stack([grid % cols, grid // cols], axis=1).astype(np.float32)
    moods = rng.random((n, len(EMOTIONS))).astype(np.float32)
    return poses, positions, moods, EMOTIONS


def _frame_fn(ctx, canvas, poses, positions, moods, emotions, layout, cam, lod=True):
    """One full frame (tints, upload, draw, finish); alternates the two pose arrays."""
    from sim.viewer.palette import mood_colors

    frame = [0]

    def render() -> None:
        canvas.begin()
        colors = mood_colors(moods, emotions)
        canvas.crowd.draw(poses[frame[0] % 2], positions, colors, cam, layout, SIZE, lod=lod)
        ctx.finish()
        frame[0] += 1

    return render


def _render_records(quick: bool) -> list[Record]:
    from sim.viewer.camera import Camera
    from sim.viewer.context import create_offscreen, release_offscreen
    from sim.viewer.layout import make_layout
    from sim.viewer.offscreen import Canvas

    ctx = create_offscreen()
    gl = {"renderer": ctx.info["GL_RENDERER"], "version": ctx.info["GL_VERSION"]}
    records = []
    try:
        canvas = Canvas(ctx, SIZE)
        for n, name, lod in (
            (1000, "render_ms_1k", True),
            (10000, "render_ms_10k", True),
            (1000, "render_ms_1k_quads", False),
        ):
            poses, positions, moods, emotions = _crowd(n)
            layout = make_layout(positions, poses[0])
            cam = Camera()
            cam.fit(*layout.bounds(positions), SIZE)
            render = _frame_fn(ctx, canvas, poses, positions, moods, emotions, layout, cam, lod)
            calls = canvas.crowd.draw_calls
            repeat = 5 if quick else (15 if n > 1000 or not lod else 30)
            t, times = median_time(render, repeat=repeat, warmup=2)
            draws = (canvas.crowd.draw_calls - calls) / (repeat + 2)
            detail = {
                "faces": n,
                "size": list(SIZE),
                "draw_calls_per_frame": draws,
                "mode": canvas.crowd.last_mode,
                "face_px": round(layout.face_px(cam.zoom), 1),
                "upload_bytes": canvas.crowd.last_upload_bytes,
                "runs_ms": [round(x * 1e3, 2) for x in times],
                **gl,
            }
            records.append(Record(name, t * 1e3, "ms", None, "lower", detail))
            if n == 10000:
                records.append(
                    Record(
                        "render_upload_bytes_10k",
                        float(canvas.crowd.last_upload_bytes),
                        "bytes",
                        None,
                        "lower",
                        {"per_face": canvas.crowd.last_upload_bytes / n, **gl},
                    )
                )
        canvas.release()
    finally:
        release_offscreen(ctx)
    return records


BENCHMARKS: list[Bench] = [
    Bench(
        ("render_ms_1k", "render_ms_10k", "render_upload_bytes_10k", "render_ms_1k_quads"),
        _render_records,
    )
]
