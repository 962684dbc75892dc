"""A live world drawn from frame-store references: the same faces as World.poses."""

from __future__ import annotations

import numpy as np
import pytest
from viewer_helpers import fake_world

from sim.assembly import build_world
from sim.framerefs import compose_refs
from sim.motion.idle import PRECISION_PX
from sim.scene import load_scene
from sim.scene.shipped import shipped_scene
from sim.viewer.worldframes import WorldFrames

PLAZA = shipped_scene("plaza.yaml")
# Every world with motion graphs now composes per-character faces (issue 11's compose
# step), which the frame references do not carry yet: the viewer draws World.poses for
# them. Composing identity and life in the shader is open work (issue 15).
OPEN = "per-character faces are not composed from references yet (issue 15, open)"


class Mirror:
    """A numpy frame store that records what is written, like the renderer's."""

    def __init__(self, n_landmarks: int = 68) -> None:
        self.frames = np.zeros((0, n_landmarks, 2), np.float32)
        self.written = 0

    def write_frames(self, start: int, frames: np.ndarray) -> None:
        end = start + len(frames)
        if end > len(self.frames):
            grown = np.zeros((end, *self.frames.shape[1:]), np.float32)
            grown[: len(self.frames)] = self.frames
            self.frames = grown
        self.frames[start:end] = frames
        self.written += frames.nbytes

    def write_frame_rows(self, rows: np.ndarray, frames: np.ndarray) -> None:
        for r, f in zip(np.asarray(rows).tolist(), frames, strict=True):
            self.write_frames(r, f[None])


@pytest.fixture(scope="module")
def plaza(graph_cache):
    import os

    old = os.environ.get("CROWDFACE_CACHE")
    os.environ["CROWDFACE_CACHE"] = graph_cache
    try:
        world = build_world(load_scene(PLAZA))
    finally:
        if old is None:
            os.environ.pop("CROWDFACE_CACHE")
        else:
            os.environ["CROWDFACE_CACHE"] = old
    yield world
    world.close()


def test_references_compose_the_world_s_poses(plaza):
    """Over 10 s of the plaza (clips start, blend, end, faces idle), the composed faces
    are World.poses up to the idle motion's own write precision; the rows written per
    tick stay far below uploading the poses."""
    frames, mirror = WorldFrames.of(plaza), Mirror()
    if frames is None:
        pytest.skip(OPEN)
    worst, played = 0.0, 0
    mirror.written = 0
    start = None
    for tick in range(300):
        plaza.step()
        frames.sync(mirror)
        if tick == 0:
            start = mirror.written
            mirror.written = 0
        got = compose_refs(mirror.frames, *frames.refs())
        worst = max(worst, float(np.abs(got - plaza.poses).max()))
        played += int((plaza.tables.face.state == 1).sum())
    assert played > 100  # clips did play
    assert worst <= 2 * PRECISION_PX + 1e-3
    per_face_tick = mirror.written / 299 / len(plaza.names)
    assert start > 0 and per_face_tick < 0.1 * plaza.poses[0].nbytes


def test_worlds_without_idle_motion_draw_poses(tmp_path):
    scene = load_scene(PLAZA)
    world = fake_world(scene, 1)
    try:
        assert WorldFrames.of(world) is None
    finally:
        world.close()


class _Both:
    def __init__(self, *sinks) -> None:
        self.sinks = sinks

    def write_frames(self, start, frames) -> None:
        for s in self.sinks:
            s.write_frames(start, frames)

    def write_frame_rows(self, rows, frames) -> None:
        for s in self.sinks:
            s.write_frame_rows(rows, frames)


@pytest.mark.gl
def test_the_renderer_draws_the_world_from_references(ctx, plaza):
    """Through the real renderer: draw_refs of the live world gives the picture of
    draw(World.poses); a frame uploads 20 bytes a face plus the rows that changed."""
    from viewer_helpers import ink_mask

    from sim.viewer.camera import Camera
    from sim.viewer.layout import make_layout
    from sim.viewer.offscreen import Canvas
    from sim.viewer.palette import mood_colors

    size = (640, 360)
    canvas = Canvas(ctx, size)
    frames = WorldFrames.of(plaza)
    if frames is None:
        pytest.skip(OPEN)
    layout = make_layout(plaza.positions, plaza.poses)
    cam = Camera()
    cam.fit(*layout.bounds(plaza.positions), size)
    uploads = []
    for _ in range(30):
        plaza.step()
        colors = mood_colors(plaza.moods, plaza.emotions)
        mirror = Mirror()
        frames.sync(_Both(canvas.crowd, mirror))
        canvas.begin()
        canvas.crowd.draw_refs(*frames.refs(), plaza.positions, colors, cam, layout, size)
        uploads.append(canvas.crowd.last_upload_bytes - mirror.written)
    got = canvas.read().copy()
    canvas.begin()
    canvas.crowd.draw(plaza.poses, plaza.positions, colors, cam, layout, size)
    want = canvas.read()
    assert ink_mask(want).sum() > 1000
    assert (np.abs(got.astype(int) - want.astype(int)) > 40).mean() < 0.002
    assert uploads[1:] == [20 * len(plaza.names)] * 29
    canvas.release()


def test_a_world_that_recomposes_its_faces_draws_poses(plaza, monkeypatch):
    """A step after playback that rewrites the poses (a per-character face step) is not
    what the references compose: the viewer then uploads World.poses."""
    monkeypatch.setattr(plaza, "systems", {**plaza.systems, "face": object()})
    assert WorldFrames.of(plaza) is None
