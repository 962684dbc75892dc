"""Mind-map panel benchmarks: drawing the panel and applying a live edit.

``mindmap_panel_ms``: one frame of the viewer's mind-map panel for the villager map
(560x656 px in a 1280x720 frame, mood and personality bars) through EGL, with
``ctx.finish()``: what the panel adds to each viewer frame while it is open.
``mindmap_edit_ms_10k``: one weight edit of the villager map (``MindMapEditor``: the
YAML loader's checks) applied live to a 10,000-character world
(``World.update_mindmap``: action table, chains, decay columns), no rebuild.
"""

from __future__ import annotations

import numpy as np

from sim.bench.core import Bench, Record, median_time


def _villager():
    from sim.behaviour.mindmap_yaml import load_mindmap_file
    from sim.scene.shipped import shipped_scene

    return load_mindmap_file(shipped_scene("plaza.yaml").parent / "mindmaps" / "villager.yaml")


def _panel_records(quick: bool) -> list[Record]:
    from sim.viewer.context import create_offscreen, release_offscreen
    from sim.viewer.mindmap_draw import MindMapPainter, PanelView
    from sim.viewer.mindmap_layout import layout_mindmap
    from sim.viewer.offscreen import Canvas

    mm = _villager()
    ctx = create_offscreen()
    try:
        canvas = Canvas(ctx, (1280, 720))
        painter = MindMapPainter(ctx)
        e = len(mm.emotions)
        view = PanelView(mood=np.full(e, 0.3), personality=np.full(e, 0.2), reaction="gift")

        def frame() -> None:
            canvas.begin()
            painter.draw(layout_mindmap(mm), mm, (720, 30, 560, 656), (1280, 720), view)
            ctx.finish()

        t, times = median_time(frame, repeat=5 if quick else 30, warmup=2)
        gl = ctx.info["GL_RENDERER"]
        painter.release()
        canvas.release()
    finally:
        release_offscreen(ctx)
    detail = {"map": "villager", "runs_ms": [round(x * 1e3, 2) for x in times], "renderer": gl}
    return [Record("mindmap_panel_ms", t * 1e3, "ms", None, "lower", detail)]


def _edit_records(quick: bool) -> list[Record]:
    from sim.assembly import build_world
    from sim.behaviour.mindmap_edit import MindMapEditor
    from sim.bench.bench_crowd import _graphs, _scene

    n = 10000
    scene = _scene(n)
    world = build_world(scene, graphs=_graphs(scene))
    try:
        editor = MindMapEditor(world.scene.mindmaps["villager"])
        step = [0]

        def edit() -> None:
            step[0] += 1
            mm = editor.set_action_weight("grin", 0.40 + 0.01 * (step[0] % 2))
            world.update_mindmap("villager", mm)

        t, times = median_time(edit, repeat=5 if quick else 15, warmup=1)
    finally:
        world.close()
    detail = {"characters": n, "runs_ms": [round(x * 1e3, 2) for x in times]}
    return [Record("mindmap_edit_ms_10k", t * 1e3, "ms", None, "lower", detail)]


BENCHMARKS: list[Bench] = [
    Bench(("mindmap_panel_ms",), _panel_records),
    Bench(("mindmap_edit_ms_10k",), _edit_records),
]
