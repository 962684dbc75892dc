"""The built-in database's subjects look like real people, and its mouths draw cleanly.

Issue 11: the database's own subjects get the spread, asymmetry and brow height of
real faces (not only the crowd's drawn identities), anger presses the lips with AU24
beside AU23, and no inner lip line crosses the outer one or itself at rest.
Measures are in interocular distances (IOD, outer eye corners), ``sim.face.measure``.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim.data import face_model as fm
from sim.data.builtin import generate, generate_with_truth
from sim.data.labels import EMOTIONS
from sim.data.lips import crossed_lips, lip_faults
from sim.face import measure

#: Two different real people (OpenFace 1 and the py-feat news actor) and py-feat's
#: canonical (mean) face; first frames, which are neutral.
REAL_NEUTRALS = ("openface1_neutral_100f.csv", "pyfeat_news_008.csv")


def _subject_faces(size: str, seed: int) -> np.ndarray:
    """Each subject's first frame, as a user gets it (jitter and head motion kept)."""
    firsts: dict[str, np.ndarray] = {}
    for seq in generate(size, seed):
        firsts.setdefault(seq.subject, seq.frames[0].astype(np.float64))
    return np.stack(list(firsts.values()))


def _real_faces(real_data) -> np.ndarray:
    from sim.data.tracks_csv import read_tracks

    faces = [read_tracks(real_data / name)[0].frames[0] for name in REAL_NEUTRALS]
    canonical = np.loadtxt(real_data / "pyfeat_neutral_face_68.csv", delimiter=",", skiprows=1)
    return np.stack([*faces, canonical]).astype(np.float64)


@pytest.mark.parametrize(("size", "seed"), [("builtin", 0), ("builtin", 3), ("ckplus", 0)])
def test_database_subjects_vary_like_real_people(size, seed):
    faces = _subject_faces(size, seed)
    assert measure.pairwise_spread(faces) >= 0.06
    asym = measure.mirror_asymmetry(faces)
    assert 0.025 <= np.median(asym) <= 0.06
    assert 0.27 <= np.median(measure.brow_height(faces)) <= 0.35


def test_real_tracks_bear_the_targets_out(real_data):
    """The targets checked on real tracks: different people differ by >= 0.06 IOD, and
    the database's median brow height lies within the real neutrals' range."""
    real = _real_faces(real_data)
    i, j = np.triu_indices(len(real), 1)
    between = measure.aligned_rms(real[i], real[j])
    assert between.min() >= 0.06  # people (and the mean face) differ at least this much
    real_brow = measure.brow_height(real[:2])  # the two people, not the mean face
    ours = np.median(measure.brow_height(_subject_faces("builtin", 0)))
    assert real_brow.min() - 0.02 <= ours <= real_brow.max() + 0.02
    # The real mean face is flatter-browed than either person: the model lifts the
    # brows of its mean proportions (tuned on that mean face) by face_model.BROW_LIFT.
    assert measure.brow_height(real[2]) < real_brow.min()


def test_drawn_identities_and_subjects_share_one_face_model():
    from sim.face import identity as fid

    rng = np.random.default_rng(5)
    mean = fm.mean_neutral()
    drawn = fid.sample_faces(rng, 300, mean)
    ref = fm.sample_neutrals(np.random.default_rng(5), 300)
    placed = fid.align_to(ref, mean)
    np.testing.assert_allclose(fid.align_to(drawn, mean), placed, atol=1e-4)


def test_closed_mouths_never_cross():
    """Neutral faces: the inner lip line lies inside the outer one, never inverted."""
    faces = fm.sample_neutrals(np.random.default_rng(11), 5000)
    assert not crossed_lips(faces).any()
    _, truths = generate_with_truth("ckplus", 1)
    assert not crossed_lips(np.stack([t.clean[0] for t in truths])).any()


@pytest.mark.parametrize("label", EMOTIONS)
def test_expression_peaks_keep_the_lips_apart(label):
    """Every prototype on 2000 faces at full intensity: no crossed lip line (anger's
    pressed lips may just touch on the thinnest mouths: at most 1 in 500)."""
    faces = fm.sample_neutrals(np.random.default_rng(2), 2000)
    fields = fm.au_fields(faces, unfitted=True)
    if label in fm.UNILATERAL:
        side = np.full(len(faces), fm.UNILATERAL_SIDE)
        fields = fields * fm.side_weights(faces, side)[:, None, :, None]
    weights = fm.expression_weights(label, unfitted=True)
    peak = faces + np.einsum("a,nalc->nlc", weights, fields)
    assert crossed_lips(peak).mean() <= (0.002 if label == "anger" else 0.0)


def test_lip_faults_find_each_kind_of_crossing():
    face = fm.mean_neutral()
    assert not crossed_lips(face)
    swapped = face.copy()
    swapped[[62, 66]] = face[[66, 62]]
    assert lip_faults(swapped)["inverted"] and not lip_faults(swapped)["inner_outer"]
    outside = face.copy()
    outside[60, 1] -= 0.05  # the inner corner above the upper lip
    assert lip_faults(outside)["inner_outer"]
    twisted = face.copy()
    twisted[[61, 63], 0] = face[[63, 61], 0]  # the upper inner line doubles back
    assert lip_faults(twisted)["inner_self"]


def test_synthesised_peaks_draw_cleanly_on_drawn_identities(builtin_graphs):
    """What the contact sheet and the crowd show: peaks retargeted onto identities."""
    from sim.face import identity as fid
    from sim.face.compose import compose
    from sim.motion.synth import Synthesizer

    synth = Synthesizer(builtin_graphs, fps=30.0)
    mean = np.asarray(builtin_graphs.neutral, np.float32)
    k = 12
    bank = fid.sample_bank(np.random.default_rng(7), k, mean)
    assert not crossed_lips(bank.neutral).any()
    crossed = {}
    for label in EMOTIONS:
        peaks = np.stack([synth.clip(label, np.random.default_rng(s)).frames[-1] for s in range(k)])
        zeros = np.zeros(k, np.float32)
        faces = compose(
            bank.neutral,
            bank.retarget,
            bank.regions,
            (peaks - mean).astype(np.float32),
            np.ones(k, np.float32),
            zeros,
            np.zeros((k, 2), np.float32),
            np.zeros((k, 4), np.float32),
        )
        crossed[label] = int(crossed_lips(faces).sum())
    assert sum(crossed.values()) <= 2, crossed  # of 84 varied peaks


def test_anger_presses_the_lips_with_au24_beside_au23():
    i23, i24 = fm.AU_INDEX[23], fm.AU_INDEX[24]
    assert fm.EXPRESSIONS["anger"][23] > 0 and fm.EXPRESSIONS["anger"][24] > 0
    assert 24 in fm.AU_CODES and 24 not in fm.UNFITTED_AUS  # the AU basis fits it
    f = fm.au_fields(fm.mean_neutral()[None], unfitted=True)[0]
    # AU23 narrows the mouth; AU24 widens the lip line a little.
    width = f[:, 54, 0] - f[:, 48, 0]
    assert width[i23] < -0.05 and 0 < width[i24] < 0.5 * abs(width[i23])
    # Both thin the red; AU23 the middle no more than the sides (it funnels), AU24 the
    # middle most (the lips flatten).
    thin23 = f[i23, [49, 50, 51], 1] - f[i23, [59, 58, 57], 1]
    thin24 = f[i24, [49, 50, 51], 1] - f[i24, [59, 58, 57], 1]
    assert (thin23 > 0).all() and thin23[2] <= thin23[0]
    assert thin24[2] > 3 * thin24[0] > 0 and thin24[2] > 2 * thin23[2]
    # In the database every anger sample shows AU24 and its lower lip thins.
    db, truths = generate_with_truth("builtin", 0)
    for s, t in zip(db, truths, strict=True):
        assert len(t.intensity) == len(fm.DB_AU_CODES)
        if s.label == "anger":
            assert t.intensity[i24] > 0.3
            n, p = t.clean[0], t.clean[-1]
            assert (p[57, 1] - p[66, 1]) < 0.7 * (n[57, 1] - n[66, 1])
        else:
            assert t.intensity[i24] == 0


def test_every_emotion_has_the_issues_action_units():
    need = {
        "happiness": {6, 12, 25},
        "disgust": {9, 10},
        "fear": {1, 2, 4, 5, 20, 26},
        "anger": {4, 7, 23, 24},
        "sadness": {1, 4, 15},
        "surprise": {1, 2, 5, 26},
        "contempt": {14},
    }
    for label, aus in need.items():
        assert aus <= set(fm.EXPRESSIONS[label]), label
    assert 5 not in fm.EXPRESSIONS["anger"]  # anger narrows the eyes; AU5 would widen them
    assert sorted(fm.UNILATERAL) == ["contempt"]
