"""End poses of clips learned from real tracks (issue 12, item 5).

Cause found: head-motion removal smooths the per-frame head transforms over
``HEAD_WINDOW`` frames, which is right for tracker jitter but not for a fast real head
movement: py-feat's news clips are sampled every 2nd video frame and the actor nods by
~45 px within 3 samples at the end of clip 008. The smoothed transform lagged the nod,
left +-15 px of rigid motion on the eyes, and the per-coordinate sigmoid cleaning then
fitted the upper lids to one part of that bob and the lower lids to another: the
prepared smile ended with the eyes nearly shut (aperture 0.03 IOD, real 0.11).
Frames where smoothing leaves the anchors far further off than their own fit now keep
their own fit (``prepare.FAST_MOTION_FACTOR``).
"""

from __future__ import annotations

import numpy as np

from sim.data.prepare import STABLE_LANDMARKS, prepare, remove_head_motion


def eye_aperture(f: np.ndarray) -> np.ndarray:
    iod = np.linalg.norm(f[..., 42:48, :].mean(-2) - f[..., 36:42, :].mean(-2), axis=-1)
    upper, lower = f[..., [37, 38, 43, 44], :], f[..., [41, 40, 47, 46], :]
    return np.linalg.norm(upper - lower, axis=-1).mean(-1) / iod


def test_a_fast_head_movement_is_removed_not_smoothed_over():
    from sim.data.builtin import generate

    face = generate("builtin", 0).sequences[0].frames[0].astype(np.float64)
    t = 18
    frames = np.repeat(face[None], t, axis=0)
    shift = np.zeros(t)
    shift[12:] = -45.0 * np.clip((np.arange(12, t) - 11) / 3.0, 0, 1)  # a nod in 3 frames
    frames[..., 1] += shift[:, None]
    frames += 0.3 * np.random.default_rng(0).standard_normal(frames.shape)
    out = remove_head_motion(frames)
    anchors = list(STABLE_LANDMARKS)
    residual = np.linalg.norm(out[:, anchors] - out[:1, anchors], axis=-1).max()
    assert residual < 3.0, residual  # px; smoothing over the nod left ~15 px


def test_real_smile_keeps_its_open_eyes_through_preparation(real_data):
    from sim.data.spec import load_db

    db = load_db(f"openface:{real_data / 'pyfeat_news_008.csv'}=happiness,segment=off")
    raw_end = eye_aperture(db.sequences[0].frames[-1].astype(np.float64))
    prepared = prepare(db).sequences[0].frames.astype(np.float64)
    assert abs(eye_aperture(prepared[-1]) - raw_end) <= 0.2 * raw_end


def test_the_cleaning_fit_has_no_exponential_tails_or_one_frame_steps():
    """A flat track whose last (or first) sample jumps: the sigmoid fit used to explain
    it by a step on that one frame interval or an exponential tail past it (|b| ~ 8000
    px on clip 008's eyelids). Now |b| <= 3 x the observed range and at most 40% of the
    step lies within the first or the last interval."""
    from sim.data.sigmoid import AMPLITUDE_BOUND, END_SHARE, fit_sigmoid, fit_sigmoid_params

    rng = np.random.default_rng(0)
    y = 500.0 + 0.5 * rng.standard_normal((18, 2))
    y[-1, 0] += 15.0  # the last sample alone
    y[0, 1] -= 15.0  # the first sample alone
    p = fit_sigmoid_params(y)
    assert (np.abs(p.b) <= AMPLITUDE_BOUND * np.ptp(y, axis=0) + 1e-9).all(), p
    fit = fit_sigmoid(y)
    assert abs(fit[-1, 0] - fit[-2, 0]) <= END_SHARE * abs(p.b[0]) + 1e-6, fit[:, 0]
    assert abs(fit[1, 1] - fit[0, 1]) <= END_SHARE * abs(p.b[1]) + 1e-6, fit[:, 1]
    # a real rise over the last frames is still followed
    z = 500.0 + np.concatenate([np.zeros(12), np.linspace(3, 15, 6)])[:, None]
    assert fit_sigmoid(z)[-1, 0] > 512.0
