"""Headless rendering through EGL: poster PNGs, MP4 videos and contact sheets.

``crowdface run --render png|mp4`` calls ``render_outputs`` with the tracks mapping
(``DIR/tracks.npz``); ``crowdface synth --out clip.png`` calls ``render_contact_sheet``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from sim.crowd_layouts import depth_scale
from sim.errors import InputError
from sim.viewer.camera import Camera
from sim.viewer.hud import DIM
from sim.viewer.layout import Layout, make_layout
from sim.viewer.palette import BACKGROUND, NEUTRAL, emotion_colors, mood_colors
from sim.viewer.png import write_png
from sim.viewer.tracks import poster_tick, read_tracks
from sim.viewer.video import FPS, SIZE, open_video

MODES = ("png", "mp4")
_WHITE = (0.92, 0.93, 0.95, 1.0)


class Canvas:
    """An offscreen RGBA8 framebuffer with the crowd renderer and a text overlay."""

    def __init__(self, ctx: Any, size: tuple[int, int], n_landmarks: int = 68) -> None:
        from sim.viewer.renderer import CrowdRenderer
        from sim.viewer.text import TextOverlay

        self.ctx = ctx
        self.size = (int(size[0]), int(size[1]))
        self._rb = ctx.renderbuffer(self.size, 4)
        self.fbo = ctx.framebuffer(color_attachments=[self._rb])
        self.crowd = CrowdRenderer(ctx, n_landmarks)
        self.text = TextOverlay(ctx)
        self._previous = None

    def begin(self) -> None:
        """Bind and clear to the background colour."""
        if self.ctx.fbo is not self.fbo:
            self._previous = self.ctx.fbo
        self.fbo.use()
        self.ctx.viewport = (0, 0, *self.size)
        self.fbo.clear(*BACKGROUND, 1.0)

    def read(self) -> np.ndarray:
        """The framebuffer as an image, shape (H, W, 3) uint8, rows top to bottom."""
        w, h = self.size
        data = self.fbo.read(components=3, alignment=1)
        return np.frombuffer(data, np.uint8).reshape(h, w, 3)[::-1]

    def read_into(self, out: np.ndarray) -> np.ndarray:
        """The framebuffer into ``out`` (H, W, 3|4) uint8 as GL gives it, rows bottom to
        top (no flip, no new array: what the video's encoder flips for free). RGBA is
        the framebuffer's own layout: llvmpipe reads it in half the time of RGB."""
        self.fbo.read_into(out, components=out.shape[2], alignment=1)
        return out

    def release(self) -> None:
        # Rebind what was bound before: moderngl rebinds its current framebuffer after
        # creating one, and binding a deleted one is a GL error.
        if self.ctx.fbo is self.fbo and self._previous is not None:
            self._previous.use()
        self.crowd.release()
        self.text.release()
        self.fbo.release()
        self._rb.release()


def render_outputs(
    tracks: Mapping[str, np.ndarray], out_dir: Path, name: str, mode: str
) -> list[Path]:
    """Render a run's tracks: png -> NAME.png; mp4 -> NAME.mp4 (1280x720, 30 fps) + NAME.png.

    Parameters
    ----------
    tracks : mapping
        ``tracks.npz`` contents: poses (T, N, L, 2), moods (T, N, E), positions (N, 2),
        names (N,), emotions (E,), tick_rate (), times (T,).
    out_dir : Path
    name : str
        File stem.
    mode : {"png", "mp4"}

    Returns
    -------
    list of Path
        Files written (the video first).

    Raises
    ------
    InputError
        Unknown mode or malformed tracks.
    ViewerError
        No EGL.
    """
    if mode not in MODES:
        raise InputError(
            f"expected a render mode of {' or '.join(MODES)}, got {mode!r}", "--render"
        )
    t = read_tracks(tracks)
    from sim.viewer.context import create_offscreen, release_offscreen

    ctx = create_offscreen()
    try:
        canvas = Canvas(ctx, SIZE, t["poses"].shape[2])
        view = _CrowdView(t, SIZE)
        out_dir = Path(out_dir)
        written = []
        if mode == "mp4":
            from sim.progress import progress

            with TickVideo(canvas, view, out_dir / f"{name}.mp4", name) as video:
                for i in progress(range(len(t["times"])), desc=f"{name}.mp4"):
                    video.add(float(t["times"][i]), t["poses"][i], t["moods"][i])
            written.append(video.path)
        tick = poster_tick(t["poses"], t["moods"])
        written.append(write_poster(canvas, view, t, tick, out_dir / f"{name}.png", name))
        canvas.release()
        return written
    finally:
        release_offscreen(ctx)


def write_poster(
    canvas: Canvas,
    view: _CrowdView,
    ticks: Mapping[str, np.ndarray],
    i: int,
    path: Path,
    name: str,
) -> Path:
    """The poster: tick ``i`` of ``ticks`` (poses, moods, times) drawn by ``view``."""
    frame = view.render(
        canvas, ticks["poses"][i], ticks["moods"][i], float(ticks["times"][i]), name
    )
    return write_png(path, frame)


def render_contact_sheet(
    frames: np.ndarray,
    path: str | Path,
    *,
    label: str | None = None,
    fps: float = 30.0,
    max_cells: int = 16,
    cell: int = 220,
) -> Path:
    """A grid of evenly spaced frames of one clip, written as a PNG.

    Parameters
    ----------
    frames : array_like, shape (T, L, 2)
        One face over time, face pixels.
    path : path
        PNG to write (atomically).
    label : str, optional
        Clip label: the tint when it names an emotion, and the caption.
    fps : float
        For the time captions.
    max_cells : int
        At most this many frames (first and last always shown).
    cell : int
        Cell size, pixels.
    """
    f = np.asarray(frames, np.float32)
    if f.ndim != 3 or f.shape[0] == 0 or f.shape[2] != 2:
        raise ValueError(f"expected frames of shape (T, L, 2) with T >= 1, got {f.shape}")
    idx = np.unique(np.round(np.linspace(0, len(f) - 1, min(len(f), max_cells))).astype(int))
    tint = NEUTRAL
    if label is not None:
        from sim.viewer.palette import EMOTION_COLORS

        tint = EMOTION_COLORS.get(label, NEUTRAL)
    footer = f"{label}  ({len(f)} frames)" if label else None
    captions = [f"#{i}  {i / fps:.2f} s" for i in idx]
    return render_face_sheet(
        f[idx], captions, [tint] * len(idx), path, cell=cell, footer=footer, one_anchor=True
    )


def render_face_sheet(
    faces: np.ndarray,
    captions: list[str],
    tints: list,
    path: str | Path,
    *,
    cell: int = 220,
    cols: int | None = None,
    footer: str | None = None,
    one_anchor: bool = False,
) -> Path:
    """Faces side by side, one per cell, each captioned, written as a PNG.

    Parameters
    ----------
    faces : array_like, shape (K, L, 2)
        Face pixels; all drawn at one scale (the largest face fills its cell).
    captions : K strings, drawn at each cell's top left.
    tints : K RGB colours.
    path : PNG to write (atomically).
    cell : cell size, pixels.
    cols : cells per row (default about square).
    footer : a line at the sheet's bottom.
    one_anchor : anchor every cell at the box of all faces (frames of one clip: the
        motion shows against the cell), not at each face's own box.
    """
    f = np.asarray(faces, np.float32)
    if f.ndim != 3 or f.shape[0] == 0 or f.shape[2] != 2:
        raise ValueError(f"expected faces of shape (K, L, 2) with K >= 1, got {f.shape}")
    k = len(f)
    cols = cols or int(np.ceil(np.sqrt(k)))
    rows = int(np.ceil(k / cols))
    grid = np.arange(k)
    positions = np.stack([grid % cols, -(grid // cols)], axis=1).astype(np.float32)
    lo, hi = np.nanmin(f, axis=1), np.nanmax(f, axis=1)  # (K, 2) each face's box
    if one_anchor:
        lo, hi = np.broadcast_to(lo.min(0), lo.shape), np.broadcast_to(hi.max(0), hi.shape)
    half = np.maximum((hi - lo).max(axis=0) / 2.0, 1.0)
    fill = 0.82 if one_anchor else 0.78
    layout = Layout(((lo + hi) / 2.0).astype(np.float32), fill / (2.0 * float(half.max())), half)
    size = (cols * cell, rows * cell)
    cam = Camera(center=((cols - 1) / 2.0, -(rows - 1) / 2.0), zoom=float(cell))
    from sim.viewer.context import create_offscreen, release_offscreen

    ctx = create_offscreen()
    try:
        canvas = Canvas(ctx, size, f.shape[1])
        canvas.begin()
        colors = np.asarray(tints, np.float32).reshape(k, -1)
        canvas.crowd.draw(f, positions, colors, cam, layout, size)
        for j, caption in enumerate(captions):
            x, y = (j % cols) * cell + 6, (j // cols) * cell + 6
            canvas.text.text(caption, x, y, DIM, scale=1)
        if footer:
            canvas.text.text(footer, 6, size[1] - 16, _WHITE, scale=1)
        canvas.text.flush(size)
        image = canvas.read()
        canvas.release()
    finally:
        release_offscreen(ctx)
    return write_png(path, image)


#: Close-up strip of named characters: cell size and top (pixels), at most this many.
STRIP_CELL, STRIP_TOP, STRIP_MAX = 176, 28, 7
#: Room a layout leaves around each face's first pose: expressions and head motion take
#: faces past that box (in the plaza by up to 6% for the crowd, 12% for one face's
#: height), and a layout known at the first tick lets a video be drawn while its run
#: simulates (``sim.viewer.videoproc``).
MOTION_ROOM = 1.1


class _CrowdView:
    """Fixed camera and layout for a whole run, plus captions and a mood legend.

    Named characters (not members of a crowd) also get a close-up strip along the top,
    faces about 145 px tall, so their expressions read whatever the crowd's size.
    Only the first tick of ``t["poses"]`` sets the layouts (with ``MOTION_ROOM``), so
    a run's first tick is enough to start drawing it.
    """

    def __init__(self, t: dict[str, np.ndarray], size: tuple[int, int]) -> None:
        self.t = t
        self.size = size
        first = t["poses"][0]  # (N, L, 2)
        self.layout = _with_room(make_layout(t["positions"], first))
        self.camera = Camera()
        lo, hi = self.layout.bounds(t["positions"])
        legend_px = 36
        crowd = t.get("crowd")
        named = np.nonzero(crowd == "")[0] if crowd is not None else np.zeros(0, int)
        self.named = named[:STRIP_MAX] if len(named) < len(t["names"]) else named[:0]
        strip = STRIP_CELL + 8 if len(self.named) else 0
        self.camera.fit(lo, hi, (size[0], size[1] - 2 * legend_px - strip))
        self.camera.center = self.camera.center + np.array([0.0, strip / 2 / self.camera.zoom])
        if len(self.named):
            self._strip_setup(first)
        self.depth = depth_scale(t["positions"][:, 1], t.get("depth", 0.0)).astype(np.float32)

    def _strip_setup(self, first: np.ndarray) -> None:
        k = len(self.named)
        faces = first[self.named]  # (k, L, 2)
        lo, hi = np.nanmin(faces, axis=1), np.nanmax(faces, axis=1)  # (k, 2)
        half = MOTION_ROOM * np.maximum((hi - lo).max(axis=0) / 2.0, 1.0)
        self.strip_layout = Layout(
            ((lo + hi) / 2.0).astype(np.float32), 0.9 / (2.0 * float(half.max())), half
        )
        self.strip_pos = np.stack([np.arange(k), np.zeros(k)], 1).astype(np.float32)
        w, h = self.size
        cy = (STRIP_TOP + STRIP_CELL / 2 - h / 2) / STRIP_CELL
        self.strip_cam = Camera(center=((k - 1) / 2.0, cy), zoom=float(STRIP_CELL))

    def render(
        self,
        canvas: Canvas,
        poses,
        moods,
        time: float,
        name: str,
        into: np.ndarray | None = None,
    ) -> np.ndarray:
        """One frame, top row first; with ``into`` (H, W, 3) uint8, read into it
        bottom row first (``Canvas.read_into``)."""
        t = self.t
        canvas.begin()
        colors = mood_colors(moods, list(t["emotions"]))
        crowd = poses
        if t.get("depth", 0.0) > 0:
            # further back (higher y) is smaller: each face shrinks about its anchor
            a = self.layout.anchors[:, None, :]
            crowd = a + (poses - a) * self.depth[:, None, None]
        canvas.crowd.draw(crowd, t["positions"], colors, self.camera, self.layout, self.size)
        if len(self.named):
            rows = self.named
            canvas.crowd.draw(
                poses[rows],
                self.strip_pos,
                colors[rows],
                self.strip_cam,
                self.strip_layout,
                self.size,
            )
            x0 = self.size[0] / 2 - len(rows) * STRIP_CELL / 2
            for j, row in enumerate(rows.tolist()):
                x = int(x0 + j * STRIP_CELL + 6)
                canvas.text.text(str(t["names"][row]), x, STRIP_TOP + 2, DIM, scale=1)
        n = len(t["positions"])
        canvas.text.text(f"{name}   t = {time:6.2f} s   {n} faces", 12, 10, _WHITE)
        self._legend(canvas.text)
        canvas.text.flush(self.size)
        return canvas.read() if into is None else canvas.read_into(into)

    def _legend(self, text) -> None:
        emotions = list(self.t["emotions"])
        colors = emotion_colors(emotions)
        x, y = 12, self.size[1] - 26
        for e, c in zip(emotions, colors, strict=True):
            width = 22 + 12 * len(e) + 18
            if x + width > self.size[0]:
                break
            text.box(x, y, 14, 14, (*map(float, c), 1.0))
            text.text(e, x + 22, y, DIM)
            x += width


def _with_room(layout: Layout) -> Layout:
    """``layout`` with ``MOTION_ROOM`` around each face box: same box on screen, faces
    drawn smaller inside it."""
    if layout.degenerate:
        return layout
    return replace(
        layout,
        face_scale=layout.face_scale / MOTION_ROOM,
        half_extent=layout.half_extent * MOTION_ROOM,
    )


class TickVideo:
    """A run's video drawn from its ticks as they come (``add``), closed by ``close``.

    Frame k shows time ``t0 + k / FPS`` (t0: the first tick's), blended between the two
    ticks around it, and is drawn once the tick after it has come; ``close`` draws the
    frames up to the last tick. Frames are read into two reused RGBA buffers, bottom row
    first (the encoder flips them), and a writer thread pipes one to ffmpeg (the GIL is
    released) while the next is drawn. Used as a context manager, an exception discards
    the video (no file under its name).
    """

    def __init__(self, canvas: Canvas, view: _CrowdView, path: Path, name: str) -> None:
        from concurrent.futures import ThreadPoolExecutor
        from contextlib import ExitStack

        self.canvas, self.view, self.path, self.name = canvas, view, Path(path), name
        w, h = SIZE
        self._buffers = [np.empty((h, w, 4), np.uint8) for _ in range(2)]
        self._stack = ExitStack()
        self._sink = self._stack.enter_context(
            open_video(self.path, SIZE, FPS, bottom_up=True, rgba=True)
        )
        self._pool = self._stack.enter_context(ThreadPoolExecutor(1))
        self._pending = None
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None
        self._t0 = 0.0
        self.frames = 0

    def add(self, time: float, poses: np.ndarray, moods: np.ndarray) -> None:
        """The next tick: ``poses`` (N, L, 2), ``moods`` (N, E) at ``time`` (increasing)."""
        if self._last is None:
            self._t0 = time
        else:
            t_i, p_i, m_i = self._last
            span = time - t_i
            while (ft := self._t0 + self.frames / FPS) < time:
                u = float(np.clip((ft - t_i) / span, 0.0, 1.0)) if span > 0 else 0.0
                if u == 0.0:  # a video frame on a recorded tick: nothing to blend
                    self._draw(ft, p_i, m_i)
                else:
                    self._draw(ft, (1.0 - u) * p_i + u * poses, (1.0 - u) * m_i + u * moods)
        self._last = (time, poses, moods)

    def close(self) -> Path:
        """Draw the frames up to the last tick, finish the file; return its path."""
        if self._last is not None:
            t_n, p_n, m_n = self._last
            n = int(np.floor((t_n - self._t0) * FPS + 1e-6)) + 1
            while self.frames < n:
                self._draw(self._t0 + self.frames / FPS, p_n, m_n)
        if self._pending is not None:
            self._pending.result()
        self._stack.close()
        return self.path

    def _draw(self, ft: float, poses: np.ndarray, moods: np.ndarray) -> None:
        frame = self.view.render(
            self.canvas, poses, moods, ft, self.name, into=self._buffers[self.frames % 2]
        )
        if self._pending is not None:
            self._pending.result()  # the other buffer is free again
        self._pending = self._pool.submit(self._sink.write, frame)
        self.frames += 1

    def __enter__(self) -> TickVideo:
        return self

    def __exit__(self, kind, exc, tb) -> None:
        if kind is None:
            self.close()
        else:
            self._stack.__exit__(kind, exc, tb)
