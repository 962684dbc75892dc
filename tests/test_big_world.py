"""Big worlds hold and build only what the tick reads (issue 15).

Identities are drawn at the build and made at their first read
(``sim.face.identity.CrowdIdentities``); blend offsets are held only for the faces in
their blend (``sim.face.blend.BlendOffsets``). Both give the bits the eager columns
gave: the reference-output tests pin the scenes' bytes; these test the parts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim.assembly import build_world
from sim.face import identity as fid
from sim.face.blend import START_SLOTS, BlendOffsets
from sim.face.table import STYLE, face_heights
from sim.scene import load_scene
from sim.tables import BLEND_FRAMES, FaceState

PLAZA = Path(__file__).resolve().parents[1] / "scenes" / "plaza.yaml"


def test_blend_offsets_read_as_the_dense_column_with_ended_blends_zero():
    rng = np.random.default_rng(1)
    n, lm = 500, 3
    sparse, dense = BlendOffsets(n, lm), np.zeros((n, lm, 2), np.float32)
    for _ in range(60):  # starts and ends in random order: the pool grows and reuses
        rows = rng.choice(n, rng.integers(1, 40), replace=False)
        values = rng.normal(size=(len(rows), lm, 2)).astype(np.float32)
        sparse[rows] = values
        dense[rows] = values
        gone = rng.choice(n, 30, replace=False)
        sparse.release(gone)
        dense[gone] = 0.0
        assert np.array_equal(np.asarray(sparse), dense)
        assert np.array_equal(sparse[rows[:5]], dense[rows[:5]])
        out = np.empty((len(rows), lm, 2), np.float32)
        assert np.array_equal(sparse.take(rows, out), dense[rows])
    held = np.count_nonzero(sparse.slot)
    assert held == np.count_nonzero(dense.any(axis=(1, 2)))
    assert (sparse.owner >= 0).sum() == held and len(sparse.pool) > START_SLOTS
    sparse[np.zeros(n, bool)] = 0.0  # an empty index is a no-op
    with pytest.raises(ValueError, match="distinct"):
        sparse[np.array([7, 7])] = 1.0


def test_blend_offsets_start_is_the_difference_bit_for_bit():
    rng = np.random.default_rng(2)
    n, lm = 300, 5
    pose = rng.normal(size=(n, lm, 2)).astype(np.float32)
    frames = rng.normal(size=(40, lm, 2)).astype(np.float32)
    sparse, dense = BlendOffsets(n, lm), np.zeros((n, lm, 2), np.float32)
    for k in (3, 70, 20, 150):  # the scratch grows, then is reused at other sizes
        rows = rng.choice(n, k, replace=False)  # unsorted, as a tick's request order
        at = rng.integers(0, len(frames), k)
        sparse.start(rows, pose, frames, at)
        dense[rows] = pose[rows] - frames[at]
        assert np.array_equal(np.asarray(sparse), dense)
        sparse.release(rows[: k // 2])
        dense[rows[: k // 2]] = 0.0
    with pytest.raises(ValueError, match="distinct"):
        BlendOffsets(n, lm).start(np.array([9, 9]), pose, frames, np.array([0, 1]))


def test_blend_offsets_end_when_the_cursor_passes_the_blend():
    b = BlendOffsets(4, 2)
    b[np.array([0, 2, 3])] = np.ones((3, 2, 2), np.float32)
    cursor = np.array([BLEND_FRAMES, 0.0, BLEND_FRAMES - 0.5, -3.0], np.float32)
    b.end(cursor, BLEND_FRAMES)
    assert b.slot[0] == 0 and b.slot[2] and b.slot[3]
    assert np.asarray(b)[0].sum() == 0 and np.asarray(b)[2].sum() == 4


def test_a_playing_crowd_holds_offsets_only_for_faces_in_their_blend(builtin_graphs):
    with build_world(load_scene(PLAZA), graphs=builtin_graphs) as w:
        f = w.tables.face
        for _ in range(w.ticks_for(6.0)):
            w.step()
            held = np.flatnonzero(f.offset.slot)
            assert (f.state[held] == FaceState.PLAYING).all()  # an ended clip lets go
            assert len(f.offset.pool) <= max(4 * len(held), START_SLOTS)  # reclaimed
            f.offset.end(f.cursor, BLEND_FRAMES)
            held = np.flatnonzero(f.offset.slot)
            # then every face holding an offset plays its clip's first BLEND_FRAMES
            assert (f.cursor[held] < BLEND_FRAMES).all()
        assert f.offset.nbytes < 0.2 * w.tables.n * f.pose[0].nbytes + 64 * 1024


def test_identities_are_made_at_the_first_read_with_the_eager_bits(builtin_graphs):
    scene = load_scene(PLAZA)
    with build_world(scene, graphs=builtin_graphs) as w:
        looks, life = w.tables.appearance, w.tables.life
        # a world nobody read holds no identity columns
        assert "neutral" not in vars(looks) and "retarget" not in vars(looks)
        assert "height" not in vars(life)
        before = w.tables.nbytes()
        for _ in range(5):
            w.step()
        neutral, retarget = looks.neutral, looks.retarget
        assert neutral.shape == (w.tables.n, 68, 2) and neutral.dtype == np.float32
        assert w.tables.nbytes() >= before + neutral.nbytes + retarget.nbytes - 20 * len(neutral)
        assert np.array_equal(life.height, face_heights(neutral))
        # a recording world makes them at the build: the same bits
        with build_world(scene, graphs=builtin_graphs, record=True) as eager:
            assert "neutral" in vars(eager.face)
            for name in ("neutral", "retarget"):
                assert np.array_equal(getattr(eager.face, name), getattr(looks, name))
            assert np.array_equal(eager.life.height, life.height)
        # retarget folds each face's style (in STYLE's range) into the maps
        plain = fid.retarget_maps(neutral, looks.mean, fid.region_list(68))
        ratio = retarget[:, :, 0, 0] / plain[:, :, 0, 0]
        assert np.all((ratio > 1 - STYLE - 1e-3) & (ratio < 1 + STYLE + 1e-3))


def test_a_crowd_built_and_not_read_holds_under_1500_bytes_a_face(builtin_graphs):
    from sim.bench.bench_crowd import _scene

    scene = _scene(20_000)
    with build_world(scene, graphs=builtin_graphs) as w:
        for _ in range(10):
            w.step()
        per = w.nbytes() / w.tables.n
        assert per < 1500, per
        # pose rows nobody read or wrote are still the zero pages of the build
        play = w.systems["playback"].poses
        untouched = np.flatnonzero(play.unposed)
        assert len(untouched) > 0.5 * w.tables.n
        assert not w.tables.face.pose[untouched].any()
        poses = w.poses  # a reader makes what it reads
        assert poses.shape == (w.tables.n, 68, 2) and np.isfinite(poses).all()
        assert "neutral" in vars(w.tables.appearance) and not play.unposed.any()


def test_hop_reaches_kept_per_pair_are_the_computed_ones(builtin_graphs):
    from sim.motion import idle as im

    motion = im.IdleMotion(builtin_graphs, hop_interval_s=1.0, hold_s=0.3, fps=30.0)
    rng = np.random.default_rng(3)
    nodes = {r: np.zeros(2000, np.int64) for r in motion.names}
    state = motion.start(nodes, rng)
    for r, k in enumerate(motion.n_nodes):
        state.prev[r] = rng.integers(0, k, 2000)
        state.cur[r] = rng.integers(0, k, 2000)
    rows = np.arange(0, 2000, 3)
    want = np.zeros(rows.size, np.float32)
    for r, poses in enumerate(motion._poses):
        reach = im._hop_reach(poses, state.prev[r, rows], state.cur[r, rows])
        np.maximum(want, reach, out=want)
    for _ in range(2):  # computed, then read from the pair tables
        motion._rebase(state, rows)
        assert np.array_equal(state.reach[rows], want)
        assert not state.marked[rows].any() and state.marked[1::3].all()
    assert any(t is not None and (t >= 0).any() for t in motion._reach)


@pytest.mark.parametrize("n", [1, 70_001])
def test_life_draws_block_by_block_give_the_one_shot_bits(n):
    from sim.face import life

    bound = np.array([np.deg2rad(1.4), 0.008, 0.008, 0.006]) * 0.7
    one, blocks = np.random.default_rng(7), np.random.default_rng(7)
    want = [
        (one.uniform(0.3, 1.0, (n, 4, 2)) * bound[None, :, None] / 2).astype(np.float32),
        one.uniform(0, 2 * np.pi, (n, 4, 2)).astype(np.float32),
    ]
    got = [
        life.uniform32(blocks, 0.3, 1.0, n, bound[:, None] / 2),
        life.uniform32(blocks, 0, 2 * np.pi, n),
    ]
    for w, g in zip(want, got, strict=True):
        assert np.array_equal(w.view(np.int32), g.view(np.int32))
    assert one.random() == blocks.random()  # the stream goes on where it did
