"""Speed work on synthesis keeps every clip bit for bit (issue 15).

``Reference`` is the synthesiser as it was before the speed work (769ad58): one
uniform draw per region and one for the warps, ``Neighbours.pick`` on arrays, peak
shifts region by region, the warp grid rebuilt per clip, and one smoothing call for
the whole face, never a cached region. The fast path must give the same bytes on
the same graphs for every kind of clip (neutral-to-peak, chains from varied ends,
returns, hints, no variation), with caches cold, warm and evicted.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.motion import synth as S
from sim.motion.smoothing import pin_ends, savgol, smooth
from sim.motion.timing import resample
from sim.motion.variation import draw_z

LABELS7 = ("anger", "contempt", "disgust", "fear", "happiness", "sadness", "surprise")


def _resample_old(seq, n):
    m = seq.shape[0]
    if m == n:
        return seq
    if m == 1:
        return np.repeat(seq, n, axis=0)
    pos = np.linspace(0.0, m - 1, n)
    i0 = np.minimum(pos.astype(np.int64), m - 2)
    w = (pos - i0).astype(np.float32).reshape((n,) + (1,) * (seq.ndim - 1))
    a = seq[i0]
    return a + (seq[i0 + 1] - a) * w


def _pin_ends_old(y, first, last):
    t = y.shape[0]
    u = np.linspace(0.0, 1.0, t, dtype=np.float32).reshape((t,) + (1,) * (y.ndim - 1))
    y += (first - y[0]) * (1.0 - u) + (last - y[-1]) * u
    return y


def _interp_old(centres, values, x):
    p = centres.size
    i0 = np.clip(np.searchsorted(centres, x, side="right") - 1, 0, p - 2)
    span = centres[i0 + 1] - centres[i0]
    w = np.where(span > 0, (x - centres[i0]) / np.where(span > 0, span, 1.0), 0.0)
    w = np.clip(w, 0.0, 1.0).astype(np.float32).reshape((-1,) + (1,) * (values.ndim - 1))
    return values[i0] * (1.0 - w) + values[i0 + 1] * w


class Reference(S.Synthesizer):
    """The pre-speed-work variation and smoothing, method for method."""

    def _smoothed_regions(self, plans, n, turn, keys, sigmoid):
        frames = self._raw_frames(plans, n, turn)
        frames = smooth(frames, sigmoid=sigmoid)
        frames[:, self._outside] = self.neutral[self._outside]
        moves = []
        d_all = frames - frames[0]
        for r in self._regions:
            d = d_all[:, r.lm]
            e = d[-1]
            ee = float((e * e).sum())
            p = None
            if ee > 1e-9:
                p = np.maximum.accumulate(np.clip((d * e).sum(axis=(1, 2)) / ee, 0.0, 1.0))
            moves.append(p)
        return frames, moves

    def _choose(self, base, rng):
        z = draw_z(rng)
        peak_kind = base.kind in (S.NEUTRAL_TO_PEAK, S.PEAK_TO_PEAK)
        lengths, stds, own = base.lengths.copy(), base.stds.copy(), base.own_stds.copy()
        regions = []
        for i, r in enumerate(self._regions):
            path = base.paths[i]
            u = rng.random((2, path.size))
            new, swaps, alt = path.copy(), None, -1
            if path.size > 2 and base.label >= 0:
                sw = np.flatnonzero(u[0, 1:-1] < self.swap_prob) + 1
                if sw.size:
                    cand = r.nbrs.pick(r.nbrs.with_label(base.label), path[sw], u[1, sw])
                    moved = cand != path[sw]
                    if moved.any():
                        new[sw] = cand
                        swaps = (sw[moved], cand[moved])
            if peak_kind and u[0, -1] < self.peak_swap_prob:
                alts = r.nbrs.peak_alternatives(int(path[-1]), base.label)
                if alts.size:
                    alt = int(alts[min(int(u[1, -1] * alts.size), alts.size - 1)])
                    if path.size == 1:
                        new = np.array([path[0], alt], dtype=np.int64)
                    else:
                        new[-1] = alt
                    if base.kind == S.NEUTRAL_TO_PEAK:
                        tm = r.timing
                        lengths[i] = tm.len_mean[alt, base.label]
                        stds[i] = tm.len_std[alt, base.label]
                        own[i] = tm.len_std_own[alt, base.label]
            regions.append(S._RegionChoice(new, swaps, alt))
        warps = None
        if base.kind != S.HINT:
            wu = 2.0 * rng.random(len(self._regions) + 1) - 1.0
            warps = np.clip(S.GLOBAL_WARP * wu[0] + S.REGION_WARP * wu[1:], -S.MAX_WARP, S.MAX_WARP)
        return S._Choice(z, lengths, stds, own, regions, warps)

    def _apply_swaps(self, base, c, plain):
        n = plain.shape[0]
        frames = plain.copy()
        progress = None
        if any(rc.swaps is not None or rc.alt >= 0 for rc in c.regions):
            progress = _resample_old(base.progress, n)
        delta = None
        x = np.linspace(0.0, 1.0, n)
        paths = {}
        for i, (r, rc) in enumerate(zip(self._regions, c.regions, strict=True)):
            path = base.paths[i]
            if rc.swaps is not None:
                at, cand = rc.swaps
                d = np.zeros((path.size,) + r.disp.shape[1:], dtype=np.float32)
                d[at] = r.disp[cand] - r.disp[path[at]]
                if delta is None:
                    delta = np.zeros_like(frames)
                taper = (1.0 - progress[:, i])[:, None, None]
                delta[:, r.lm] += _interp_old(base.centres[i], d, x) * taper
            if rc.alt >= 0:
                shift = r.disp[rc.alt] - r.disp[path[-1]]
                frames[:, r.lm] += progress[:, i, None, None] * shift
            paths[r.name] = rc.path
        if delta is not None:
            flat = delta.reshape(n, -1)
            if self.smoothing:
                flat = savgol(flat, mode="nearest")
            zero = np.zeros(flat.shape[1], dtype=np.float32)
            frames += _pin_ends_old(flat, zero, zero).reshape(frames.shape)
        return frames, paths

    def _warp(self, frames, x, a):
        n, r = frames.shape[0], a.size
        pos = (x[None] + (x * (1.0 - x))[None] * a[:, None]) * (n - 1)
        i0 = np.minimum(pos.astype(np.int64), n - 2)
        w = (pos - i0).astype(np.float32)
        m = np.zeros((r, n, n), dtype=np.float32)
        ri, ti = np.arange(r)[:, None], np.arange(n)[None]
        m[ri, ti, i0] = 1.0 - w
        m[ri, ti, i0 + 1] += w
        out = frames.copy()
        for i, reg in enumerate(self._regions):
            out[:, reg.lm] = (m[i] @ frames[:, reg.lm].reshape(n, -1)).reshape(n, -1, 2)
        return out


def _session(synth, seed: int) -> list:
    """Clips of every kind, cold, warm, chained from varied ends and after clears."""
    rng = np.random.default_rng(seed)
    out, end = [], None
    for i, lab in enumerate(LABELS7 * 2):
        out.append(synth.clip(lab, rng))
        c = synth.clip(lab, rng, start=end)
        out.append(c)
        end = c.end_nodes
        out.append(synth.to_neutral(end, rng))
        out.append(synth.hint(lab, rng, start=end if i % 2 else None))
        out.append(synth.clip(lab, rng, variation=False))
        if i % 5 == 4:
            synth.cache_clear()
    return out


def _same(a, b) -> None:
    assert a.kind == b.kind and a.label == b.label and a.end_nodes == b.end_nodes
    assert a.frames.dtype == b.frames.dtype and a.frames.tobytes() == b.frames.tobytes()
    for name in a.paths:
        np.testing.assert_array_equal(a.paths[name], b.paths[name])


@pytest.mark.parametrize("smoothing", [True, False])
def test_fast_synthesis_gives_the_reference_clips_bit_for_bit(builtin_graphs, smoothing):
    fast = S.Synthesizer(builtin_graphs, smoothing=smoothing)
    ref = Reference(builtin_graphs, smoothing=smoothing)
    for seed in (0, 1, 7):
        for a, b in zip(_session(fast, seed), _session(ref, seed), strict=True):
            _same(a, b)


def test_evicted_smoothed_regions_are_rebuilt_the_same(builtin_graphs, monkeypatch):
    # a cache of 3 regions is smaller than one base (5 regions): every base evicts
    # regions the next one needs, and must still use its own
    monkeypatch.setattr(S, "SMOOTHED_SIZE", 3)
    fast = S.Synthesizer(builtin_graphs)
    ref = Reference(builtin_graphs)
    for a, b in zip(_session(fast, 3), _session(ref, 3), strict=True):
        _same(a, b)
    assert len(fast._smoothed) == 3


def test_cache_clear_forgets_smoothed_regions(builtin_graphs):
    synth = S.Synthesizer(builtin_graphs)
    synth.clip("happiness", np.random.default_rng(0))
    assert synth._smoothed
    synth.cache_clear()
    assert not synth._smoothed and not synth._cache


@pytest.mark.parametrize("m,n", [(2, 2), (2, 9), (7, 3), (30, 61), (61, 30), (1, 4)])
def test_resample_and_pin_ends_match_their_uncached_forms(m, n):
    rng = np.random.default_rng(m * 100 + n)
    seq = rng.normal(0, 50, (m, 5, 2)).astype(np.float32)
    assert resample(seq, n).tobytes() == _resample_old(seq, n).tobytes()
    y = rng.normal(0, 5, (n, 7)).astype(np.float32)
    first, last = rng.normal(0, 5, (2, 7)).astype(np.float32)
    assert (
        pin_ends(y.copy(), first, last).tobytes() == _pin_ends_old(y.copy(), first, last).tobytes()
    )


def test_one_draw_is_the_per_region_draws():
    # what the single uniform draw of a variation relies on
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    sizes = [3, 1, 7, 2]
    parts = [a.random((2, k)) for k in sizes] + [a.random(5)]
    whole = b.random(sum(2 * k for k in sizes) + 5)
    assert np.concatenate([p.ravel() for p in parts]).tobytes() == whole.tobytes()
    assert math.isclose(a.random(), b.random())


def test_lengths_on_python_floats_are_the_array_forms(builtin_graphs):
    """``_sum`` is numpy's add.reduce and the common and varied lengths their array
    forms, bit for bit, on spreads of magnitudes that make the order matter."""
    synth = S.Synthesizer(builtin_graphs)
    longest = S.Synthesizer(builtin_graphs, length_rule="longest")
    rng = np.random.default_rng(8)
    for t in range(3000):
        r = 1 + t % 12
        a = rng.normal(size=r) * 10.0 ** rng.integers(-3, 17, size=r)
        assert S._sum(a.tolist()) == float(np.add.reduce(a))
        lengths = rng.uniform(1.0, 60.0, r)
        stds = rng.uniform(0.0, 9.0, r) * (rng.random(r) < 0.7)
        w = 1.0 / (stds + S.LENGTH_STD_FLOOR) ** 2
        want = float((w * lengths).sum() / w.sum())
        assert synth._common_length(lengths.tolist(), stds.tolist()) == want
        z = float(rng.normal())
        c = S._Choice(z, lengths, stds, stds[::-1].copy(), [], None)
        mean = float((1.0 / (c.own + 1.0) ** 2 * lengths).sum() / (1.0 / (c.own + 1.0) ** 2).sum())
        assert synth._varied_length(c) == max(mean + z * float(stds.sum() / r), 0.5 * mean)
        want = float(np.maximum(lengths + z * stds, 0.5 * lengths).max())
        assert longest._varied_length(c) == want


def test_region_speeds_are_each_regions_max(builtin_graphs):
    """``_region_speeds``' one reduceat is the max per region it stands for."""
    synth = S.Synthesizer(builtin_graphs)
    rng = np.random.default_rng(9)
    for _ in range(200):
        t = int(rng.integers(2, 40))
        frames = (synth.neutral + rng.normal(size=(t, synth.n_landmarks, 2)) * 3).astype(np.float32)
        d = frames[1:] - frames[:-1]
        sq = d[..., 0] * d[..., 0]
        sq += d[..., 1] * d[..., 1]
        want = np.sqrt([float(sq[:, r.lm].max()) for r in synth._regions])
        assert synth._region_speeds(frames).tobytes() == want.tobytes()
