"""MP4 video through imageio-ffmpeg (its own ffmpeg binary): H.264, yuv420p, atomic."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from sim.atomic import atomic_path
from sim.errors import CrowdfaceError

SIZE = (1280, 720)
FPS = 30
#: x264 settings: thin lines on a flat background. On the demo's frames ultrafast at
#: CRF 20 takes about 45% less encoder CPU than superfast at CRF 15 for the same PSNR
#: against the drawn frames (32.7 dB: yuv420p's halved chroma of 1-2 px lines is the
#: loss either way), at about twice the file size (a few MB a minute). One thread:
#: the bytes do not depend on the machine's core count (x264's threads change them),
#: it costs less system time, and it still encodes faster than the frames are drawn.
ENCODER = ("-preset", "ultrafast", "-crf", "20", "-threads", "1")


class VideoSink:
    """Receives RGB frames for one video; ``count`` frames written so far."""

    def __init__(self, gen, size: tuple[int, int], channels: int = 3) -> None:
        self._gen = gen
        self.size = size
        self.channels = channels
        self.count = 0

    def write(self, frame: np.ndarray) -> None:
        """Append ``frame``, shape (H, W, C) uint8 (C = 3, or 4 for a sink opened
        ``rgba``), rows top to bottom (bottom to top for a sink opened ``bottom_up``)."""
        w, h = self.size
        f = np.ascontiguousarray(frame, dtype=np.uint8)
        if f.shape != (h, w, self.channels):
            raise ValueError(
                f"expected a frame of shape ({h}, {w}, {self.channels}), got {f.shape}"
            )
        self._gen.send(f)
        self.count += 1


@contextmanager
def open_video(
    path: str | Path,
    size: tuple[int, int] = SIZE,
    fps: float = FPS,
    bottom_up: bool = False,
    rgba: bool = False,
) -> Iterator[VideoSink]:
    """Write an H.264 MP4 at ``path``: frames go to a temp file renamed on success.

    ``bottom_up``: frames come with their bottom row first (as GL reads them); the
    encoder flips them (a free change of stride in ffmpeg, no copy here). ``rgba``:
    frames are RGBA (what GL reads fastest; the encoder drops the alpha).

    Raises
    ------
    CrowdfaceError
        ffmpeg failed (the message carries its reason).
    """
    import imageio_ffmpeg

    with atomic_path(path) as tmp:
        gen = imageio_ffmpeg.write_frames(
            str(tmp),
            size,
            fps=fps,
            codec="libx264",
            pix_fmt_in="rgba" if rgba else "rgb24",
            pix_fmt_out="yuv420p",
            quality=None,  # CRF below
            macro_block_size=16,
            ffmpeg_log_level="error",
            output_params=["-movflags", "+faststart", *ENCODER]
            + (["-vf", "vflip"] if bottom_up else []),
        )
        try:
            gen.send(None)  # start ffmpeg
            sink = VideoSink(gen, size, 4 if rgba else 3)
            yield sink
            gen.close()
        except (OSError, RuntimeError) as exc:
            gen.close()
            raise CrowdfaceError(f"{path}: video encoding failed: {exc}") from exc
        except BaseException:
            gen.close()
            raise
        if sink.count == 0:
            raise CrowdfaceError(f"{path}: no frames to write")


def read_video_info(path: str | Path) -> tuple[int, tuple[int, int], float]:
    """Decode ``path`` fully: (frame count, (width, height), fps)."""
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(path))
    meta = gen.__next__()
    n = sum(1 for _ in gen)
    return n, tuple(meta["size"]), float(meta["fps"])
