"""Per-region lags and re-peaked versions (issue 11, variety in time): faces that take
one clip in the same tick each play their own version of it.

The pure parts on numbers; ``Synthesizer.repeak`` on the builtin graphs; the rule
through a scene and a world on the builtin graphs; bad values through the loader.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from sim.assembly import build_world
from sim.data.labels import LABELS
from sim.errors import SceneError
from sim.motion.lags import RegionLags, lag_clip, lag_patterns, lagged_times, speed_bounded
from sim.motion.synth import Synthesizer
from sim.scene import load_scene


def test_lag_patterns_start_one_region_at_once_and_one_at_the_most():
    lags = lag_patterns(16, 5, 6, np.random.default_rng(0))
    assert lags.shape == (16, 5) and lags.dtype == np.int64
    assert (lags[0] == 0).all()  # pattern 0: the clip as made
    assert (lags[1:].min(axis=1) == 0).all() and (lags[1:].max(axis=1) >= 1).all()
    assert lags.max() <= 6
    assert np.array_equal(lags, lag_patterns(16, 5, 6, np.random.default_rng(0)))
    assert (lag_patterns(4, 5, 0, np.random.default_rng(0)) == 0).all()
    with pytest.raises(ValueError, match="n_patterns >= 1"):
        lag_patterns(0, 5, 3, np.random.default_rng(0))


def test_a_lagged_region_starts_late_and_catches_up_by_the_last_frame():
    t, region_of = 5, np.array([0, 0, 1, -1])  # two regions and one landmark outside
    frames = np.arange(t * 4 * 2, dtype=np.float32).reshape(t, 4, 2)
    out = lag_clip(frames, region_of, np.array([0, 2]))
    assert out.shape == frames.shape and out.dtype == np.float32
    np.testing.assert_array_equal(out[0], frames[0])
    np.testing.assert_array_equal(out[-1], frames[-1])
    np.testing.assert_array_equal(out[:, :2], frames[:, :2])  # region 0: on time
    np.testing.assert_array_equal(out[:, 3], frames[:, 3])  # outside every region
    # region 1 holds 2 frames, then plays the clip in the 2 frames left
    np.testing.assert_array_equal(out[:, 2], frames[[0, 0, 0, 2, 4], 2])
    # between frames: a lag of 1 on 5 frames plays at 4/3 speed
    np.testing.assert_allclose(lagged_times(5, np.array([1]))[:, 0], [0, 0, 4 / 3, 8 / 3, 4])
    np.testing.assert_array_equal(lag_clip(frames, region_of, np.array([0, 0])), frames)


def test_repeak_keeps_the_start_and_ends_on_other_peaks_of_the_label(builtin_graphs):
    synth = Synthesizer(builtin_graphs)
    clip = synth.clip("happiness", np.random.default_rng(1))
    frames, ends = synth.repeak(clip.frames, clip.end_nodes, "happiness", np.random.default_rng(2))
    np.testing.assert_array_equal(frames[0], clip.frames[0])
    happy = LABELS.index("happiness")
    moved = 0
    for name, g in builtin_graphs.regions.items():
        node = ends[name]
        moved += node != clip.end_nodes[name]
        if node != clip.end_nodes[name]:
            assert g.peak[node, happy]
            lm = np.asarray(g.landmarks)
            # the region ends on its new peak's pose, as every clip ends on its nodes'
            np.testing.assert_allclose(
                frames[-1][lm] - frames[-1][lm].mean(0),
                (synth.neutral[lm] + g.disp[node]) - (synth.neutral[lm] + g.disp[node]).mean(0),
                atol=1e-3,
            )
    assert moved >= 2
    same, _ = synth.repeak(clip.frames, clip.end_nodes, "happiness", np.random.default_rng(2))
    np.testing.assert_array_equal(same, frames)  # the draws come from the caller's rng
    back, ends0 = synth.repeak(clip.frames, clip.end_nodes, "neutral", np.random.default_rng(2))
    np.testing.assert_array_equal(back, clip.frames)
    assert ends0 == clip.end_nodes


SCENE = """\
seed: {seed}
tick_rate: 10
duration: 3s
face: {{hold: 200ms, variants: 2, burst_variants: 2{extra}}}
mindmaps:
  folk:
    stimuli:
      gift: {{happiness: 0.9}}
    actions:
      smile: {{label: happiness, emotion: happiness, weight: 0.9}}
crowds:
  - name: folk
    count: 24
    mindmap: folk
    layout: grid
    center: [0, 0]
    size: [30, 30]
    personality: {{happiness: 0.2}}
"""


def _world(tmp_path, builtin_graphs, *, seed=3, extra=""):
    path = tmp_path / "lags.yaml"
    path.write_text(textwrap.dedent(SCENE.format(seed=seed, extra=extra)))
    return build_world(load_scene(path), graphs=builtin_graphs)


def _react(world, ticks=12):
    """The clips 24 faces took for one stimulus, and their poses over ``ticks`` ticks."""
    for row in range(len(world.names)):
        world.send_stimulus(row, "gift")
    world.step()
    # a clip is made when its face's latency is nearly over: step until all have one
    for _ in range(20):
        if (world.tables.face.clip_id >= 0).all():
            break
        world.step()
    cid = world.tables.face.clip_id.copy()
    poses = []
    for _ in range(ticks):
        world.step()
        poses.append(world.poses.copy())
    return cid, np.stack(poses, 1)


def test_faces_that_share_a_clip_in_a_tick_each_play_their_own_version(tmp_path, builtin_graphs):
    world = _world(tmp_path, builtin_graphs)
    try:
        cid, poses = _react(world)
        store = world.store
        # 24 faces, 2 variants: without lags they would share 2 clips; with 16 lag
        # patterns every face has a clip of its own
        assert len(set(cid.tolist())) == 24
        assert world.systems["synthesis"].clips_lagged == 22
        # a version keeps its clip's length: what the crowd does, and when, is unchanged
        assert len(set(store.lengths[cid].tolist())) <= 2
    finally:
        world.close()
    again = _world(tmp_path, builtin_graphs)
    try:
        cid2, poses2 = _react(again)
    finally:
        again.close()
    assert np.array_equal(cid, cid2) and np.array_equal(poses, poses2)  # same seed
    other = _world(tmp_path, builtin_graphs, seed=4)
    try:
        _, poses3 = _react(other)
    finally:
        other.close()
    assert not np.array_equal(poses, poses3)


def test_region_lag_0_switches_lags_off(tmp_path, builtin_graphs):
    world = _world(tmp_path, builtin_graphs, extra=", region_lag: 0")
    try:
        cid, _ = _react(world, ticks=1)
        assert len(set(cid.tolist())) == 2  # the two variants, shared
        assert world.systems["synthesis"].clips_lagged == 0
    finally:
        world.close()


@pytest.mark.parametrize(
    "extra,expected",
    [
        (", region_lag: 2s", r"region_lag: expected a time from 0 to 1s, got 2s"),
        (", region_lag: often", "region_lag"),
        (", lag_patterns: 0", r"lag_patterns: expected an integer >= 1"),
        (", lag_patterns: 1000", r"lag_patterns: expected an integer <= 256"),
    ],
)
def test_bad_lag_values_name_the_line(tmp_path, extra, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(textwrap.dedent(SCENE.format(seed=1, extra=extra)))
    with pytest.raises(SceneError, match=rf"bad.yaml:4:\d+: .*{expected}"):
        load_scene(path)


def test_lag_clip_is_the_interpolation_written_out_bit_for_bit():
    # the interpolation as first written: (T * L, 2) float rows gathered, weights (T, L, 1)
    rng = np.random.default_rng(6)
    region_of = np.array([0, 0, 1, 2, -1, 2, 1])
    for n, lags in ((9, [0, 3, 1]), (30, [2, 0, 7]), (4, [1, 1, 0])):
        frames = rng.normal(size=(n, 7, 2)).astype(np.float32)
        s = lagged_times(n, np.array(lags))
        at = s[:, np.maximum(region_of, 0)]
        at[:, region_of < 0] = np.arange(n, dtype=np.float64)[:, None]
        i0 = np.minimum(at.astype(np.int64), n - 2)
        w = (at - i0).astype(np.float32)[..., None]
        rows = frames.reshape(-1, 2)
        flat0 = i0 * 7 + np.arange(7)
        a = rows[flat0]
        want = a + (rows[flat0 + 7] - a) * w
        want[0], want[-1] = frames[0], frames[-1]
        np.testing.assert_array_equal(lag_clip(frames, region_of, np.array(lags)), want)


def test_region_lags_apply_is_lag_clip_with_its_indices_kept():
    rng = np.random.default_rng(5)
    region_of = np.array([0, 0, 1, 2, -1, 2])
    lags = RegionLags(lag_patterns(8, 3, 4, rng), region_of)
    for n in (2, 3, 9, 9, 30):
        frames = rng.normal(size=(n, 6, 2)).astype(np.float32)
        for p in range(len(lags)):
            want = lag_clip(frames, region_of, lags.patterns[p])
            np.testing.assert_array_equal(lags.apply(frames, p), want)


def test_lags_are_cut_so_that_catching_up_never_outruns_the_speed_cap():
    # 4 px over 4 frames (1 px/frame): a lag of 2 would double the speed
    assert speed_bounded(np.array([2, 2]), np.array([1.0, 0.0]), 5, 1.5).tolist() == [1, 2]
    assert speed_bounded(np.array([3]), np.array([2.0]), 5, 1.5).tolist() == [0]
    frames = np.zeros((5, 2, 2), np.float32)
    frames[:, :, 0] = np.arange(5, dtype=np.float32)[:, None]  # both landmarks 1 px/frame
    lags = RegionLags(np.array([[0, 0], [0, 2]]), np.array([0, 1]), cap=1.5)
    out = lags.apply(frames, 1)
    speed = np.abs(np.diff(out[:, 1, 0]))
    assert speed.max() <= 1.5 and speed.max() > 1.0  # lagged by 1 frame, not 2
    np.testing.assert_array_equal(out[[0, -1]], frames[[0, -1]])


def test_capped_lags_use_each_regions_own_fastest_landmark():
    # regions 0 and 2 hold landmarks, region 1 none, one landmark is outside every region
    rng = np.random.default_rng(8)
    region_of = np.array([2, 0, -1, 2, 0])
    patterns = lag_patterns(8, 3, 4, rng)
    lags = RegionLags(patterns, region_of, cap=0.8)
    for n in (3, 9, 30):
        frames = np.cumsum(rng.normal(0, 0.3, (n, 5, 2)), axis=0).astype(np.float32)
        step = np.linalg.norm(np.diff(frames.astype(np.float64), axis=0), axis=-1)  # (T-1, L)
        fastest = np.array([step[:, region_of == r].max(initial=0.0) for r in range(3)])
        for p in range(len(lags)):
            want = lag_clip(frames, region_of, speed_bounded(patterns[p], fastest, n, 0.8))
            np.testing.assert_allclose(lags.apply(frames, p), want, atol=1e-6)


def test_apply_into_a_store_reserve_with_kept_speeds_is_the_same_bits():
    from sim.frames import FrameStore

    rng = np.random.default_rng(11)
    region_of = np.array([2, 0, -1, 2, 0, 1])
    for cap in (None, 0.8):
        lags = RegionLags(lag_patterns(8, 3, 4, rng), region_of, cap=cap)
        store = FrameStore(6, ("a",), capacity=8)  # reserves grow the store
        for n in (2, 3, 9, 30):
            frames = np.cumsum(rng.normal(0, 0.3, (n, 6, 2)), axis=0).astype(np.float32)
            speeds = lags.region_speeds(frames) if n >= 2 else None
            for p in range(len(lags)):
                want = lags.apply(frames, p)
                got = lags.apply(frames, p, out=store.reserve(n), speeds=speeds)
                cid = store.commit(n, {"a": p}, "x")
                np.testing.assert_array_equal(got, want)
                np.testing.assert_array_equal(store.frames[store.offsets[cid] :][:n], want)
                assert store.end[cid].tolist() == [p] and store.lengths[cid] == n


def test_versions_stay_under_the_synthesisers_speed_cap(builtin_graphs):
    synth = Synthesizer(builtin_graphs)
    rng = np.random.default_rng(3)
    lags = RegionLags(
        lag_patterns(16, 5, 6, np.random.default_rng(4)), synth.landmark_regions, synth.max_speed
    )
    for i in range(40):
        clip = synth.clip(("happiness", "fear", "surprise", "anger")[i % 4], rng)
        frames, _ = synth.repeak(clip.frames, clip.end_nodes, clip.label, rng)
        version = lags.apply(frames, 1 + i % 15)
        step = np.sqrt((np.diff(version, axis=0) ** 2).sum(-1)).max()
        assert step <= synth.max_speed * 1.0001
