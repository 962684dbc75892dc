"""A clip start settles its faces and sets their blend offsets in one pass.

``PlayingPoses.start`` is ``settle(rows)`` then ``face.offset.start(rows, face.pose,
frames, at)``, fused so a face's cold rows are touched once, and a clip that ends in
its blend is written by ``_write_blending_ends``, not ``write``: these hold both to the
plain calls bit for bit, tick by tick (the poses rows that hold their pose, as left
unread; offsets, slots, idle flags) and every pose when read.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim.assembly import build_world
from sim.bench.bench_crowd import _scene
from sim.face.blend import BlendOffsets
from sim.face.play import PlayingPoses
from sim.scene import load_scene
from sim.tables import FaceState

PLAZA = Path(__file__).resolve().parents[1] / "scenes" / "plaza.yaml"


def _two_calls(self: PlayingPoses, rows: np.ndarray, at: np.ndarray) -> None:
    self.settle(rows)
    self.face.offset.start(rows, self.face.pose, self.store.frames, at)


def _write(self: PlayingPoses, rows: np.ndarray, at: np.ndarray) -> None:
    self.write(rows)


def _exact(w) -> np.ndarray:
    """Rows of face.pose that hold their pose now (no write waits for a reader)."""
    poses = w.systems["playback"].poses
    ended = poses._ended if poses._ended is not None else False
    return (w.tables.face.state != FaceState.PLAYING) & ~ended & ~w.idle.stale


def _state(w) -> tuple[bytes, ...]:
    f, s = w.tables.face, w.idle
    return (
        # the rows as left unread where they are exact: a playing face's row, and a
        # row with a deferred end or idle write, is written where it is read (the
        # fused start leaves the row it starts, the plain calls settle it first)
        f.pose[_exact(w)].tobytes(),
        np.asarray(f.offset).tobytes(),
        f.offset.slot.tobytes(),
        f.offset.owner.tobytes(),
        s.stale.tobytes(),
        w.systems["playback"].poses.unposed.tobytes(),
    )


def test_a_clip_start_and_a_blending_end_are_the_plain_calls_bit_for_bit(
    builtin_graphs, monkeypatch
):
    seen = {"stale": 0, "exact": 0, "ended": 0, "unposed": 0, "starts": 0, "blending": 0}
    fused, lean = PlayingPoses.start, PlayingPoses._write_blending_ends

    def counted_ends(self, rows, at):
        seen["blending"] += rows.size
        lean(self, rows, at)

    def counted(self, rows, at):
        stale = self.idle[1].stale[rows]
        seen["starts"] += rows.size
        seen["stale"] += int(stale.sum())
        seen["exact"] += int((~stale).sum())
        if self._ended is not None:
            seen["ended"] += int((self._ended[rows] & ~stale).sum())
        if self._left:
            seen["unposed"] += int(self.unposed[rows].sum())
        fused(self, rows, at)

    got = []
    for start, ends in ((counted, counted_ends), (_two_calls, _write)):
        monkeypatch.setattr(PlayingPoses, "start", start)
        monkeypatch.setattr(PlayingPoses, "_write_blending_ends", ends)
        with build_world(_scene(3000), graphs=builtin_graphs) as w:
            assert isinstance(w.tables.face.offset, BlendOffsets)
            states = []
            rng = np.random.default_rng(0)
            for k in range(240):
                for row in rng.choice(len(w.tables.face.state), 2, replace=False).tolist():
                    w.send_stimulus(row, "gift")  # the bench's stimuli, 20x as dense
                w.step()
                states.append(_state(w))
                if k % 60 == 59:
                    states.append(np.asarray(w.poses).tobytes())  # every row written
            got.append(states)
    assert seen["starts"] and all(seen.values()), seen  # every kind of row started
    assert got[0] == got[1]


def test_a_start_of_a_face_named_twice_raises_and_leaves_the_pool(builtin_graphs):
    with build_world(load_scene(PLAZA), graphs=builtin_graphs) as w:
        w.step()
        poses, offset = w.systems["playback"].poses, w.tables.face.offset
        before = offset.slot.copy(), offset.owner.copy(), offset._n_free
        idle = np.flatnonzero(offset.slot == 0)[:2]
        with pytest.raises(ValueError, match="distinct"):
            poses.start(np.array([idle[0], idle[1], idle[0]]), np.zeros(3, np.int64))
        assert np.array_equal(offset.slot, before[0]) and np.array_equal(offset.owner, before[1])
        assert offset._n_free == before[2]
