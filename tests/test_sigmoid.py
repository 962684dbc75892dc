"""The batched sigmoid fit, both solvers (``sim.data.sigmoid``'s Levenberg-Marquardt for
database preparation, ``sim.motion.onset_fit``'s quick one for synthesis): parameter
recovery, flat and degenerate tracks, bounds, input checks."""

from __future__ import annotations

import numpy as np
import pytest

from sim.data.sigmoid import fit_sigmoid, fit_sigmoid_params
from sim.motion.onset_fit import fit_sigmoid_quick, fit_sigmoid_quick_params

#: (curves, params) of each solver
SOLVERS = {
    "lm": (fit_sigmoid, fit_sigmoid_params),
    "quick": (fit_sigmoid_quick, fit_sigmoid_quick_params),
}
both = pytest.mark.parametrize("solver", list(SOLVERS))


def _tracks(rng, n_frames, n_cols, noise=0.0, k_span=(3.0, 12.0)):
    """Columns a + b sigmoid(k (t - t0)) with known parameters (t in frames)."""
    a = rng.uniform(100, 500, n_cols)
    b = rng.uniform(3, 25, n_cols) * rng.choice([-1.0, 1.0], n_cols)
    k = rng.uniform(*k_span, n_cols) / (n_frames - 1)  # transition over >= 1/4 of the clip
    t0 = rng.uniform(0.2, 0.8, n_cols) * (n_frames - 1)
    t = np.arange(n_frames)[:, None]
    y = a + b / (1.0 + np.exp(-k * (t - t0)))
    return y + rng.normal(0.0, noise, y.shape), dict(a=a, b=b, k=k, t0=t0), y


@pytest.mark.parametrize("n_frames", [10, 23, 60])
@both
def test_recovers_known_parameters_of_thousands_of_columns(n_frames, solver):
    curves, params = SOLVERS[solver]
    rng = np.random.default_rng(n_frames)
    y, p, _ = _tracks(rng, n_frames, 5000)
    fit = params(y)
    rms = np.sqrt(fit.sse / n_frames)
    if solver == "lm":
        # Noise-free: every column's parameters are found, not merely a close curve.
        np.testing.assert_allclose(fit.k, p["k"], rtol=2e-2)
        np.testing.assert_allclose(fit.t0, p["t0"], atol=2e-2 * n_frames)
        np.testing.assert_allclose(fit.b, p["b"], rtol=2e-2)
        np.testing.assert_allclose(fit.a, p["a"], atol=0.2)
        assert np.median(np.abs(fit.t0 - p["t0"])) < 1e-4
        assert rms.max() < 0.05
    else:
        # Two steps from the grid: converged for nearly every column, a few (out of
        # 5000) still on their way (k 20% off, 0.15 px RMS).
        for got, want in ((fit.k, p["k"]), (fit.b, p["b"])):
            assert np.percentile(np.abs(got / want - 1.0), 99) < 1e-2
        assert np.percentile(np.abs(fit.t0 - p["t0"]), 99) < 2e-3 * n_frames
        assert np.median(np.abs(fit.t0 - p["t0"])) < 1e-3
        assert np.percentile(rms, 99) < 0.01 and rms.max() < 0.25


@both
def test_noisy_fit_is_as_good_as_the_truth(solver):
    curves, params = SOLVERS[solver]
    rng = np.random.default_rng(7)
    y, _, truth = _tracks(rng, 35, 4000, noise=0.4)
    fit = params(y)
    true_sse = ((y - truth) ** 2).sum(axis=0)
    # A least-squares optimum is never (meaningfully) worse than the generating curve
    # (the quick solver: but for the few columns two steps leave on their way).
    share = 0.999 if solver == "lm" else 0.99
    assert (fit.sse <= true_sse * 1.001 + 1e-9).mean() > share
    curve = curves(y)
    # ... and the fitted curve is closer to the noise-free track than the data is.
    assert np.sqrt(((curve - truth) ** 2).mean()) < 0.5 * np.sqrt(((y - truth) ** 2).mean())


@both
def test_flat_and_degenerate_tracks_stay_finite(solver):
    curves, params = SOLVERS[solver]
    y = np.full((12, 5), 321.0)
    y[:, 1] = 0.0
    out = curves(y)
    assert np.isfinite(out).all()
    np.testing.assert_allclose(out, y, atol=1e-9)
    fit = params(y)
    np.testing.assert_allclose(fit.b, 0.0, atol=1e-9)
    # Two frames: the model interpolates them exactly.
    two = np.array([[1.0, 5.0, 2.0], [3.0, 5.0, -4.0]])
    np.testing.assert_allclose(curves(two), two, atol=1e-6)
    # Pure noise around a constant: finite, and (a least-squares projection that includes
    # the constant) never further from the column mean than the data are.
    noise = np.random.default_rng(0).normal(200.0, 0.3, (30, 500))
    out = curves(noise)
    assert np.isfinite(out).all()
    mean = noise.mean(axis=0)
    assert (((out - mean) ** 2).sum(0) <= ((noise - mean) ** 2).sum(0) + 1e-9).all()


@both
def test_linear_and_step_tracks_are_followed(solver):
    curves, params = SOLVERS[solver]
    t = np.arange(40, dtype=np.float64)
    y = np.stack([2.0 * t + 10.0, np.where(t < 20, 0.0, 8.0)], axis=1)
    out = curves(y)
    assert np.abs(out[:, 0] - y[:, 0]).max() < 1.5  # a wide sigmoid is nearly a line
    # a step: the steepest sigmoid within the bounds (0.17 px off after the quick's steps)
    assert np.abs(out[:, 1] - y[:, 1]).max() < (0.1 if solver == "lm" else 0.25)


@both
def test_a_blink_is_removed(solver):
    curves, params = SOLVERS[solver]
    # Non-monotone motion (a lid closing and opening) has no sigmoid shape: the fit is
    # monotone by construction, so the bump is flattened, not reproduced.
    t = np.arange(30, dtype=np.float64)
    rise = 5.0 / (1.0 + np.exp(-(t - 15.0) / 2.0))
    blink = 6.0 * np.exp(-0.5 * ((t - 8.0) / 1.2) ** 2)
    out = curves((100.0 + rise + blink)[:, None])[:, 0]
    steps = np.diff(out)
    assert (steps >= -1e-9).all() or (steps <= 1e-9).all()
    assert np.abs(out - (100.0 + rise + blink))[8] > 4.0  # blink peak 6 px: gone
    assert out[-1] - out[0] > 4.0  # the expression's rise of 5 px stays


@both
def test_dtype_and_chunking(solver):
    curves, params = SOLVERS[solver]
    rng = np.random.default_rng(3)
    y, _, _ = _tracks(rng, 15, 9000)  # more than one internal column chunk
    out32 = curves(y.astype(np.float32))
    out64 = curves(y)
    assert out32.dtype == np.float32 and out64.dtype == np.float64
    assert out64.shape == y.shape
    np.testing.assert_allclose(out32, out64, atol=1e-2)
    # Columns are fitted independently: a column's fit does not depend on its neighbours.
    np.testing.assert_allclose(curves(y[:, 8500:8510]), out64[:, 8500:8510], atol=1e-9)
    assert curves(np.empty((5, 0))).shape == (5, 0)


@both
def test_bad_input_is_refused(solver):
    curves, params = SOLVERS[solver]
    with pytest.raises(ValueError, match=r"shape \(T, K\), got 1 dimensions"):
        curves(np.zeros(5))
    with pytest.raises(ValueError, match="at least 2 frames"):
        curves(np.zeros((1, 3)))
    y = np.zeros((4, 3))
    y[2, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite value in track 1 at frame 2"):
        curves(y)


def test_quick_fit_is_the_converged_fit_on_synthesised_clips(builtin_graphs):
    """On what synthesis fits (a walk of the built-in graphs, resampled and smoothed),
    the quick solver lands on the Levenberg-Marquardt fit: within 0.1 px for 99% of the
    columns, and never worse than its own grid start; more steps never raise the error."""
    import sim.motion.smoothing as smoothing
    from sim.motion.synth import Synthesizer

    seen = []
    original = smoothing.fit_sigmoid_quick

    def keep(y, **kw):
        seen.append(np.array(y))
        return original(y, **kw)

    synth = Synthesizer(builtin_graphs)
    rng = np.random.default_rng(5)
    smoothing.fit_sigmoid_quick = keep
    try:
        for label in ("happiness", "surprise", "anger", "sadness"):
            synth.cache_clear()
            end = synth.clip(label, rng).end_nodes
            synth.to_neutral(end, rng)
    finally:
        smoothing.fit_sigmoid_quick = original
    assert len(seen) >= 4
    diff = []
    for y in seen:
        lm = fit_sigmoid_params(y)
        fits = [fit_sigmoid_quick_params(y, steps=k) for k in range(4)]
        for before, after in zip(fits[:-1], fits[1:], strict=True):
            assert (after.sse <= before.sse + 1e-6 * (1.0 + before.sse)).all()
        diff.append(np.abs(lm.curve(len(y)) - fit_sigmoid_quick(y)).max(axis=0))
    diff = np.concatenate(diff)
    assert np.percentile(diff, 99) < 0.1 and diff.max() < 0.5, np.percentile(diff, [50, 99, 100])


@both
def test_fits_stay_within_the_bounds(solver):
    """|b| <= AMPLITUDE_BOUND x the column's range and at most END_SHARE of the step in
    the first or the last frame interval, for either solver, on tracks that pull towards
    both (one-sample jumps at the ends, noise, steps)."""
    from sim.data.sigmoid import AMPLITUDE_BOUND, END_SHARE, _ends_ok

    curves, params = SOLVERS[solver]
    rng = np.random.default_rng(11)
    y = 300.0 + rng.normal(0.0, 0.5, (20, 600))
    y[-1, :200] += rng.uniform(5, 30, 200)  # the last sample alone
    y[0, 200:400] -= rng.uniform(5, 30, 200)  # the first sample alone
    y[10:, 400:] += rng.uniform(-20, 20, 200)  # a step in the middle
    fit = params(y)
    assert (np.abs(fit.b) <= AMPLITUDE_BOUND * np.ptp(y, axis=0) + 1e-9).all()
    n = len(y)
    assert _ends_ok(fit.k * (n - 1), fit.t0 / (n - 1), n).all()
    out = curves(y)
    share = np.abs(np.diff(out, axis=0))[[0, -1]] / np.maximum(np.abs(fit.b), 1e-12)
    assert (share <= END_SHARE + 1e-6).all()
