"""Landmark sequences with known AU intensities, made by the built-in generator's code.

The solver is checked against the face the built-in database is made of: subjects from
``face_model.sample_params``/``neutral_face``/``asymmetry``, expressions from its EMFACS
prototypes and AU fields (one-sided ones through ``side_weights``), blinks through
``face_model.blink``, head motion through ``builtin.Truth.head``, tracker jitter. The
only thing drawn here rather than there is each AU's intensity curve over time, which
``builtin.Truth`` keeps as peak intensity and onset only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.data import face_model as fm
from sim.data.builtin import Truth
from sim.data.labels import EMOTIONS
from sim.rig import basis as rb


@dataclass(frozen=True, slots=True)
class AUSequence:
    """One generated sequence and its truth.

    Attributes
    ----------
    frames : ndarray, shape (T, 68, 2)
        Pixels, with head motion and jitter, as a tracker would give them.
    aus : ndarray, shape (T, K)
        Truth per basis column (``basis.COLUMNS``), 1.0 = full intensity.
    label : str
    """

    frames: np.ndarray
    aus: np.ndarray
    label: str


def au_sequences(
    n: int = 70, seed: int = 0, frames: int = 24, blinks: float = 0.3
) -> list[AUSequence]:
    """``n`` neutral-to-peak sequences of ``frames`` frames, one EMFACS expression each.

    Like the built-in database's: each AU rises along its own sigmoid onset to a peak
    intensity of the prototype's times 0.5-1.15; the first frame is the neutral.
    """
    rng = np.random.default_rng(seed)
    params = fm.sample_params(rng, n)
    neutral = fm.neutral_face(params)
    neutral += fm.asymmetry(rng, neutral)
    fields = fm.au_fields(neutral)  # (n, A, 68, 2)
    labels = [e for e in EMOTIONS if e in fm.EXPRESSIONS]
    t = np.linspace(0.0, 1.0, frames)[:, None]
    out = []
    for i in range(n):
        label = labels[i % len(labels)]
        peak = (
            fm.expression_weights(label)
            * rng.uniform(0.5, 1.0)
            * rng.uniform(0.85, 1.15, len(fm.AU_CODES))
        )
        for code, p in fm.OPTIONAL.get(label, {}).items():  # e.g. lips parted in some smiles
            peak[fm.AU_INDEX[code]] *= float(rng.random() < p)
        rise = rng.uniform(0.3, 0.7, len(fm.AU_CODES))
        width = rng.uniform(0.06, 0.12, len(fm.AU_CODES))
        ramp = 1 / (1 + np.exp(-(t - rise) / width))
        curve = peak * (ramp - ramp[:1]) / (ramp[-1:] - ramp[:1])
        f = fields[i]
        truth = np.zeros((frames, rb.K))
        if label in fm.UNILATERAL:
            f = (
                f
                * fm.side_weights(neutral[i : i + 1], np.array([fm.UNILATERAL_SIDE]))[0][
                    None, :, None
                ]
            )
            sides = ("L",) if fm.UNILATERAL_SIDE > 0 else ("R",)  # image right = subject's left
        else:
            sides = ("R", "L", "B")
        for a, au in enumerate(fm.AU_CODES):
            for s in sides:
                if (au, s) in rb.COLUMN_INDEX:
                    truth[:, rb.COLUMN_INDEX[(au, s)]] = curve[:, a]
        face = neutral[i] + np.einsum("ta,ald->tld", curve, f)
        closure = np.zeros(frames)
        if rng.random() < blinks:  # a blink somewhere in the sequence
            at, dur = rng.integers(1, frames - 8), rng.integers(3, 7)
            closure[at : at + dur] = np.sin(np.pi * (np.arange(1, dur + 1) / (dur + 1)))
        fm.blink(face, closure)
        truth[:, rb.COLUMN_INDEX[(45, "R")]] = closure
        truth[:, rb.COLUMN_INDEX[(45, "L")]] = closure
        px = rng.uniform(200.0, 260.0)
        centre = np.array([320.0, 245.0]) + rng.normal(0.0, 10.0, 2)
        clean = centre + face * px
        noisy = clean + rng.normal(0.0, rng.uniform(0.3, 0.6), clean.shape)
        tt = np.arange(frames) / 30.0
        head = Truth(
            no_head=noisy,
            clean=clean,
            rotation=np.deg2rad(rng.uniform(-2, 2))
            * np.sin(2 * np.pi * rng.uniform(0.2, 0.6) * tt),
            scale=1.0 + 0.01 * np.sin(2 * np.pi * rng.uniform(0.2, 0.6) * tt),
            translation=rng.uniform(-3, 3, 2)
            * np.sin(2 * np.pi * rng.uniform(0.2, 0.6) * tt)[:, None],
            center=centre,
        )
        out.append(AUSequence(frames=head.head(noisy), aus=truth, label=label))
    return out
