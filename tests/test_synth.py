"""Synthesis on the built-in database's graphs: the properties issue 4 asks for."""

from __future__ import annotations

import numpy as np
import pytest

from sim.data.labels import EMOTIONS, LABELS
from sim.errors import SynthesisError
from sim.motion.classify import LabelClassifier
from sim.motion.evaluate import frame_speeds, region_peak_frames
from sim.motion.graph import MotionGraphs
from sim.motion.synth import Synthesizer


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    from sim.data.builtin import generate
    from sim.data.prepare import prepare
    from sim.motion.cache import cached_build
    from sim.motion.graph import BuildParams

    mp = pytest.MonkeyPatch()
    mp.setenv("CROWDFACE_CACHE", str(tmp_path_factory.mktemp("cache")))
    prepared = prepare(generate("builtin", 0))
    graphs = cached_build(prepared, BuildParams(compression=0.9, seed=0))
    mp.undo()
    regions = {n: g.landmarks for n, g in graphs.regions.items()}
    clf = LabelClassifier.from_db(prepared, regions, graphs.neutral)
    return prepared, graphs, Synthesizer(graphs), clf


def _mean_diff(a: np.ndarray, b: np.ndarray) -> float:
    """Mean landmark distance as played: the shorter clip holds its last frame."""
    n = max(len(a), len(b))
    pa = np.concatenate([a, np.repeat(a[-1:], n - len(a), 0)])
    pb = np.concatenate([b, np.repeat(b[-1:], n - len(b), 0)])
    return float(np.linalg.norm(pa - pb, axis=-1).mean())


def test_clip_shape_paths_and_absolute_landmarks(setup):
    _, graphs, synth, _ = setup
    clip = synth.clip("happiness", np.random.default_rng(0))
    assert clip.frames.dtype == np.float32 and clip.frames.shape[1:] == (68, 2)
    assert clip.label == "happiness" and clip.kind == "neutral-to-peak"
    np.testing.assert_allclose(clip.frames[0], graphs.neutral, atol=1e-4)  # from the source
    for name, g in graphs.regions.items():
        assert clip.paths[name][0] == 0 and clip.end_nodes[name] == clip.paths[name][-1]
        end = graphs.neutral[g.landmarks] + g.disp[clip.end_nodes[name]]
        np.testing.assert_allclose(clip.frames[-1, g.landmarks], end, atol=1e-3)


def test_landmarks_outside_every_region_stay_neutral(setup):
    _, graphs, _, _ = setup
    only_mouth = MotionGraphs(
        regions={"mouth": graphs.regions["mouth"]},
        neutral=graphs.neutral,
        n_landmarks=68,
        params=graphs.params,
        db_hash=graphs.db_hash,
    )
    clip = Synthesizer(only_mouth).clip("surprise", np.random.default_rng(1))
    outside = np.setdiff1d(np.arange(68), graphs.regions["mouth"].landmarks)
    assert np.array_equal(
        clip.frames[:, outside],
        np.broadcast_to(graphs.neutral[outside], clip.frames[:, outside].shape),
    )
    assert np.abs(clip.frames[-1, 48:] - graphs.neutral[48:]).max() > 1.0


def test_same_rng_same_clip_two_seeds_differ_yet_keep_the_label(setup):
    """Pair by pair at 90% compression (the crowd's default): for every label >= 75% of
    seed pairs differ by >= 0.5 px (87-100% over 300 pairs, by label; 54-96% before
    still regions swapped peaks, durations followed the chosen peaks and onsets were
    warped), the median pair by >= 0.6 px, and every clip keeps its label."""
    _, _, synth, clf = setup
    for label in EMOTIONS:
        a = synth.clip(label, np.random.default_rng(7))
        b = synth.clip(label, np.random.default_rng(7))
        assert np.array_equal(a.frames, b.frames) and a.end_nodes == b.end_nodes
        d, ends = [], []
        for seed in range(80):
            c = synth.clip(label, np.random.default_rng(seed))
            e = synth.clip(label, np.random.default_rng(seed + 1000))
            d.append(_mean_diff(c.frames, e.frames))
            ends += [c.frames[-1], e.frames[-1]]
        assert clf.predict(np.stack(ends)) == [label] * len(ends)
        assert np.mean(np.array(d) >= 0.5) >= 0.75, (label, sorted(d))
        assert np.median(d) >= 0.6, (label, sorted(d))


def test_two_seeds_differ_pair_by_pair_on_finer_graphs(setup, tmp_path_factory):
    """At 78% compression (peak nodes stay close to the samples' own peaks) >= 90% of
    seed pairs differ by >= 0.5 px for every label (95-100% over 300 pairs)."""
    from sim.motion.cache import cached_build
    from sim.motion.graph import BuildParams

    prepared, _, _, clf = setup
    mp = pytest.MonkeyPatch()
    mp.setenv("CROWDFACE_CACHE", str(tmp_path_factory.mktemp("cache78")))
    try:
        synth = Synthesizer(cached_build(prepared, BuildParams(compression=0.78, seed=0)))
    finally:
        mp.undo()
    for label in EMOTIONS:
        d = []
        for seed in range(40):
            c = synth.clip(label, np.random.default_rng(seed))
            e = synth.clip(label, np.random.default_rng(seed + 1000))
            d.append(_mean_diff(c.frames, e.frames))
            assert clf.predict(np.stack([c.frames[-1], e.frames[-1]])) == [label, label]
        assert np.mean(np.array(d) >= 0.5) >= 0.9, (label, sorted(d))


def test_regions_starting_on_a_label_peak_vary_too(setup):
    """A region whose nearest peak of the label is the source (a region some samples
    leave still) is swapped to the label's other peaks too, peaking with the rest."""
    _, graphs, synth, clf = setup
    regions = {n: g.landmarks for n, g in graphs.regions.items()}
    checked = 0
    for label in EMOTIONS:
        k = LABELS.index(label)
        base = synth.clip(label, None, variation=False)
        still = [r for r, p in base.paths.items() if p.size == 1]
        for seed in range(20):
            clip = synth.clip(label, np.random.default_rng(seed))
            assert np.ptp(region_peak_frames(clip.frames, graphs.neutral, regions)) <= 2
            for r in still:
                g = graphs.regions[r]
                end = clip.end_nodes[r]
                assert g.peak[end, k]
                np.testing.assert_allclose(
                    clip.frames[-1, g.landmarks],
                    graphs.neutral[g.landmarks] + g.disp[end],
                    atol=1e-3,
                )
                checked += end != base.end_nodes[r]
    assert checked >= 20  # anger's and fear's nose, contempt's eyebrows ... (0 before)


def test_varied_durations_spread_like_the_database(setup):
    """Durations come from the chosen peaks (another sample's version of the expression
    brings that sample's onset length) plus the normal draw: their spread per label is
    close to the spread of the database's samples (>= 60%; 85-105% on builtin)."""
    prepared, _, synth, _ = setup
    for label in EMOTIONS:
        real = [s.n_frames for s in prepared.sequences if s.label == label and not s.reversed]
        ours = [synth.clip(label, np.random.default_rng(s)).n_frames for s in range(100)]
        assert np.std(ours) >= 0.6 * np.std(real), (label, np.std(ours), np.std(real))


def test_variation_off_is_deterministic_and_the_base(setup):
    _, _, synth, _ = setup
    a = synth.clip("fear", np.random.default_rng(1), variation=False)
    b = synth.clip("fear", np.random.default_rng(2), variation=False)
    assert np.array_equal(a.frames, b.frames)
    a.frames[0, 0, 0] += 100  # a returned clip is the caller's to change
    assert not np.array_equal(a.frames, synth.clip("fear", None, variation=False).frames)


def test_label_accuracy_with_variation(setup):
    _, _, synth, clf = setup
    rng = np.random.default_rng(3)
    want = [lab for lab in EMOTIONS for _ in range(15)]
    got = clf.predict(np.stack([synth.clip(lab, rng).frames[-1] for lab in want]))
    assert np.mean([a == b for a, b in zip(got, want, strict=True)]) >= 0.95


def test_no_pose_jumps_and_region_peaks_together(setup):
    prepared, graphs, synth, _ = setup
    db_speed = np.percentile(
        np.concatenate(
            [frame_speeds(s.frames).ravel() for s in prepared.sequences if not s.reversed]
        ),
        99.9,
    )
    regions = {n: g.landmarks for n, g in graphs.regions.items()}
    rng = np.random.default_rng(4)
    for label in EMOTIONS:
        for _ in range(10):
            clip = synth.clip(label, rng)
            assert frame_speeds(clip.frames).max() < db_speed
            peaks = region_peak_frames(clip.frames, graphs.neutral, regions)
            assert np.ptp(peaks) <= 2, (label, peaks)
        for other in EMOTIONS:  # transitions and returns stay as smooth
            if other != label:
                p2p = synth.clip(other, rng, start=clip.end_nodes)
                back = synth.to_neutral(p2p.end_nodes, rng)
                assert frame_speeds(p2p.frames).max() < db_speed
                assert frame_speeds(back.frames).max() < db_speed


def test_sequencing_peak_to_peak_to_neutral_and_hint(setup):
    _, graphs, synth, clf = setup
    rng = np.random.default_rng(5)
    fear = synth.clip("fear", rng)
    surprise = synth.clip("surprise", rng, start=fear.end_nodes)
    assert surprise.kind == "peak-to-peak"
    np.testing.assert_allclose(surprise.frames[0], fear.frames[-1], atol=1e-3)  # no jump
    assert clf.predict(surprise.frames[-1:]) == ["surprise"]
    back = synth.to_neutral(surprise.end_nodes, rng)
    assert back.kind == "to-neutral" and back.label == "neutral"
    assert set(back.end_nodes.values()) == {0}
    np.testing.assert_allclose(back.frames[0], surprise.frames[-1], atol=1e-3)
    np.testing.assert_allclose(back.frames[-1], graphs.neutral, atol=1e-3)
    assert synth.clip("neutral", rng, start=surprise.end_nodes).kind == "to-neutral"
    full = synth.clip("happiness", None, variation=False)
    hint = synth.hint("happiness", None, variation=False)
    assert hint.kind == "hint" and hint.end_nodes == synth.source_nodes()
    np.testing.assert_allclose(hint.frames[-1], graphs.neutral, atol=1e-3)
    reach = np.linalg.norm(hint.frames - graphs.neutral, axis=-1).mean(axis=1).max()
    assert 0.05 < reach < np.linalg.norm(full.frames[-1] - graphs.neutral, axis=-1).mean()


def test_repeated_requests_reuse_cached_trees(setup):
    _, graphs, _, _ = setup
    synth = Synthesizer(graphs)
    rng = np.random.default_rng(6)
    for _ in range(20):
        synth.clip("anger", rng)
    assert all(r.paths.dijkstra_runs == 1 for r in synth._regions)


def test_errors(setup):
    _, _, synth, _ = setup
    with pytest.raises(SynthesisError, match="unknown label 'joy'"):
        synth.clip("joy", np.random.default_rng(0))
    with pytest.raises(SynthesisError, match=r"unknown node 10000 in region 'mouth'"):
        synth.clip("anger", np.random.default_rng(0), start={"mouth": 10000})
    with pytest.raises(SynthesisError, match=r"unknown region\(s\) 'lips'"):
        synth.clip("anger", np.random.default_rng(0), start={"lips": 0})
    with pytest.raises(SynthesisError, match="needs a random generator"):
        synth.clip("anger", None)
    with pytest.raises(SynthesisError, match="hint fraction"):
        synth.hint("anger", None, fraction=0.0)


def test_clip_from_an_idle_hop_is_neutral_to_peak(setup):
    from sim.motion.idle import IdleMotion

    _, graphs, synth, clf = setup
    idle = IdleMotion(graphs, hop_interval_s=0.3, hold_s=0.1, fps=30)
    rng = np.random.default_rng(11)
    state = idle.start({r: np.zeros(4, np.int64) for r in graphs.regions}, rng)
    anchor = np.zeros((len(graphs.regions), 4), np.int64)
    for _ in range(40):
        idle.advance(state, np.ones(4, bool), 1 / 30, rng, anchor=anchor)
    nodes = idle.nodes(state)
    start = {r: int(v[0]) for r, v in nodes.items()}
    assert start != synth.source_nodes()
    clip = synth.clip("happiness", rng, start=start)
    assert clip.kind == "neutral-to-peak"
    assert clf.predict(clip.frames[-1:]) == ["happiness"]
    for name, g in graphs.regions.items():
        pose = graphs.neutral[g.landmarks] + g.disp[start[name]]
        np.testing.assert_allclose(clip.frames[0, g.landmarks], pose, atol=1e-3)
