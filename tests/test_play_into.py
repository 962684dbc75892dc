"""Playback in two halves (``sim.face.play``: cursors, then poses when read) equals the
one rule (``sim.motion.playback.play_clips``) bit for bit, so runs and bakes stay
identical."""

from __future__ import annotations

from pathlib import Path

import esper
import numpy as np
import pytest

from sim.assembly import build_world
from sim.face.play import CHUNK, PlayScratch, advance_cursors, write_poses
from sim.motion.playback import play_clips
from sim.scene import load_scene
from sim.tables import NO_ACTION, ClipKind, FaceState
from sim.tick import Requests
from systems.order import PRIORITY
from systems.playback import PlaybackSystem

ROOT = Path(__file__).resolve().parents[1]


def _case(rng, n, clips=40, lm=68):
    lengths = rng.integers(1, 50, clips)
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    frames = rng.normal(300, 40, (int(lengths.sum()), lm, 2)).astype(np.float32)
    clip_id = rng.integers(0, clips, n).astype(np.int32)
    cursor = rng.uniform(-12, 55, n).astype(np.float32)
    whole = rng.random(n) < 0.2  # on a frame: no in-between
    cursor[whole] = np.floor(cursor[whole])
    offset = rng.normal(0, 2, (n, lm, 2)).astype(np.float32)
    rate = (1 + 0.2 * rng.uniform(-1, 1, n)).astype(np.float32)
    rate[rng.random(n) < 0.1] = 1.0  # whole frames: no in-between
    return frames, offsets, lengths, clip_id, cursor, offset, rate


@pytest.mark.parametrize("warp", [True, False])
@pytest.mark.parametrize("n", [1, 37, 3 * CHUNK + 5])
def test_cursors_then_poses_equal_play_clips(n, warp):
    rng = np.random.default_rng(n)
    frames, offsets, lengths, clip_id, cursor, offset, rate = _case(rng, n)
    rate = rate if warp else None
    rows = np.sort(rng.choice(n, max(1, n * 2 // 3), replace=False))
    c1, c2 = cursor.copy(), cursor.copy()
    want, want_done = play_clips(frames, offsets, lengths, clip_id, c1, offset, rows, 1.0, rate)
    pose = np.full((n, 68, 2), -7.0, np.float32)
    scratch = PlayScratch()
    for _ in range(2):  # a reused scratch gives the same
        c2[:] = cursor
        done = advance_cursors(clip_id, lengths, c2, rows, 1.0, rate)
        write_poses(frames, offsets, lengths, clip_id, c2, offset, rows, rate, pose, scratch)
        assert np.array_equal(c1, c2)
        assert np.array_equal(done, want_done)
        assert pose[rows].tobytes() == want.tobytes()
    others = np.setdiff1d(np.arange(n), rows)
    assert np.all(pose[others] == -7.0)  # only the rows asked for are written


@pytest.mark.parametrize("shortest", [0, 1, 2])
def test_clip_ends_are_play_clips_ends(shortest):
    """advance_cursors' one comparison (clips of 2+ frames) and its fallback (shorter
    clips) end the clips play_clips ends, latencies, whole frames and odd cursors too."""
    rng = np.random.default_rng(shortest)
    n = 3000
    lengths = rng.integers(max(shortest, 1), 60, 40).astype(np.int32)
    lengths[0] = shortest
    clip_id = rng.integers(0, 40, n).astype(np.int32)
    cursor = rng.uniform(-20, 70, n).astype(np.float32)
    cursor[::3] = np.floor(cursor[::3])
    cursor[::11] = lengths[clip_id[::11]] - 1
    cursor[::29], cursor[::31] = np.inf, -np.inf
    rows = np.sort(rng.choice(n, 2000, replace=False))
    for rate in (None, (1 + 0.2 * rng.uniform(-1, 1, n)).astype(np.float32)):
        c1, c2 = cursor.copy(), cursor.copy()
        frames = np.zeros((int(lengths.sum()) + 1, 68, 2), np.float32)
        offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        offset = np.zeros((n, 68, 2), np.float32)
        with np.errstate(invalid="ignore"):
            _, want = play_clips(frames, offsets, lengths, clip_id, c1, offset, rows, 1.0, rate)
            done = advance_cursors(clip_id, lengths, c2, rows, 1.0, rate)
        assert np.array_equal(done, want)
        assert np.array_equal(c1, c2)


class _EagerPlayback(PlaybackSystem):
    """The playback of the base (before issue 15's lazy poses): ``play_clips`` writes
    every playing face's pose every tick."""

    def process(self, dt: float) -> None:
        f, st = self.face, self.store
        holding = np.nonzero(f.state == FaceState.HOLDING)[0]
        playing = np.nonzero(f.state == FaceState.PLAYING)[0]
        if len(playing):
            cid = f.clip_id[playing]
            pose, done = play_clips(
                st.frames, st.offsets, st.lengths, f.clip_id, f.cursor, f.offset, playing,
                self.fps * dt, self.rate,
            )  # fmt: skip
            f.pose[playing] = pose
            if done.any():
                self.finish(playing[done], cid[done])
        if len(holding):
            f.hold_left[holding] -= dt
            expired = holding[f.hold_left[holding] <= 0]
            if len(expired):
                f.state[expired] = FaceState.WAITING
                zeros = np.zeros(len(expired), np.int16)
                self.queues.requests.append(
                    Requests(expired, ClipKind.NEUTRAL, zeros, zeros + NO_ACTION)
                )


def test_a_plaza_run_records_what_eager_playback_recorded(builtin_graphs):
    """Same scene, same seed: poses written when read give the bytes of poses written
    every tick (and the poses read mid-run agree too)."""
    scene = ROOT / "scenes" / "plaza.yaml"
    tracks = []
    for eager in (False, True):
        with build_world(load_scene(scene), graphs=builtin_graphs, record=True) as w:
            if eager:
                p = w.systems["playback"]
                esper.switch_world(w._ctx)
                esper.remove_processor(PlaybackSystem)
                eager_p = _EagerPlayback(
                    p.face, p.store, p.queues, p.settings, p.fps, p.actions, p.idle, p.rate
                )
                esper.add_processor(eager_p, priority=PRIORITY["playback"])
                w.systems["playback"] = eager_p
            seen = []
            for k in range(w.ticks_for(8.0)):
                w.step()
                if k % 37 == 0:
                    seen.append(w.poses.copy())
            rec = w.tracks.arrays(w)
            tracks.append(
                (rec["poses"].tobytes(), rec["moods"].tobytes(), np.stack(seen).tobytes())
            )
    assert tracks[0] == tracks[1]
