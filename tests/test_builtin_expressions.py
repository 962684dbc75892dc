"""The built-in expressions look like what they claim, measured on peak minus neutral.

Measured on every sample of the emotion (``Truth.no_head``: tracker jitter kept, head
motion removed), in units of the neutral's outer-eye-corner distance (IOD). y is down:
"up" is a negative y displacement.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim.data.builtin import generate_with_truth
from sim.data.labels import EMOTIONS
from sim.motion.regions import DEFAULT_REGIONS

BROWS = list(range(17, 27))
INNER_BROWS = [21, 22]
OUTER_BROWS = [17, 26]
CORNERS = [48, 54]


@pytest.fixture(scope="module")
def pairs() -> dict[str, list[tuple[np.ndarray, np.ndarray, int]]]:
    """emotion -> [(neutral (68, 2), peak (68, 2), side)] over two sizes and seeds."""
    out: dict[str, list] = {e: [] for e in EMOTIONS}
    for size, seed in (("ckplus", 0), ("builtin", 5)):
        db, truths = generate_with_truth(size, seed)
        for s, t in zip(db, truths, strict=True):
            frames = t.no_head.astype(np.float64)
            out[s.label].append((frames[0], frames[-1], t.side))
    return out


def _iod(face: np.ndarray) -> float:
    return float(np.linalg.norm(face[36] - face[45]))


def _up(n: np.ndarray, p: np.ndarray, idx: list[int]) -> float:
    """Mean upward motion of landmarks ``idx``, in IOD."""
    return float(-(p[idx, 1] - n[idx, 1]).mean() / _iod(n))


def _mouth_ratio(face: np.ndarray) -> float:
    """Mouth width over the outer-eye-corner distance."""
    return float(np.linalg.norm(face[48] - face[54]) / _iod(face))


def _gap(face: np.ndarray, a: int, b: int) -> float:
    return float(np.linalg.norm(face[a] - face[b]))


def test_happiness_widens_the_mouth_and_lifts_its_corners(pairs):
    for n, p, _ in pairs["happiness"]:
        assert _mouth_ratio(p) >= 1.10 * _mouth_ratio(n)
        assert _up(n, p, CORNERS) > 0.03
        assert abs(_up(n, p, BROWS)) < 0.015  # AU6 + 12: the brows stay put


def test_surprise_lifts_the_brows_and_drops_the_jaw(pairs):
    for n, p, _ in pairs["surprise"]:
        assert _up(n, p, BROWS) > 0.04
        assert _up(n, p, INNER_BROWS) > 0.04 and _up(n, p, OUTER_BROWS) > 0.04
        assert -_up(n, p, [8]) > 0.07  # the chin goes down
        assert _gap(p, 62, 66) - _gap(n, 62, 66) > 0.05 * _iod(n)  # the mouth opens
        eye = (p[[40, 41], 1].mean() - p[[37, 38], 1].mean()) / (
            n[[40, 41], 1].mean() - n[[37, 38], 1].mean()
        )
        assert eye > 1.08  # AU5: the eyes widen


def test_sadness_lifts_the_inner_brows_and_pulls_the_corners_down(pairs):
    for n, p, _ in pairs["sadness"]:
        assert _up(n, p, INNER_BROWS) > 0.015
        assert _up(n, p, INNER_BROWS) > _up(n, p, OUTER_BROWS) + 0.015  # oblique brows
        assert _up(n, p, CORNERS) < -0.03


def test_anger_lowers_and_draws_the_brows_together(pairs):
    for n, p, _ in pairs["anger"]:
        assert _up(n, p, BROWS) < -0.02
        assert _gap(p, 21, 22) < 0.85 * _gap(n, 21, 22)
        assert _mouth_ratio(p) < 0.97 * _mouth_ratio(n)  # AU23: lips tightened


def test_disgust_lifts_the_upper_lip(pairs):
    for n, p, _ in pairs["disgust"]:
        assert _up(n, p, [50, 51, 52]) > 0.02
        assert _up(n, p, [31, 32, 33, 34, 35]) > 0.015  # AU9: the nose wrinkles
        assert _up(n, p, CORNERS) < 0  # AU15 pulls the corners down


def test_fear_lifts_the_brows_and_stretches_the_lips(pairs):
    for n, p, _ in pairs["fear"]:
        assert _up(n, p, BROWS) > 0.02
        assert _mouth_ratio(p) >= 1.10 * _mouth_ratio(n)
        assert _gap(p, 21, 22) < 0.9 * _gap(n, 21, 22)  # AU4 draws them together


def test_fear_differs_from_surprise(pairs):
    def stats(label):
        rows = [
            (_gap(p, 21, 22) / _gap(n, 21, 22), _mouth_ratio(p) / _mouth_ratio(n))
            for n, p, _ in pairs[label]
        ]
        return np.array(rows)

    fear, surprise = stats("fear"), stats("surprise")
    assert fear[:, 0].max() < surprise[:, 0].min()  # brows drawn together (AU4)
    assert fear[:, 1].min() > surprise[:, 1].max()  # lips stretched (AU20)


def test_contempt_is_one_sided(pairs):
    for n, p, side in pairs["contempt"]:
        move = np.linalg.norm(p[CORNERS] - n[CORNERS], axis=1) / _iod(n)  # (48, 54)
        assert move.max() > 0.04
        assert move.max() > 4 * move.min()
        assert (1 if move[1] > move[0] else -1) == side
        assert abs(_up(n, p, BROWS)) < 0.01


def _region_features(size: str, seed: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Per region: peak minus neutral in IOD, (S, 2 Lr); and the label index (S,)."""
    db, truths = generate_with_truth(size, seed)
    disp = np.stack([(t.no_head[-1] - t.no_head[0]) / _iod(t.no_head[0]) for t in truths])
    labels = np.array([EMOTIONS.index(s.label) for s in db])
    feats = {r: disp[:, list(idx)].reshape(len(db), -1) for r, idx in DEFAULT_REGIONS.items()}
    return feats, labels


def test_peaks_classified_by_region_centroids():
    """Nearest label centroid per region, voted: the expressions are distinct enough."""
    train, train_labels = _region_features("ckplus", 0)
    for size, seed in (("builtin", 1), ("ckplus", 2)):
        test, labels = _region_features(size, seed)
        votes = np.zeros((len(labels), len(EMOTIONS)))
        for region, x in test.items():
            centroids = np.stack(
                [train[region][train_labels == k].mean(0) for k in range(len(EMOTIONS))]
            )
            pred = np.linalg.norm(x[:, None] - centroids[None], axis=2).argmin(1)
            votes[np.arange(len(labels)), pred] += 1
        accuracy = (votes.argmax(1) == labels).mean()
        assert accuracy >= 0.95, (size, seed, accuracy)


def _eye_opening(face: np.ndarray) -> float:
    return float(face[[40, 41, 46, 47], 1].mean() - face[[37, 38, 43, 44], 1].mean())


def test_happiness_parts_the_lips_in_most_smiles(pairs):
    parted = [_gap(p, 62, 66) - _gap(n, 62, 66) > 0.03 * _iod(n) for n, p, _ in pairs["happiness"]]
    assert 0.5 <= np.mean(parted) < 1.0  # AU25 in most, not all, sequences


def test_anger_narrows_the_eyes_and_presses_the_lips(pairs):
    for n, p, _ in pairs["anger"]:
        assert _eye_opening(p) < 0.85 * _eye_opening(n)  # AU7, and no AU5
        assert _gap(p, 51, 57) < 0.85 * _gap(n, 51, 57)  # AU23/24: red parts thinned


def test_fear_drops_the_jaw(pairs):
    for n, p, _ in pairs["fear"]:
        assert -_up(n, p, [8]) > 0.03  # AU26
        assert _eye_opening(p) > 1.1 * _eye_opening(n)  # AU5


def test_disgust_wrinkles_the_nose(pairs):
    for n, p, _ in pairs["disgust"]:
        nose = (n[33, 1] - n[27, 1]) - (p[33, 1] - p[27, 1])
        assert nose > 0.02 * _iod(n)  # AU9: the nose shortens


def test_onsets_take_0_4_to_1_second():
    """10 % -> 90 % of the expression, in seconds at 30 fps, as in posed databases."""
    db, truths = generate_with_truth("ckplus", 0)
    onsets = []
    for t in truths:
        if t.blink.max() > 0:
            continue  # a blink is not the expression's motion
        d = np.sqrt(((t.clean - t.clean[0]) ** 2).sum(-1).mean(-1))
        d = d / d[-1]
        onsets.append((np.argmax(d >= 0.9) - np.argmax(d >= 0.1)) / db.meta["fps"])
    onsets = np.array(onsets)
    assert 0.45 <= np.median(onsets) <= 0.8
    assert np.mean((onsets >= 0.35) & (onsets <= 1.0)) >= 0.95
