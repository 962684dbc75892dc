"""Segmentation of long tracks into expression episodes (numeric core, in-process).

Generated long tracks with known episodes: AU columns (py-feat style, 0-1) made from
the EMFACS prototypes with a per-AU neutral level and noise, and landmark tracks made
from built-in faces (neutral + curve * (peak - neutral)) with jitter and head motion.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim.data.faceframe import EXPRESSIVE, iod
from sim.data.prototypes import PROTOTYPE_AUS, PROTOTYPES
from sim.data.segment import (
    LANDMARK_UNIT,
    SegmentOptions,
    find_episodes,
    segment_arrays,
)
from sim.errors import DatabaseError

OPTS = SegmentOptions()


def bump(t: int, onset: int, rise: int, fall: int) -> np.ndarray:
    """(t,) 0 -> 1 (smoothstep over ``rise`` frames) -> 0 (over ``fall``); apex at onset+rise."""
    x = np.arange(t, dtype=np.float64)
    up = np.clip((x - onset) / rise, 0, 1)
    down = np.clip((x - onset - rise) / fall, 0, 1)
    s = lambda u: u * u * (3 - 2 * u)  # noqa: E731
    return np.where(x <= onset + rise, s(up), 1 - s(down))


def truth(curve: np.ndarray, neutral: float) -> tuple[int, int, int]:
    """start (last near-neutral frame before the apex), apex, end of a noiseless curve."""
    apex = int(np.argmax(curve))
    calm = np.flatnonzero(curve <= neutral)
    return int(calm[calm < apex].max()), apex, int(calm[calm > apex].min())


#: (label, onset, rise, fall, peak intensity)
EPISODES = [
    ("happiness", 40, 12, 15, 0.8),
    ("sadness", 120, 20, 25, 0.7),
    ("surprise", 210, 8, 12, 0.9),
    ("anger", 290, 15, 15, 0.75),
    ("disgust", 370, 10, 20, 0.8),
    ("fear", 450, 10, 14, 0.85),
]
T = 540


@pytest.fixture(scope="module")
def face():
    from sim.data.builtin import generate

    return generate("builtin", 0)


def au_track(rng: np.random.Generator):
    """AU columns of the EPISODES, their truth, and a still face with jitter."""
    aus = sorted({*PROTOTYPE_AUS, 25, 43})
    col = {au: k for k, au in enumerate(aus)}
    intensity = rng.uniform(0.0, 0.35, len(aus)) + 0.02 * rng.standard_normal((T, len(aus)))
    truths = []
    for label, onset, rise, fall, peak in EPISODES:
        curve = peak * bump(T, onset, rise, fall)
        for group in PROTOTYPES[label]:
            intensity[:, col[group[0]]] += curve
        truths.append((label, *truth(curve, OPTS.neutral)))
    columns = {f"AU{au:02d}": np.clip(intensity[:, k], 0, 1) for au, k in col.items()}
    return columns, truths


def test_generated_au_track_episodes_within_two_frames_and_labelled(face):
    rng = np.random.default_rng(7)
    columns, truths = au_track(rng)
    neutral = face.sequences[0].frames[0]
    frames = neutral + 0.4 * rng.standard_normal((T, 68, 2))
    seg = segment_arrays(frames, columns, OPTS)
    assert seg.mode == "aus"
    assert len(seg.episodes) == len(truths), [e.as_dict() for e in seg.episodes]
    for ep, (label, start, apex, end) in zip(seg.episodes, truths, strict=True):
        assert ep.label == label, (ep.as_dict(), label)
        assert abs(ep.start - start) <= 2, (ep.as_dict(), start)
        assert abs(ep.apex - apex) <= 2, (ep.as_dict(), apex)
        assert abs(ep.end - end) <= 2, (ep.as_dict(), end)
        assert 0.0 < ep.confidence <= 1.0


def test_openface_scale_au_columns_give_the_same_episodes(face):
    """OpenFace ``AUxx_r`` is 0-5; the same track on that scale segments the same."""
    columns, _ = au_track(np.random.default_rng(7))
    frames = np.repeat(face.sequences[0].frames[:1], T, axis=0)
    a = segment_arrays(frames, columns, OPTS)
    b = segment_arrays(frames, {f"{k}_r": 5.0 * v for k, v in columns.items()}, OPTS)
    assert [e.as_dict() for e in a.episodes] == [e.as_dict() for e in b.episodes]


def landmark_track(face, rng: np.random.Generator):
    """One subject's happiness and surprise peaks played as episodes, with head motion."""
    subject = face.sequences[0].subject
    seqs = {s.label: s for s in face.sequences if s.subject == subject}
    if not {"happiness", "surprise"} <= seqs.keys():
        seqs = {s.label: s for s in face.sequences}
    neutral = seqs["happiness"].frames[0].astype(np.float64)
    frames = np.repeat(neutral[None], T, axis=0)
    truths = []
    unit = LANDMARK_UNIT * iod(neutral)
    plan = [("happiness", 60, 12, 15), ("surprise", 200, 8, 10), ("happiness", 380, 20, 20)]
    for label, onset, rise, fall in plan:
        seq = seqs[label].frames.astype(np.float64)
        delta = seq[-1] - seq[0]
        curve = bump(T, onset, rise, fall)
        frames += curve[:, None, None] * delta
        peak = max(np.linalg.norm(delta[s], axis=-1).mean() for s in EXPRESSIVE.values()) / unit
        truths.append((label, *truth(curve * peak, OPTS.neutral)))
    # slow in-plane head motion (2 degrees, a few px) and tracker jitter
    angle = np.radians(2.0) * np.sin(np.arange(T) / 40.0)
    c = (1 + 0.01 * np.sin(np.arange(T) / 55.0)) * np.exp(1j * angle)
    z = frames[..., 0] + 1j * frames[..., 1]
    centre = z.mean(axis=1, keepdims=True)
    z = c[:, None] * (z - centre) + centre + 3.0 * np.sin(np.arange(T) / 30.0)[:, None]
    frames = np.stack([z.real, z.imag], axis=-1) + 0.3 * rng.standard_normal((T, 68, 2))
    return frames, truths


def test_generated_landmark_track_episodes_within_two_frames(face):
    frames, truths = landmark_track(face, np.random.default_rng(3))
    labels = tuple(t[0] for t in truths)
    seg = segment_arrays(frames, {}, SegmentOptions(labels=labels))
    assert seg.mode == "landmarks"
    assert len(seg.episodes) == len(truths), [e.as_dict() for e in seg.episodes]
    for ep, (label, start, apex, end) in zip(seg.episodes, truths, strict=True):
        assert ep.label == label
        assert abs(ep.start - start) <= 2, (ep.as_dict(), start)
        assert abs(ep.apex - apex) <= 2, (ep.as_dict(), apex)
        assert abs(ep.end - end) <= 2, (ep.as_dict(), end)
    unlabelled = segment_arrays(frames, {}, OPTS)
    assert [e.label for e in unlabelled.episodes] == [None] * len(truths)


def test_landmark_labels_must_match_the_episodes(face):
    frames, _ = landmark_track(face, np.random.default_rng(3))
    with pytest.raises(DatabaseError, match=r"1 label\(s\) given for 3 episode\(s\)"):
        segment_arrays(frames, {}, SegmentOptions(labels=("happiness",)), "t.csv")


def test_find_episodes_joins_stretches_without_neutral_between():
    act = np.zeros(40)
    act[5:12] = 0.5
    act[12:14] = 0.2  # dips, but not to neutral
    act[14:20] = 0.8
    assert find_episodes(act, 0.3, 0.12, 3) == [(4, 14, 20)]
    act[12:14] = 0.0
    assert find_episodes(act, 0.3, 0.12, 3) == [(4, 5, 12), (13, 14, 20)]
    assert find_episodes(act, 0.3, 0.12, 7) == [(4, 5, 12)]


@pytest.mark.parametrize(
    ("pairs", "match"),
    [
        ({"on": "1.5"}, r"segment option on: expected in \(0, 1\]"),
        ({"on": "0.3", "neutral": "0.4"}, r"segment option neutral: expected in \[0, on=0.3\)"),
        ({"min_frames": "0"}, "segment option min_frames"),
        ({"max_rotation": "120"}, "segment option max_rotation"),
        ({"mode": "magic"}, "segment option mode: expected one of auto, aus, landmarks"),
        ({"onn": "0.3"}, "unknown segment option 'onn'"),
        ({"on": "high"}, "segment option on: expected a number, got 'high'"),
        ({"labels": "happiness/elation"}, "unknown label 'elation'"),
    ],
)
def test_bad_options_name_the_field(pairs, match):
    with pytest.raises(DatabaseError, match=match):
        SegmentOptions.parse(pairs, "SPEC 'openface:x.csv'")


def test_too_few_frames_and_aus_mode_without_aus(face):
    frames = np.repeat(face.sequences[0].frames[:1], 12, axis=0)
    with pytest.raises(DatabaseError, match="too few frames to segment: 5"):
        segment_arrays(frames[:5], {}, OPTS, "short.csv")
    with pytest.raises(DatabaseError, match="segment mode aus: the track has no AU"):
        segment_arrays(frames, {}, SegmentOptions(mode="aus"), "t.csv")


def test_same_track_same_episodes():
    columns, _ = au_track(np.random.default_rng(11))
    frames = np.zeros((T, 68, 2)) + np.arange(68)[None, :, None]
    frames[..., 1] *= 1.3
    a = segment_arrays(frames, columns, OPTS)
    b = segment_arrays(frames.copy(), {k: v.copy() for k, v in columns.items()}, OPTS)
    assert [e.as_dict() for e in a.episodes] == [e.as_dict() for e in b.episodes]
    assert np.array_equal(a.activation, b.activation)


@pytest.mark.parametrize(("sides", "label"), [((54,), "contempt"), ((48, 54), "happiness")])
def test_contempt_needs_one_sided_lip_corners(face, sides, label):
    """AU12 + AU14 with one lip corner pulled: contempt; both corners: happiness."""
    t = 80
    neutral = face.sequences[0].frames[0].astype(np.float64)
    curve = bump(t, 20, 10, 10)
    frames = np.repeat(neutral[None], t, axis=0)
    pull = 0.1 * iod(neutral)
    for k in sides:  # outwards: 48 to the image left, 54 to the right
        frames[:, k, 0] += (1 if k == 54 else -1) * pull * curve
    aus = {f"AU{au:02d}": np.full(t, 0.1) for au in PROTOTYPE_AUS}
    aus["AU12"] = 0.1 + 0.8 * curve
    aus["AU14"] = 0.1 + 0.8 * curve
    (ep,) = segment_arrays(frames, aus, OPTS).episodes
    assert ep.label == label, ep.as_dict()
