"""A run's video drawn in a child process while the run simulates (``--render mp4``).

The simulation holds one core and the GIL; moderngl holds the GIL in its calls, so
drawing on a thread beside it would take turns with it. A child process draws and
encodes the video (``TickVideo``) from the ticks the run records, as they come, and
the poster at the end: the same frames, and the same bytes, as ``render_outputs`` on
the finished tracks (layouts are set by the first tick).

Protocol, parent to child on stdin: messages of one kind byte, an 8-byte little-endian
length and a payload: ``M`` the first recorded ticks with every ``tracks.npz`` key (an
npz, no pickles), ``T`` one tick (its time as float64, then its poses (N, L, 2) and
moods (N, E) as float32 bytes: the shapes are the first ticks'), ``P`` the poster tick
(an npz), after which the child finishes both files. Child to parent on stdout: one JSON
line when its GL context is made (``{"ready": true}`` or ``{"error": ..., "exit": 2}``),
one when done (``{"written": [...], "stats": {...}}`` or an error; ``stats``: frames,
the child's own CPU seconds (drawing, reading back, piping) and ffmpeg's). End of input
before ``P``: the child discards the video and exits 1.
"""

from __future__ import annotations

import io
import json
import os
import queue
import resource
import signal
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from sim.errors import CrowdfaceError, ViewerError

_HEAD = struct.Struct("<cQ")
STOP_S = 10.0  # how long a stopped child may take to clean up
PROGRESS_EVERY = 15  # frames between the child's progress lines
_MAX_MESSAGE = 2**34  # a tick of 1M faces is 0.6 GB; anything past this is a broken pipe


class LiveVideo:
    """The parent's handle: ``start``, then ``push`` every recorded tick, ``finish``.

    The child starts at once (its imports and GL context overlap the world's build);
    ``start`` waits for its context and raises ``ViewerError`` ("no EGL: ...") if there
    is none. Ticks are sent by a thread (pipe writes release the GIL): they are the
    recorder's own arrays, never changed after they are recorded, so nothing is copied.
    ``close`` (always call it) stops a child that has not finished.
    """

    def __init__(self, out_dir: Path, name: str) -> None:
        self.out_dir, self.name = Path(out_dir), name
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "sim.viewer.videoproc", str(self.out_dir), name],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
        )
        self._queue: queue.Queue = queue.Queue()
        self._failed: BaseException | None = None
        self._sender = threading.Thread(target=self._send, name="video-send", daemon=True)
        self._sender.start()
        self._started = self._done = False
        self.stats: dict[str, Any] = {}  # the child's, after ``finish``
        self.wait_s = 0.0  # how long ``finish`` waited for the child

    def start(self, tracks: Mapping[str, np.ndarray]) -> None:
        """The first recorded ticks with every ``tracks.npz`` key (``Tracks.arrays``)."""
        reply = self._reply()
        if "error" in reply:
            self.close()
            raise (ViewerError if reply.get("exit") == 2 else CrowdfaceError)(reply["error"])
        self._queue.put((b"M", dict(tracks)))
        self._started = True

    def push(self, time: float, poses: np.ndarray, moods: np.ndarray) -> None:
        """One more recorded tick: poses (N, L, 2), moods (N, E); not changed afterwards."""
        self._queue.put((b"T", (np.float64(time), poses, moods)))

    def finish(self, tracks: Mapping[str, np.ndarray]) -> list[Path]:
        """Send the poster tick of the whole run; wait for both files; return them
        (the video first).

        Raises
        ------
        CrowdfaceError
            The child failed (ffmpeg's or GL's reason, or its exit code).
        """
        from sim.viewer.tracks import poster_tick

        i = poster_tick(tracks["poses"], tracks["moods"])
        poster = {k: np.asarray(tracks[k][i]) for k in ("poses", "moods", "times")}
        self._queue.put((b"P", poster))
        self._queue.put(None)
        t0 = time.perf_counter()
        reply = self._wait(_frames(tracks["times"]))
        self._sender.join()
        code = self._proc.wait()
        self.wait_s = time.perf_counter() - t0
        self._done = True
        self.stats = reply.get("stats", {})
        if "written" in reply and code == 0:
            return [Path(p) for p in reply["written"]]
        raise CrowdfaceError(reply.get("error") or f"the video process failed (exit code {code})")

    def close(self) -> None:
        """Stop the child if it has not finished: SIGTERM, on which it removes its
        partial video and exits (a kill after ``STOP_S``)."""
        if self._done:
            return
        self._done = True
        self._queue.put(None)
        if self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(timeout=STOP_S)
            except subprocess.TimeoutExpired:
                self._proc.kill()
        self._proc.wait()
        self._sender.join(timeout=STOP_S)
        for pipe in (self._proc.stdin, self._proc.stdout):
            if pipe is not None:
                pipe.close()

    def _wait(self, total: int) -> dict[str, Any]:
        """The child's last reply; a progress bar of its frames meanwhile (terminals)."""
        from sim.progress import progress

        bar = progress(total=total, desc=f"{self.name}.mp4")
        try:
            while "frames" in (reply := self._reply()):
                bar.n = reply["frames"]
                bar.refresh()
        finally:
            bar.close()
        return reply

    def _reply(self) -> dict[str, Any]:
        line = self._proc.stdout.readline() if self._proc.stdout else b""
        if not line:
            return {}
        return json.loads(line)

    def _send(self) -> None:
        stdin = self._proc.stdin
        try:
            while (item := self._queue.get()) is not None:
                kind, body = item
                if kind == b"T":
                    _write_tick(stdin, *body)
                else:
                    _write_message(stdin, kind, body)
            stdin.close()
        except (BrokenPipeError, OSError, ValueError) as exc:  # the child is gone
            self._failed = exc


def _frames(times: np.ndarray) -> int:
    """Video frames of a run recorded at ``times`` (``TickVideo``'s count)."""
    from sim.viewer.video import FPS

    return int(np.floor((float(times[-1]) - float(times[0])) * FPS + 1e-6)) + 1


def _write_message(out: IO[bytes], kind: bytes, arrays: Mapping[str, np.ndarray]) -> None:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    data = buf.getbuffer()
    out.write(_HEAD.pack(kind, len(data)))
    out.write(data)
    out.flush()


def _write_tick(out: IO[bytes], time: np.float64, poses: np.ndarray, moods: np.ndarray) -> None:
    parts = [np.float64(time).tobytes()] + [
        memoryview(np.ascontiguousarray(a, np.float32)).cast("B") for a in (poses, moods)
    ]
    out.write(_HEAD.pack(b"T", sum(len(x) for x in parts)))
    for part in parts:
        out.write(part)
    out.flush()


def _read_message(
    inp: IO[bytes], tick: tuple[tuple[int, ...], tuple[int, ...]] | None = None
) -> tuple[bytes, dict[str, np.ndarray]] | None:
    """The next message, or None at the end of input; ``tick``: the shapes of a ``T``
    message's poses and moods (its payload is raw)."""
    head = inp.read(_HEAD.size)
    if len(head) < _HEAD.size:
        return None
    kind, size = _HEAD.unpack(head)
    if size > _MAX_MESSAGE:
        return None
    data = inp.read(size)
    if len(data) < size:
        return None
    if kind == b"T" and tick is not None:
        shapes = tick
        counts = [int(np.prod(shape)) for shape in shapes]
        if size != 8 + 4 * sum(counts):
            return None
        time = np.frombuffer(data, np.float64, 1)[0]
        poses = np.frombuffer(data, np.float32, counts[0], 8).reshape(shapes[0])
        moods = np.frombuffer(data, np.float32, counts[1], 8 + 4 * counts[0]).reshape(shapes[1])
        return kind, {"time": time, "poses": poses, "moods": moods}
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return kind, {k: z[k] for k in z.files}


def _say(out: IO[bytes], **reply: Any) -> None:
    out.write((json.dumps(reply) + "\n").encode())
    out.flush()


def main(argv: list[str]) -> int:
    """The child: ``python -m sim.viewer.videoproc OUT_DIR NAME``, fed on stdin."""
    from sim.viewer.context import create_offscreen, release_offscreen

    out_dir, name = Path(argv[0]), argv[1]
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    signal.signal(signal.SIGTERM, _stop)
    try:
        ctx = create_offscreen()
    except ViewerError as exc:
        _say(out, error=str(exc), exit=exc.exit_code)
        return exc.exit_code
    _say(out, ready=True)
    try:
        written, frames = _draw(ctx, inp, out_dir, name)
    except CrowdfaceError as exc:
        _say(out, error=str(exc), exit=exc.exit_code)
        return exc.exit_code
    finally:
        release_offscreen(ctx)
    if written is None:
        return 1
    own, ffmpeg = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    stats = {
        "frames": frames,
        "draw_cpu_s": round(own.ru_utime + own.ru_stime, 3),
        "encode_cpu_s": round(ffmpeg.ru_utime + ffmpeg.ru_stime, 3),
    }
    _say(out, written=[str(p) for p in written], stats=stats)
    return 0


def _draw(ctx: Any, inp: IO[bytes], out_dir: Path, name: str) -> tuple[list[Path] | None, int]:
    from sim.viewer.offscreen import Canvas, TickVideo, _CrowdView, write_poster
    from sim.viewer.tracks import read_tracks
    from sim.viewer.video import SIZE

    first = _read_message(inp)
    if first is None or first[0] != b"M":
        return None, 0
    t = read_tracks(first[1])
    canvas = Canvas(ctx, SIZE, t["poses"].shape[2])
    view = _CrowdView(t, SIZE)
    try:
        with TickVideo(canvas, view, out_dir / f"{name}.mp4", name) as video:
            for i in range(len(t["times"])):
                video.add(float(t["times"][i]), t["poses"][i], t["moods"][i])
            shapes = (t["poses"].shape[1:], t["moods"].shape[1:])
            reported = 0
            while (msg := _read_message(inp, shapes)) is not None and msg[0] == b"T":
                a = msg[1]
                video.add(float(a["time"]), a["poses"], a["moods"])
                if video.frames - reported >= PROGRESS_EVERY:
                    reported = video.frames
                    _progress(reported)
            if msg is None or msg[0] != b"P":
                raise _Abandoned
        poster = {k: v[None] for k, v in msg[1].items()}
        png = write_poster(canvas, view, poster, 0, out_dir / f"{name}.png", name)
        return [video.path, png], video.frames
    except _Abandoned:
        return None, video.frames
    finally:
        canvas.release()


def _progress(frames: int) -> None:
    """``{"frames": k}`` on stdout if the pipe has room: the parent reads these only
    while it waits at the end, so a full pipe drops them rather than block the child."""
    fd = sys.stdout.fileno()
    os.set_blocking(fd, False)
    try:
        os.write(fd, (json.dumps({"frames": frames}) + "\n").encode())
    except BlockingIOError:
        pass
    finally:
        os.set_blocking(fd, True)


def _stop(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)  # unwinds: the partial video is removed


class _Abandoned(Exception):
    """The parent stopped before the poster tick: discard the video."""


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except KeyboardInterrupt:  # Ctrl-C reaches the whole process group; the parent reports
        sys.exit(130)
