"""``--render mp4``: the video drawn by a child process while the run simulates."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from viewer_helpers import fake_tracks

from sim.errors import CrowdfaceError
from sim.viewer.offscreen import render_outputs
from sim.viewer.videoproc import LiveVideo

pytestmark = pytest.mark.gl
ROOT = Path(__file__).resolve().parents[2]


def _first(tracks: dict, n: int) -> dict:
    """``tracks`` up to tick n, as ``Tracks.arrays`` gives them then."""
    return {k: (v[:n] if k in ("poses", "moods", "times") else v) for k, v in tracks.items()}


def _live(tracks: dict, out: Path, name: str = "clip") -> list[Path]:
    """Feed ``tracks`` to a LiveVideo as a run does: the first tick, then one by one."""
    out.mkdir()
    video = LiveVideo(out, name)
    try:
        video.start(_first(tracks, 1))
        for i in range(1, len(tracks["times"])):
            video.push(tracks["times"][i], tracks["poses"][i], tracks["moods"][i])
        return video.finish(tracks)
    finally:
        video.close()


def test_the_live_video_is_the_video_of_the_finished_tracks(ctx, tmp_path):
    """Drawn tick by tick in the child (ticks at 10/s, frames at 30/s: blended), the
    video and the poster are byte for byte what ``render_outputs`` draws at the end."""
    tracks = fake_tracks(T=12, tick_rate=10.0)
    live = _live(tracks, tmp_path / "live")
    assert [p.name for p in live] == ["clip.mp4", "clip.png"]
    done = render_outputs(tracks, tmp_path / "done", "clip", "mp4")
    for a, b in zip(live, done, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name
    assert sorted(p.name for p in (tmp_path / "live").iterdir()) == ["clip.mp4", "clip.png"]


def test_a_child_that_dies_is_one_error_and_leaves_no_video(tmp_path):
    tracks = fake_tracks(T=6)
    video = LiveVideo(tmp_path, "clip")
    try:
        video.start(_first(tracks, 1))
        video._proc.kill()
        for i in range(1, 6):
            video.push(tracks["times"][i], tracks["poses"][i], tracks["moods"][i])
        with pytest.raises(CrowdfaceError, match=r"the video process failed \(exit code -9\)"):
            video.finish(tracks)
    finally:
        video.close()
    assert not (tmp_path / "clip.mp4").exists()


def test_closing_before_the_end_discards_the_video(tmp_path):
    """A run that fails or is interrupted: ``close`` stops the child, which removes its
    partial file (SIGTERM, not a kill: its cleanup runs)."""
    tracks = fake_tracks(T=6)
    video = LiveVideo(tmp_path, "clip")
    video.start(_first(tracks, 3))
    video.close()
    assert video._proc.returncode is not None
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_run_render_mp4_same_bytes_twice_and_as_rendered_from_its_tracks(tmp_path, graph_cache):
    """Through the CLI on the plaza: the same seed gives the same video, poster and
    tracks; and the live video is the one ``render_outputs`` draws from tracks.npz."""
    env = {**os.environ, "CROWDFACE_CACHE": graph_cache}
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        r = subprocess.run(
            [sys.executable, "-m", "sim", "run", "scenes/plaza.yaml", "--seconds", "1"]
            + ["--render", "mp4", "--out", str(out)],
            capture_output=True,
            text=True,
            env=env,
            cwd=ROOT,
            timeout=300,
        )
        assert r.returncode == 0, r.stderr
    for name in ("plaza.mp4", "plaza.png", "tracks.npz", "events.jsonl"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
    with np.load(outs[0] / "tracks.npz", allow_pickle=False) as z:
        tracks = {k: z[k] for k in z.files}
    again = render_outputs(tracks, tmp_path / "c", "plaza", "mp4")
    for path in again:
        assert path.read_bytes() == (outs[0] / path.name).read_bytes(), path.name
