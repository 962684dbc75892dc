"""Preparation (paper sec. 4): head motion removal, Procrustes, cleaning, reduce, reversal."""

from __future__ import annotations

import numpy as np
import pytest

from sim.data.builtin import generate_with_truth
from sim.data.prepare import (
    STABLE_LANDMARKS,
    align_regions,
    prepare,
    remap_regions,
    remove_head_motion,
)
from sim.data.procrustes import Similarity, apply_similarity, fit_similarity
from sim.data.sequence import MotionDB, Sequence
from sim.errors import DatabaseError, InputError
from sim.motion.regions import DEFAULT_REGIONS, check_regions

MOUTH = np.arange(48, 68)
JAW = np.arange(0, 17)
BROWS = np.arange(17, 27)


def _face(rng: np.random.Generator) -> np.ndarray:
    """A rough iBUG-68 face (68, 2) around (320, 245), with per-subject proportions."""
    w, h = rng.uniform(0.9, 1.1, 2)
    jaw_a = np.linspace(np.pi, 0.0, 17)
    jaw = np.stack([150 * w * np.cos(jaw_a), 10 + 170 * h * np.sin(jaw_a)], 1)
    brow = np.stack([np.linspace(-120, -30, 5), -75 - 12 * np.sin(np.linspace(0, np.pi, 5))], 1)
    brows = np.concatenate([brow, brow[::-1] * [-1, 1]])
    nose = np.concatenate(
        [
            np.stack([np.zeros(4), np.linspace(-50, 10, 4)], 1),
            np.stack([np.linspace(-25, 25, 5), 25 + 5 * np.abs(np.linspace(-2, 2, 5))], 1),
        ]
    )
    eye_a = np.linspace(np.pi, -np.pi, 7)[:-1]
    eye = np.stack([30 * np.cos(eye_a), 12 * np.sin(eye_a) - 45], 1)
    eyes = np.concatenate([eye - [70 * w, 0], eye[[3, 2, 1, 0, 5, 4]] * [-1, 1] + [70 * w, 0]])
    outer_a = np.linspace(np.pi, -np.pi, 13)[:-1]
    inner_a = np.linspace(np.pi, -np.pi, 9)[:-1]
    mouth = np.concatenate(
        [
            np.stack([60 * w * np.cos(outer_a), 85 + 22 * np.sin(outer_a)], 1),
            np.stack([42 * w * np.cos(inner_a), 85 + 8 * np.sin(inner_a)], 1),
        ]
    )
    pts = np.concatenate([jaw, brows, nose, eyes, mouth]) + [320.0, 245.0]
    return pts + rng.normal(0.0, 1.5, pts.shape)


def _expression(neutral: np.ndarray, n_frames: int, amount: float = 1.0) -> np.ndarray:
    """Smile + jaw drop + brow raise with sigmoid timing; stable landmarks do not move."""
    s = 1.0 / (1.0 + np.exp(-(np.arange(n_frames) - n_frames / 2) / (n_frames / 10)))
    disp = np.zeros_like(neutral)
    disp[MOUTH, 0] = 14.0 * np.sign(neutral[MOUTH, 0] - neutral[MOUTH, 0].mean())
    disp[MOUTH, 1] = 12.0
    disp[JAW[4:13], 1] = 20.0
    disp[BROWS, 1] = -8.0
    return neutral + amount * s[:, None, None] * disp


def _head(n_frames: int, rng: np.random.Generator, size: float = 1.0) -> Similarity:
    """A smooth per-frame head similarity about the face centre (frame 0 included)."""
    ph = rng.uniform(0, 2 * np.pi, 4)
    u = np.linspace(0, 1, n_frames)
    rot = size * 0.06 * np.sin(2 * np.pi * u + ph[0])
    scale = 1.0 + size * 0.04 * np.sin(2 * np.pi * u + ph[1])
    shift = size * 12.0 * (np.sin(3 * u + ph[2]) + 1j * np.cos(2 * u + ph[3]))
    c = scale * np.exp(1j * rot)
    centre = 320 + 245j
    return Similarity(c=c, t=centre - c * centre + shift)


def _db(rng, n_seq=6, lengths=(12, 20), head=1.0):
    seqs, clean = [], []
    for i in range(n_seq):
        n = int(lengths[i % len(lengths)])
        e = _expression(_face(rng), n)
        clean.append(e)
        frames = apply_similarity(_head(n, rng, head), e)
        seqs.append(Sequence(frames, "happiness", f"S{i // 2:03d}", f"test/{i}"))
    return MotionDB(seqs, {"spec": "test"}), clean


def _rms(a, b) -> float:
    return float(np.sqrt(((np.asarray(a) - np.asarray(b)) ** 2).sum(-1).mean()))


def test_similarity_fit_is_exact_and_batched():
    rng = np.random.default_rng(0)
    src = rng.normal(0, 50, (7, 3, 68, 2))
    c = rng.uniform(0.8, 1.2, (7, 3)) * np.exp(1j * rng.uniform(-1, 1, (7, 3)))
    sim = Similarity(c=c, t=rng.normal(0, 30, (7, 3)) + 1j * rng.normal(0, 30, (7, 3)))
    fit = fit_similarity(src, apply_similarity(sim, src))
    np.testing.assert_allclose(fit.c, sim.c, atol=1e-12)
    np.testing.assert_allclose(fit.t, sim.t, atol=1e-9)
    # A single point or coincident points: translation only, no NaN.
    one = fit_similarity(np.zeros((1, 2)), np.ones((1, 2)))
    assert one.c == 1 and one.t == 1 + 1j


def test_head_motion_is_removed_exactly_and_not_confused_with_a_jaw_drop():
    rng = np.random.default_rng(1)
    expr = _expression(_face(rng), 30, amount=1.5)
    head = _head(30, rng, size=2.0)
    moved = apply_similarity(head, expr)
    out = remove_head_motion(moved, window=0)
    # Per-frame fits: frames come back in frame 0's head pose; the expression is untouched.
    expected = apply_similarity(Similarity(head.c[:1], head.t[:1]), expr)
    assert _rms(moved, expected) > 10.0
    np.testing.assert_allclose(out, expected, atol=1e-8)
    # Fitting the head on every landmark would read the smile and jaw drop as head motion.
    all_points = remove_head_motion(moved, anchors=np.arange(68), window=0)
    assert _rms(all_points, expected) > 1.0
    # Concatenated sequences are each aligned to their own first frame.
    both = remove_head_motion(np.concatenate([moved, moved[5:]]), np.array([30, 25]), window=0)
    np.testing.assert_allclose(both[:30], out, atol=1e-8)
    later = apply_similarity(Similarity(head.c[5:6], head.t[5:6]), expr[5:])
    np.testing.assert_allclose(both[30:], later, atol=1e-8)


def test_anchors_that_move_with_the_expression_are_down_weighted():
    rng = np.random.default_rng(12)
    expr = _expression(_face(rng), 30)
    ramp = np.linspace(0.0, 1.0, 30)[:, None]
    expr[:, 30] += ramp * [0.0, -6.0]  # a nose wrinkle lifts the tip (an anchor)
    expr[:, 29] += ramp * [0.0, -3.0]
    head = _head(30, rng)
    moved = apply_similarity(head, expr)
    expected = apply_similarity(Similarity(head.c[:1], head.t[:1]), expr)
    plain = _rms(remove_head_motion(moved, window=0, reweight=False), expected)
    weighted = _rms(remove_head_motion(moved, window=0), expected)
    assert plain > 0.3
    assert weighted < 0.5 * plain


def test_smoothing_the_head_estimate_beats_tracker_jitter():
    rng = np.random.default_rng(11)
    n = 45
    expr = _expression(_face(rng), n)
    u = np.arange(n) / 30.0  # seconds at 30 fps; head motion well under 1 Hz
    c = (1 + 0.01 * np.sin(2.0 * u)) * np.exp(1j * 0.03 * np.sin(3.0 * u + 1.0))
    head = Similarity(c=c, t=(320 + 245j) * (1 - c) + 3.0 * np.sin(2.5 * u) + 2j * np.cos(u))
    jitter = rng.normal(0.0, 0.5, expr.shape)
    moved = apply_similarity(head, expr + jitter)

    def error(out):  # what is left once frame 0's pose (a constant) is taken out
        fit = fit_similarity((expr + jitter).reshape(-1, 2), out.reshape(-1, 2))
        return _rms(apply_similarity(fit, (expr + jitter).reshape(-1, 2)), out.reshape(-1, 2))

    per_frame = error(remove_head_motion(moved, window=0))
    smoothed = error(remove_head_motion(moved))
    assert smoothed < 0.6 * per_frame
    assert smoothed < 0.25


def test_prepare_removes_translation_rotation_and_scale_of_a_sequence():
    rng = np.random.default_rng(2)
    frames = _expression(_face(rng), 20)
    copies = []
    for ang, s, shift in [(0.0, 1.0, 0j), (0.3, 1.25, 80 - 40j), (-0.2, 0.8, -60 + 25j)]:
        c = s * np.exp(1j * ang)
        copies.append(apply_similarity(Similarity(np.array(c), np.array(shift)), frames))
    db = MotionDB([Sequence(f, "surprise", f"S{i}", f"t/{i}") for i, f in enumerate(copies)])
    out = prepare(db, clean=False, append_reversed=False)
    for seq in out.sequences[1:]:
        np.testing.assert_allclose(seq.frames, out.sequences[0].frames, atol=1e-3)
    # The common frame is the average face's place and size (pixels), not a unit shape.
    np.testing.assert_allclose(out.meta["mean_neutral"], out.sequences[0].frames[0], atol=1e-3)
    assert _rms(out.meta["mean_neutral"], frames[0]) < 0.25 * _rms(copies[1][0], frames[0])


def test_per_region_procrustes_maps_a_transformed_copy_onto_the_original():
    rng = np.random.default_rng(3)
    frames = _expression(_face(rng), 16)
    table = check_regions(DEFAULT_REGIONS)
    warped = frames.copy()
    # Every region moved by its own similarity: a face with other proportions.
    for k, idx in enumerate(table.values()):
        c = np.array((1.0 + 0.05 * k) * np.exp(1j * 0.04 * (k - 2)))
        warped[:, idx] = apply_similarity(Similarity(c, np.array(3.0 * k - 4j)), frames[:, idx])
    mean, c, t = align_regions(np.stack([frames[0], warped[0]]), table)
    a = apply_similarity(Similarity(c[0], t[0]), frames[:, :, None])[..., 0, :]
    b = apply_similarity(Similarity(c[1], t[1]), warped[:, :, None])[..., 0, :]
    np.testing.assert_allclose(b, a, atol=1e-8)
    np.testing.assert_allclose(mean, a[0], atol=1e-8)
    # One whole-face similarity cannot do this: the regions are what makes it work.
    whole = fit_similarity(warped[0], frames[0])
    assert _rms(apply_similarity(whole, warped[0]), frames[0]) > 1.0
    # prepare() does the same within a database.
    db = MotionDB([Sequence(frames, "anger", "A", "a"), Sequence(warped, "anger", "B", "b")])
    out = prepare(db, clean=False, append_reversed=False)
    np.testing.assert_allclose(out.sequences[1].frames, out.sequences[0].frames, atol=1e-3)


def test_prepare_removes_head_motion_of_a_database():
    rng = np.random.default_rng(4)
    db, clean = _db(rng, n_seq=8, head=1.5)
    out = prepare(db, clean=False, append_reversed=False, head_window=0)
    for seq, truth in zip(out.sequences, clean, strict=True):
        # After removing the one (per-region) similarity per sequence that preparation is
        # meant to apply, nothing time-varying is left.
        for idx in check_regions(DEFAULT_REGIONS).values():
            fit = fit_similarity(truth[:, idx].reshape(-1, 2), seq.frames[:, idx].reshape(-1, 2))
            back = apply_similarity(fit, truth[:, idx].reshape(-1, 2))
            assert _rms(back, seq.frames[:, idx].reshape(-1, 2)) < 1e-3
    raw_vs_truth = fit_similarity(db.sequences[0].frames.reshape(-1, 2), clean[0].reshape(-1, 2))
    moved = apply_similarity(raw_vs_truth, db.sequences[0].frames.reshape(-1, 2))
    assert _rms(moved, clean[0].reshape(-1, 2)) > 3.0  # there was head motion to remove


def test_cleaning_groups_lengths_and_denoises():
    rng = np.random.default_rng(5)
    faces = [_expression(_face(rng), n) for n in (10, 17, 17, 33)]
    noisy = [f + rng.normal(0, 0.6, f.shape) for f in faces]
    db = MotionDB([Sequence(f, "fear", f"S{i}", f"n/{i}") for i, f in enumerate(noisy)])
    raw = prepare(db, clean=False, append_reversed=False)
    cleaned = prepare(db, clean=True, append_reversed=False)
    ref = prepare(
        MotionDB([Sequence(f, "fear", f"S{i}", f"c/{i}") for i, f in enumerate(faces)]),
        clean=False,
        append_reversed=False,
    )

    # Compare motion (frame minus the sequence's mean) so the alignment's jitter-driven
    # offsets between the noisy and the clean database do not count.
    def motion(s):
        return s.frames - s.frames.mean(axis=0)

    for r, c, t in zip(raw.sequences, cleaned.sequences, ref.sequences, strict=True):
        assert c.frames.shape == r.frames.shape and c.frames.dtype == np.float32
        # A 4-parameter fit of T noisy samples keeps about sqrt(4 / T) of the noise.
        n = len(c.frames)
        assert _rms(motion(c), motion(t)) < np.sqrt(6.0 / n) * _rms(motion(r), motion(t))
        # Every track is now a sigmoid: monotone in time.
        d = np.diff(c.frames.astype(np.float64), axis=0)
        assert ((d >= -1e-3).all(axis=0) | (d <= 1e-3).all(axis=0)).all()


def test_reversed_copies_are_appended():
    rng = np.random.default_rng(6)
    db, _ = _db(rng, n_seq=4)
    out = prepare(db)
    assert len(out) == 8
    fwd, rev = out.sequences[:4], out.sequences[4:]
    for f, r, src in zip(fwd, rev, db.sequences, strict=True):
        assert not f.reversed and r.reversed
        assert (r.label, r.subject) == (f.label, f.subject) == (src.label, src.subject)
        assert r.source == f"{src.source}#reversed" and f.source == src.source
        np.testing.assert_array_equal(r.frames, f.frames[::-1])
    assert out.info() == {**db.info(), "landmarks": 68}
    assert len(prepare(db, append_reversed=False)) == 4
    with pytest.raises(DatabaseError, match="already holds reversed copies"):
        prepare(out)


def test_reduce_keeps_landmarks_and_remaps_regions():
    rng = np.random.default_rng(7)
    db, _ = _db(rng, n_seq=4)
    keep = [48, 54, 51, 57, 36, 39, 42, 45, 30, 17, 26]
    full = prepare(db, clean=False, append_reversed=False)
    red = prepare(db, clean=False, append_reversed=False, reduce=keep)
    assert red.n_landmarks == len(keep)
    np.testing.assert_array_equal(red.meta["landmarks"], keep)
    for f, r in zip(full.sequences, red.sequences, strict=True):
        np.testing.assert_array_equal(r.frames, f.frames[:, keep])
    np.testing.assert_array_equal(red.meta["mean_neutral"], full.meta["mean_neutral"][keep])
    assert red.meta["regions"] == {
        "eyebrows": (9, 10), "eyes": (4, 5, 6, 7), "nose": (8,), "mouth": (0, 1, 2, 3)
    }  # fmt: skip
    assert "jaw" not in red.meta["regions"]  # kept no landmark
    assert remap_regions({"r": [5, 3]}, [3, 9, 5]) == {"r": (0, 2)}
    # Cleaning is per track, so it commutes with the reduction.
    full_c = prepare(db, append_reversed=False)
    red_c = prepare(db, append_reversed=False, reduce=keep)
    np.testing.assert_allclose(red_c.sequences[1].frames, full_c.sequences[1].frames[:, keep])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"reduce": [1, 2, 2]}, "reduce: landmark 2 is listed twice"),
        ({"reduce": [0, 68]}, r"reduce: landmark indices must lie in 0\.\.67, got 0\.\.68"),
        ({"reduce": []}, "reduce: expected at least one landmark index"),
        ({"reduce": [1.5]}, r"reduce: expected landmark indices \(integers\), got 1\.5"),
        ({"anchors": [30]}, "anchors: expected at least 2 anchor landmarks, got 1"),
        ({"head_window": -1}, "head_window: expected a non-negative frame count, got -1"),
        ({"iterations": 0}, "iterations: expected a positive iteration count, got 0"),
        ({"regions": {"mouth": [48, 99]}}, "test: region 'mouth' needs landmark 99, but the"),
        ({"regions": {"mouth": [48, -1]}}, "regions: region 'mouth'"),
    ],
)
def test_bad_options_are_input_errors(kwargs, match):
    db, _ = _db(np.random.default_rng(8), n_seq=2)
    with pytest.raises(InputError, match=match):
        prepare(db, **kwargs)


def test_retarget_starts_every_sample_at_the_mean_neutral():
    db, _ = _db(np.random.default_rng(9), n_seq=5)
    plain = prepare(db, clean=False, append_reversed=False)
    out = prepare(db, clean=False, append_reversed=False, retarget=True)
    for p, s in zip(plain.sequences, out.sequences, strict=True):
        np.testing.assert_allclose(s.frames[0], out.meta["mean_neutral"], atol=1e-3)
        np.testing.assert_allclose(s.frames - s.frames[0], p.frames - p.frames[0], atol=1e-3)


def test_metadata_and_determinism():
    db, _ = _db(np.random.default_rng(10), n_seq=3)
    a, b = prepare(db), prepare(db)
    assert a.content_hash() == b.content_hash()
    assert a.meta["spec"] == "test"
    assert a.meta["mean_neutral"].shape == (68, 2) and a.meta["mean_neutral"].dtype == np.float32
    assert a.meta["prepared"]["anchors"] == list(STABLE_LANDMARKS)
    assert a.meta["regions"]["mouth"] == tuple(range(48, 68))
    # A layout other than 68 points: anchors default to every landmark.
    small = MotionDB([Sequence(s.frames[:, 48:], s.label, s.subject, s.source) for s in db])
    out = prepare(small, regions={"mouth": range(20)})
    assert out.n_landmarks == 20 and out.meta["prepared"]["anchors"] == list(range(20))


def _rigid_residual(truth: np.ndarray, frames: np.ndarray, groups) -> float:
    """RMS (px) of ``frames`` minus the best constant similarity of ``truth`` per group.

    One least-squares similarity per landmark group is fitted over all frames of the
    sequence at once (not per frame), so it can absorb only what is constant in time.
    """
    se = 0.0
    for idx in groups:
        a, b = truth[:, idx].reshape(-1, 2), frames[:, idx].reshape(-1, 2)
        se += ((apply_similarity(fit_similarity(a, b), a) - b) ** 2).sum()
    return float(np.sqrt(se / (truth.shape[0] * truth.shape[1])))


def test_alignment_removes_the_synthetic_head_motion():
    """Rigid residual after preparation <= 0.5 px RMS against the generator's truth.

    Rigid residual of a sequence: fit ONE similarity, constant over all its frames,
    from ``Truth.no_head`` (the same frames without the head motion, tracker jitter
    kept) onto the prepared frames; the residual is the RMS landmark distance (px)
    over all frames and landmarks. Head motion left over varies in time, so a constant
    transform cannot absorb it. Truth and prepared frames carry the same jitter, so
    jitter itself cancels; what remains is the alignment's own error, whose floor is
    the error of a head pose estimated from eight jittery anchors (jitter 0.3-0.6 px).
    Per-region Procrustes applies one intended similarity per region (subject
    normalisation), so the full preparation is measured with one constant similarity
    per sequence and region; head motion removal alone with one per sequence.
    Database RMS = root mean square of the sequences' residuals.
    """
    db, truths = generate_with_truth("builtin", 0)
    out = prepare(db, clean=False, append_reversed=False)
    regions = list(check_regions(DEFAULT_REGIONS).values())
    whole = [np.arange(68)]
    raw, stage1, full = [], [], []
    lengths = np.array([s.n_frames for s in db.sequences])
    heads = remove_head_motion(np.concatenate([s.frames for s in db.sequences]), lengths)
    heads = np.split(heads, np.cumsum(lengths)[:-1])
    for seq, tr, head, prep in zip(db.sequences, truths, heads, out.sequences, strict=True):
        truth = tr.no_head.astype(np.float64)
        raw.append(_rigid_residual(truth, seq.frames.astype(np.float64), whole))
        stage1.append(_rigid_residual(truth, head, whole))
        full.append(_rigid_residual(truth, prep.frames.astype(np.float64), regions))

    def rms(x):
        return float(np.sqrt(np.mean(np.square(x))))

    # The test can fail: before preparation the head motion is above the bar.
    assert rms(raw) > 0.6
    assert rms(stage1) <= 0.5 and max(stage1) <= 0.5
    assert rms(full) <= 0.5 and max(full) <= 0.5
    assert rms(full) < 0.5 * rms(raw)


def test_real_tracker_output_prepares(real_data):
    from sim.data.spec import load_db

    db = load_db(f"openface:{real_data}")
    out = prepare(db)
    assert len(out) == 2 * len(db)
    for seq, src in zip(out.sequences[: len(db)], db.sequences, strict=True):
        assert seq.frames.shape == src.frames.shape and np.isfinite(seq.frames).all()
    width = {
        s.source.rsplit("/", 1)[-1]: s.frames[:, 54, 0] - s.frames[:, 48, 0]
        for s in out.sequences
        if not s.reversed
    }
    for clip in ("pyfeat_news_008.csv", "pyfeat_news_010.csv"):  # the smiles stay smiles
        w = width[clip]
        assert w[-1] > 1.1 * w[0]
        assert (np.diff(w) >= -1e-3).all()  # cleaned: the widening is monotone
