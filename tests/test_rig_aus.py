"""The AU solver (sim.rig): basis, exactness, and accuracy against the generator's truth."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls

from sim.data import face_model as fm
from sim.data.prepare import prepare
from sim.data.sequence import MotionDB, Sequence
from sim.rig import arkit, aus, truth
from sim.rig import basis as rb


@pytest.fixture(scope="module")
def faces():
    """Three subjects' neutrals in pixels, as the generator makes them."""
    rng = np.random.default_rng(3)
    nf = fm.neutral_face(fm.sample_params(rng, 3))
    return nf * 240.0 + [320.0, 245.0]


def test_basis_is_the_generators_fields_retargeted(faces):
    b = rb.au_basis(faces)  # (3, K, 68, 2)
    assert b.shape == (3, rb.K, 68, 2)
    units, c = rb.to_face_units(faces)
    fields = fm.au_fields(units)
    for au in fm.AU_CODES:  # the two sides add up to the generator's field, in pixels
        sides = ("B",) if au in rb.BILATERAL_ONLY else ("R", "L")
        total = sum(b[:, rb.COLUMN_INDEX[(au, s)]] for s in sides)
        want = fields[:, fm.AU_INDEX[au]] * np.abs(c)[:, None, None]
        np.testing.assert_allclose(total, want, atol=1e-6 * 240)
    left = b[:, rb.COLUMN_INDEX[(12, "L")]]  # the subject's left is image right
    assert np.abs(left[:, 54]).sum() > 0 and np.abs(left[:, 48]).sum() == 0


def test_clean_mixtures_are_recovered_exactly(faces):
    """Noise-free dense mixtures are the fit's unique optimum: recovered to 1e-3."""
    rng = np.random.default_rng(0)
    w = rng.random((3, 200, rb.K)) * (rng.random((3, 200, rb.K)) < 0.3)
    w[..., [rb.COLUMN_INDEX[(au, s)] for au in aus.RIDGE_AUS for s in "RL"]] = 0  # no ridge
    frames = aus.resynthesise(w, faces)
    assert np.abs(aus.solve_aus(frames, faces) - w).max() < 1e-3


def _exact_nnls(disp: np.ndarray, solver: aus.Solver) -> np.ndarray:
    """scipy's active-set NNLS of the same problem, frame by frame: (T, 68, 2) -> (T, K)."""
    g = solver.gram[0]
    r = np.linalg.cholesky(g).T  # |r w - r^-T c|^2 = w g w - 2 w c + const
    rhs = np.linalg.solve(r.T, (disp.reshape(len(disp), 136) @ solver.basis[0].T).T).T
    return np.array([nnls(r, y)[0] for y in rhs])


#: The fit's agreement with the exact optimum: weights (1.0 = full intensity) within
#: this of scipy's NNLS, and an objective no more than 1e-6 of ``|c|^2`` above it.
EXACT_TOL = 1e-3


def _assert_optimal(got: np.ndarray, disp: np.ndarray, solver: aus.Solver) -> None:
    want = _exact_nnls(disp, solver)
    assert np.abs(got - want).max() < EXACT_TOL
    g = solver.gram[0]
    c = disp.reshape(len(disp), 136) @ solver.basis[0].T

    def f(w):
        return 0.5 * np.einsum("ti,ij,tj->t", w, g, w) - (c * w).sum(-1)

    assert (f(got) - f(want) <= 1e-6 * (1 + (c**2).sum(-1))).all()


def test_fit_is_the_joint_nnls_optimum(faces):
    rng = np.random.default_rng(1)
    w = rng.random((1, 60, rb.K)) * (rng.random((1, 60, rb.K)) < 0.4)
    frames = aus.resynthesise(w, faces[:1]) + rng.normal(0.0, 0.5, (1, 60, 68, 2))
    solver = aus.make_solver(faces[:1])
    _assert_optimal(aus.solve_aus(frames, faces[:1])[0], frames[0] - faces[0], solver)


def test_a_frame_gets_the_same_bits_in_any_batch(faces):
    """The bake solves per chunk: splits in time, faces alone or together, any order."""
    rng = np.random.default_rng(2)
    w = rng.random((3, 700, rb.K)) * (rng.random((3, 700, rb.K)) < 0.3)
    frames = (aus.resynthesise(w, faces) + rng.normal(0.0, 0.4, (3, 700, 68, 2))).astype(np.float32)
    whole = aus.solve_aus(frames, faces)
    cuts = [0, 1, 2, 9, 300, 301, 700]
    split = np.concatenate(
        [aus.solve_aus(frames[:, a:b], faces) for a, b in zip(cuts, cuts[1:], strict=False)], 1
    )
    assert split.tobytes() == whole.tobytes()
    alone = np.stack([aus.solve_aus(frames[i], faces[i]) for i in range(3)])
    assert alone.tobytes() == whole.tobytes()
    assert aus.solve_aus(frames[1:], faces[1:]).tobytes() == whole[1:].tobytes()
    order = rng.permutation(700)
    assert aus.solve_aus(frames[1, order], faces[1]).tobytes() == whole[1, order].tobytes()


def test_face_groups_and_a_shared_neutral_change_no_bit(faces, monkeypatch):
    """``solve_aus`` builds matrices per face group, one set for a shared neutral."""
    rng = np.random.default_rng(6)
    w = rng.random((5, 90, rb.K)) * (rng.random((5, 90, rb.K)) < 0.3)
    frames = aus.resynthesise(w, faces[1]) + rng.normal(0.0, 0.4, (5, 90, 68, 2))
    alone = np.stack([aus.solve_aus(f, faces[1]) for f in frames])
    assert aus.solve_aus(frames, faces[1]).tobytes() == alone.tobytes()  # one solver
    own = np.concatenate([faces, faces[:2]])  # five faces, two groups of two and one
    want = np.stack([aus.solve_aus(f, n) for f, n in zip(frames, own, strict=True)])
    monkeypatch.setattr(aus, "FACE_GROUP", 2)
    monkeypatch.setattr(aus, "BATCH_FRAMES", 70)  # 35 frames a face per batch
    assert aus.solve_aus(frames, own).tobytes() == want.tobytes()


@pytest.fixture(scope="module")
def generated():
    """Built-in-like neutral-to-peak sequences with known AU curves (no blinks)."""
    return truth.au_sequences(70, seed=0, blinks=0.0)


def _bilateral_corr(weights: list[np.ndarray], seqs) -> dict[int, float]:
    got = np.concatenate([aus.bilateral(w) for w in weights])
    want = np.concatenate([aus.bilateral(s.aus) for s in seqs])
    return {
        au: float(np.corrcoef(got[:, j], want[:, j])[0, 1])
        for j, au in enumerate(rb.BASIS_AUS)
        if au in fm.AU_CODES
    }


def test_prepared_database_aus_correlate_with_truth(generated):
    """What the motion graphs learn from (aligned, cleaned): r >= 0.9 for every AU."""
    db = MotionDB(
        [
            Sequence(
                frames=s.frames.astype(np.float32), label=s.label, subject=f"S{i}", source=str(i)
            )
            for i, s in enumerate(generated)
        ],
        {"spec": "truth"},
    )
    prepared = prepare(db, append_reversed=False)
    weights, rms = [], []
    for p in prepared.sequences:
        frames = p.frames.astype(np.float64)
        w = aus.solve_aus(frames, frames[0])
        weights.append(w)
        again = aus.resynthesise(w, frames[0])
        rms.append(np.sqrt(((again - frames) ** 2).sum(-1).mean()) / aus.iod(frames[0]))
    r = _bilateral_corr(weights, generated)
    assert min(r.values()) >= 0.9, r
    assert max(rms) <= 0.02


def test_raw_tracks_resynthesise_within_2_percent_iod(generated):
    """Tracker-like input (head motion, jitter): re-synthesis stays within 0.02 IOD."""
    for s in generated[:35]:
        aligned, neutral, _ = aus.align_to_neutral(s.frames)
        w = aus.solve_aus(aligned, neutral)
        again = aus.resynthesise(w, neutral)
        assert np.sqrt(((again - aligned) ** 2).sum(-1).mean()) / aus.iod(neutral) <= 0.02


def test_blinks_are_read_as_au45_on_raw_tracks():
    seqs = truth.au_sequences(28, seed=5, blinks=1.0)
    weights = [aus.solve_aus(*aus.align_to_neutral(s.frames)[:2]) for s in seqs]
    got = np.concatenate([aus.bilateral(w)[:, -1] for w in weights])
    want = np.concatenate([aus.bilateral(s.aus)[:, -1] for s in seqs])
    assert np.corrcoef(got, want)[0, 1] >= 0.9


def test_contempt_is_one_sided_and_arkit_follows():
    seqs = [s for s in truth.au_sequences(14, seed=2, blinks=0.0) if s.label == "contempt"]
    w = aus.solve_aus(*aus.align_to_neutral(seqs[0].frames)[:2])
    peak = arkit.arkit_weights(w[-1])
    i = arkit.ARKIT_INDEX
    assert peak[i["mouthSmileLeft"]] > 0.4 > peak[i["mouthSmileRight"]] + 0.2


def test_openface_scale_and_arkit_range():
    w = np.zeros((2, rb.K))
    w[0, rb.COLUMN_INDEX[(12, "L")]] = 0.6
    w[1, rb.COLUMN_INDEX[(26, "B")]] = 1.4
    r, c = aus.openface_aus(w)
    assert r.shape == (2, 17) and c.shape == (2, 18)
    assert r[0, aus.OPENFACE_AU_R.index(12)] == pytest.approx(3.0)
    assert r[1, aus.OPENFACE_AU_R.index(26)] == 5.0  # clipped to OpenFace's 0-5
    assert c[0, aus.OPENFACE_AU_C.index(12)] == 1 and c[0, aus.OPENFACE_AU_C.index(28)] == 0
    shapes = arkit.arkit_weights(w)
    assert shapes.shape == (2, 52) and shapes.min() >= 0 and shapes.max() <= 1
    assert shapes[0, arkit.ARKIT_INDEX["mouthSmileLeft"]] == pytest.approx(0.6)
    assert shapes[1, arkit.ARKIT_INDEX["jawOpen"]] == 1.0


def test_arkit_names_are_apples_52():
    assert len(arkit.ARKIT_52) == 52 == len(set(arkit.ARKIT_52))
    assert arkit.ARKIT_52[:7] == (
        "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft",
        "eyeLookUpLeft", "eyeSquintLeft", "eyeWideLeft",
    )  # fmt: skip
    assert arkit.ARKIT_52[14:18] == ("jawForward", "jawLeft", "jawRight", "jawOpen")
    assert arkit.ARKIT_52[-1] == "tongueOut"


def test_solver_is_deterministic_and_shape_checked(faces):
    rng = np.random.default_rng(4)
    frames = faces[:1, None] + rng.normal(0, 1, (1, 30, 68, 2))
    a, b = aus.solve_aus(frames, faces[:1]), aus.solve_aus(frames, faces[:1])
    assert a.tobytes() == b.tobytes()
    with pytest.raises(ValueError, match=r"\(\.\.\., T, 68, 2\)"):
        aus.solve_aus(np.zeros((30, 5, 2)), faces[0])


def test_builtin_database_peaks_match_the_generators_intensities():
    """The built-in database itself, as a tracker would give it (head motion, jitter):
    each sequence ends at its AUs' peak, which ``builtin.Truth.intensity`` records."""
    from sim.data.builtin import generate_with_truth

    db, truths = generate_with_truth("builtin", 0)
    got, want = [], []
    for seq, t in zip(db.sequences, truths, strict=True):
        aligned, neutral, _ = aus.align_to_neutral(seq.frames)
        got.append(aus.bilateral(aus.solve_aus(aligned[-1:], neutral))[0, : len(fm.AU_CODES)])
        want.append(t.intensity)
    got, want = np.array(got), np.array(want)
    r = {au: np.corrcoef(got[:, j], want[:, j])[0, 1] for j, au in enumerate(fm.AU_CODES)}
    assert min(r.values()) >= 0.9, r


def test_mouth_press_is_au24_and_au23_has_no_shape():
    """ARKit's mouthPress is AU24 (Ozel's table), sided; AU23 drives no shape."""
    w = np.zeros(rb.K)
    w[rb.COLUMN_INDEX[(24, "L")]] = 0.5
    shapes = arkit.arkit_weights(w)
    assert shapes[arkit.ARKIT_INDEX["mouthPressLeft"]] == pytest.approx(0.5)
    assert shapes[arkit.ARKIT_INDEX["mouthPressRight"]] == 0
    w[:] = 0
    w[rb.COLUMN_INDEX[(23, "B")]] = 1.0
    assert not arkit.arkit_weights(w).any()


def test_every_au_the_generator_uses_has_a_column():
    """The r >= 0.9 tests above cover every AU the built-in database shows."""
    used = {au for prototype in fm.EXPRESSIONS.values() for au in prototype}
    assert used <= set(rb.BASIS_AUS) and not fm.UNFITTED_AUS
    assert 24 in rb.BASIS_AUS and (24, "L") in rb.COLUMN_INDEX  # mouthPressLeft/Right
    assert len(rb.COLUMNS) == rb.K == 2 * 14 + 4  # 17 AUs and AU45; 1, 23, 25, 26 one column
