"""The batched sigmoid fit: parameter recovery, flat and degenerate tracks, input checks."""

from __future__ import annotations

import numpy as np
import pytest

from sim.data.sigmoid import fit_sigmoid, fit_sigmoid_params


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
def test_recovers_known_parameters_of_thousands_of_columns(n_frames):
    rng = np.random.default_rng(n_frames)
    y, p, _ = _tracks(rng, n_frames, 5000)
    fit = fit_sigmoid_params(y)
    # Noise-free: every column's parameters are found, not merely a close curve.
    np.testing.assert_allclose(fit.k, p["k"], rtol=2e-2)
    np.testing.assert_allclose(fit.t0, p["t0"], atol=2e-2 * n_frames)
    np.testing.assert_allclose(fit.b, p["b"], rtol=2e-2)
    np.testing.assert_allclose(fit.a, p["a"], atol=0.2)
    assert np.median(np.abs(fit.t0 - p["t0"])) < 1e-4
    assert np.sqrt(fit.sse / n_frames).max() < 0.05


def test_noisy_fit_is_as_good_as_the_truth():
    rng = np.random.default_rng(7)
    y, _, truth = _tracks(rng, 35, 4000, noise=0.4)
    fit = fit_sigmoid_params(y)
    true_sse = ((y - truth) ** 2).sum(axis=0)
    # A least-squares optimum is never (meaningfully) worse than the generating curve.
    assert (fit.sse <= true_sse * 1.001 + 1e-9).mean() > 0.999
    curve = fit_sigmoid(y)
    # ... and the fitted curve is closer to the noise-free track than the data is.
    assert np.sqrt(((curve - truth) ** 2).mean()) < 0.5 * np.sqrt(((y - truth) ** 2).mean())


def test_flat_and_degenerate_tracks_stay_finite():
    y = np.full((12, 5), 321.0)
    y[:, 1] = 0.0
    out = fit_sigmoid(y)
    assert np.isfinite(out).all()
    np.testing.assert_allclose(out, y, atol=1e-9)
    fit = fit_sigmoid_params(y)
    np.testing.assert_allclose(fit.b, 0.0, atol=1e-9)
    # Two frames: the model interpolates them exactly.
    two = np.array([[1.0, 5.0, 2.0], [3.0, 5.0, -4.0]])
    np.testing.assert_allclose(fit_sigmoid(two), two, atol=1e-6)
    # Pure noise around a constant: finite, and (a least-squares projection that includes
    # the constant) never further from the column mean than the data are.
    noise = np.random.default_rng(0).normal(200.0, 0.3, (30, 500))
    out = fit_sigmoid(noise)
    assert np.isfinite(out).all()
    mean = noise.mean(axis=0)
    assert (((out - mean) ** 2).sum(0) <= ((noise - mean) ** 2).sum(0) + 1e-9).all()


def test_linear_and_step_tracks_are_followed():
    t = np.arange(40, dtype=np.float64)
    y = np.stack([2.0 * t + 10.0, np.where(t < 20, 0.0, 8.0)], axis=1)
    out = fit_sigmoid(y)
    assert np.abs(out[:, 0] - y[:, 0]).max() < 1.5  # a wide sigmoid is nearly a line
    assert np.abs(out[:, 1] - y[:, 1]).max() < 0.1


def test_a_blink_is_removed():
    # Non-monotone motion (a lid closing and opening) has no sigmoid shape: the fit is
    # monotone by construction, so the bump is flattened, not reproduced.
    t = np.arange(30, dtype=np.float64)
    rise = 5.0 / (1.0 + np.exp(-(t - 15.0) / 2.0))
    blink = 6.0 * np.exp(-0.5 * ((t - 8.0) / 1.2) ** 2)
    out = fit_sigmoid((100.0 + rise + blink)[:, None])[:, 0]
    steps = np.diff(out)
    assert (steps >= -1e-9).all() or (steps <= 1e-9).all()
    assert np.abs(out - (100.0 + rise + blink))[8] > 4.0  # blink peak 6 px: gone
    assert out[-1] - out[0] > 4.0  # the expression's rise of 5 px stays


def test_dtype_and_chunking():
    rng = np.random.default_rng(3)
    y, _, _ = _tracks(rng, 15, 9000)  # more than one internal column chunk
    out32 = fit_sigmoid(y.astype(np.float32))
    out64 = fit_sigmoid(y)
    assert out32.dtype == np.float32 and out64.dtype == np.float64
    assert out64.shape == y.shape
    np.testing.assert_allclose(out32, out64, atol=1e-2)
    # Columns are fitted independently: a column's fit does not depend on its neighbours.
    np.testing.assert_allclose(fit_sigmoid(y[:, 8500:8510]), out64[:, 8500:8510], atol=1e-9)
    assert fit_sigmoid(np.empty((5, 0))).shape == (5, 0)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match=r"shape \(T, K\), got 1 dimensions"):
        fit_sigmoid(np.zeros(5))
    with pytest.raises(ValueError, match="at least 2 frames"):
        fit_sigmoid(np.zeros((1, 3)))
    y = np.zeros((4, 3))
    y[2, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite value in track 1 at frame 2"):
        fit_sigmoid(y)
