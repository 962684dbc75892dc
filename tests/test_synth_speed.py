"""Speed work on synthesis keeps its numbers (issue 15, session 4).

The Savitzky-Golay table stands in for ``scipy.signal`` (whose import would land in
a tick), the frame store compacts and grows without changing a stored frame, and the
vectorised pieces of variation give the bytes their loops gave.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim.motion import smoothing


@pytest.mark.parametrize("window", [3, 5, 7])
def test_savgol_table_is_scipys(window):
    from scipy.signal import savgol_coeffs

    smoothing._coeffs.cache_clear()
    smoothing._edges.cache_clear()
    want = savgol_coeffs(window, 2).astype(np.float32)
    assert smoothing._coeffs(window, 2).tobytes() == want.tobytes()
    half = window // 2
    head, tail = smoothing._edges(window, 2)
    want_head = np.stack([savgol_coeffs(window, 2, pos=i, use="dot") for i in range(half)])
    want_tail = np.stack(
        [savgol_coeffs(window, 2, pos=window - half + i, use="dot") for i in range(half)]
    )
    assert head.tobytes() == want_head.astype(np.float32).tobytes()
    assert tail.tobytes() == want_tail.astype(np.float32).tobytes()


def test_savgol_matches_scipy_filter_without_importing_it():
    """Same filter as ``savgol_filter`` (other windows fall back to scipy)."""
    from scipy.signal import savgol_filter

    rng = np.random.default_rng(3)
    for t in (3, 4, 5, 6, 9, 40):
        y = rng.normal(size=(t, 6)).astype(np.float32)
        w = min(7, t if t % 2 else t - 1)
        got = smoothing.savgol(y)
        want = savgol_filter(y, w, 2, axis=0, mode="interp")
        np.testing.assert_allclose(got, want, atol=1e-5)
    y = rng.normal(size=(30, 4)).astype(np.float32)  # a window outside the table
    np.testing.assert_allclose(
        smoothing.savgol(y, window=9, polyorder=3),
        savgol_filter(y, 9, 3, axis=0, mode="interp"),
        atol=1e-5,
    )


@pytest.mark.parametrize("mode", ["constant", "nearest"])
def test_direct_filter_is_convolve1d_bit_for_bit(mode):
    """``smoothing._convolve`` calls scipy.ndimage's C filter without ``convolve1d``'s
    wrapper: the same bytes, strided input and every window a clip uses included."""
    from scipy.ndimage import convolve1d

    rng = np.random.default_rng(5)
    for window in (3, 5, 7):
        for shape in ((window + 1, 7), (31, 136), (24, 17, 2)):
            y = (rng.normal(size=shape) * 40.0).astype(np.float32)
            for arr in (y, y[:, ::2]):
                got = smoothing._convolve(arr, window, 2, mode)
                want = convolve1d(arr, smoothing._coeffs(window, 2), axis=0, mode=mode)
                assert got.dtype == want.dtype and got.tobytes() == want.tobytes()


def test_direct_filter_is_used_here_and_a_changed_scipy_falls_back(monkeypatch):
    """The private call is checked once; one that fails or gives other bits is not used."""
    from scipy.ndimage import convolve1d

    assert smoothing._direct_filter_works()  # this scipy: the fast path is the one taken
    y = np.random.default_rng(6).normal(size=(20, 6)).astype(np.float32)
    want = convolve1d(y, smoothing._coeffs(7, 2), axis=0, mode="constant")

    def changed(*args):
        raise TypeError("correlate1d() takes 6 positional arguments")

    for broken in (changed, lambda y, w, axis, out, *rest: out.fill(0.0)):
        monkeypatch.setattr(smoothing, "_CORRELATE1D", broken)
        smoothing._direct_filter_works.cache_clear()
        assert smoothing._convolve(y, 7, 2, "constant").tobytes() == want.tobytes()
    monkeypatch.undo()
    smoothing._direct_filter_works.cache_clear()


def test_a_synthesised_clip_does_not_import_scipy_signal(builtin_graphs, tmp_path_factory):
    """Its import (0.5-1.2 s) would otherwise land in the first tick that smooths."""
    import os
    import subprocess
    import sys

    from fakes import graph_cache

    code = (
        "import sys, numpy as np\n"
        "from sim.motion.cache import graphs_for\n"
        "from sim.motion.synth import Synthesizer\n"
        "s = Synthesizer(graphs_for('builtin', compression=0.9))\n"
        "rng = np.random.default_rng(0)\n"
        "c = s.clip('happiness', rng)\n"
        "s.to_neutral(c.end_nodes, rng)\n"
        "s.clip('sadness', rng, start=c.end_nodes)\n"
        "print(sorted(m for m in sys.modules if m.startswith('scipy.signal')))\n"
    )
    env = {**os.environ, "CROWDFACE_CACHE": str(graph_cache(tmp_path_factory))}
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


class _OldStore:
    """The frame store's compaction before the speed work, clip by clip (reference)."""

    def __init__(self, store):
        self.s = store

    def compact(self, live):
        s = self.s
        keep = np.unique(live[live >= 0]).tolist()
        keep_set = set(keep)
        for cid in range(len(s.clips)):
            if cid not in keep_set:
                s.clips[cid] = None
                s.lengths[cid] = 0
        used = 0
        for cid in sorted(keep, key=lambda c: s.clips[c].offset):
            c = s.clips[cid]
            if c.offset != used:
                s.frames[used : used + c.length] = s.frames[c.offset : c.offset + c.length]
            c.offset = used
            s.offsets[cid] = used
            used += c.length
        s.used = used


def test_frame_store_compacts_as_it_did():
    from sim.frames import FrameStore

    rng = np.random.default_rng(5)
    new, old = (FrameStore(3, ("a", "b"), capacity=64) for _ in range(2))
    ref = _OldStore(old)
    for step in range(40):
        for _ in range(int(rng.integers(1, 30))):
            t = int(rng.integers(2, 700 if step % 7 == 0 else 60))
            frames = rng.normal(size=(t, 3, 2)).astype(np.float32)
            ends = {"a": int(rng.integers(9)), "b": int(rng.integers(9))}
            assert new.add(frames, ends, "x") == old.add(frames, ends, "x")
        n = len(new.clips)
        alive = np.flatnonzero(new.lengths > 0)  # faces play only clips still stored
        live = rng.choice(alive, size=int(rng.integers(0, n + 1)), replace=True).astype(np.int32)
        live[rng.random(live.size) < 0.2] = -1
        if step % 5 == 4:  # runs of neighbours: clips that move as one block
            live = alive[alive.size // 3 :].astype(np.int32)
        if rng.random() < 0.8 and step % 5 != 4:
            live = live[: live.size // 2]
        new.compact(live.copy())
        ref.compact(live.copy())
        assert new.used == old.used
        assert new.frames[: new.used].tobytes() == old.frames[: old.used].tobytes()
        assert new.offsets.tolist() == old.offsets.tolist()
        assert new.lengths.tolist() == old.lengths.tolist()
        assert [c and (c.offset, c.length) for c in new.clips] == [
            c and (c.offset, c.length) for c in old.clips
        ]


def test_clip_helper_is_np_clip_bit_for_bit():
    from sim.motion.synth import _clip

    rng = np.random.default_rng(1)
    a = np.concatenate([[-0.0, 0.0, -1.0, 1.0, 2.0, np.nan], rng.normal(size=500)])
    for lo, hi in ((0.0, 1.0), (-0.0, 1.0), (-0.95, 0.95)):
        got, want = _clip(a, lo, hi), np.clip(a, lo, hi)
        assert got.tobytes() == want.tobytes()
    ints = rng.integers(-5, 9, size=(3, 40))
    bound = np.array([[2], [0], [-1]])
    assert _clip(ints, 0, bound).tobytes() == np.clip(ints, 0, bound).tobytes()


def test_walk_centres_on_python_numbers_are_the_array_forms():
    """``_centres`` computes on Python ints and floats: the bytes of the array form."""
    from sim.motion.synth import _centres

    def array_form(counts, n):
        if n <= 1 or counts.size < 2:
            return np.linspace(0.0, 1.0, max(counts.size, 1))
        head = (int(counts[0]) - 1) // 2
        first = np.concatenate([[0], np.cumsum(counts)[:-1]])
        c = (first + (counts - 1) / 2.0 - head) / (n - 1)
        c[0], c[-1] = 0.0, 1.0
        return np.maximum.accumulate(np.clip(c, 0.0, 1.0))

    rng = np.random.default_rng(11)
    for _ in range(3000):
        counts = rng.integers(1, 9, int(rng.integers(1, 12))).astype(np.int64)
        fit = int(counts.sum() - (counts[0] - 1) // 2 - (counts[-1] - 1) // 2)
        n = fit if rng.random() < 0.8 else int(rng.integers(1, 40))
        got, want = _centres(counts, n), array_form(counts, n)
        assert got.dtype == want.dtype and got.tobytes() == want.tobytes()


def test_walk_sequence_is_the_array_forms(builtin_graphs):
    """``RegionTiming.sequence`` builds its run indices on Python ints: the rows the
    cumsum / repeat / arange form picked."""
    from sim.motion.timing import RegionTiming

    rng = np.random.default_rng(12)
    for g in builtin_graphs.regions.values():
        tm = RegionTiming(g)
        for _ in range(300):
            path = rng.integers(0, len(tm.counts), int(rng.integers(2, 10)))
            d = tm.disp[path]
            ahead = np.empty_like(d)
            ahead[1:-1] = d[2:] - d[:-2]
            ahead[0] = d[1] - d[0]
            ahead[-1] = d[-1] - d[-2]
            backwards = (tm.vel[path] * ahead).sum(axis=(1, 2)) < 0
            counts = tm.counts[path]
            base = tm.starts[path] + backwards * tm.n_run
            ends = np.cumsum(counts)
            idx = np.arange(int(ends[-1])) + np.repeat(base - (ends - counts), counts)
            idx = idx[(int(counts[0]) - 1) // 2 : idx.size - (int(counts[-1]) - 1) // 2]
            want = tm.runs[idx]
            want[0], want[-1] = d[0], d[-1]
            assert tm.sequence(path).tobytes() == want.tobytes()


def test_interp_weights_of_all_regions_are_each_regions():
    from sim.motion.synth import _centres, _interp_weights, _interp_weights_all
    from sim.motion.versions import unit_ramp

    rng = np.random.default_rng(7)
    for _ in range(200):
        cs = []
        for _ in range(int(rng.integers(1, 7))):
            p = int(rng.integers(1, 12))
            counts = rng.integers(1, 5, size=p)
            cs.append(_centres(counts, int(counts.sum())))
        if rng.random() < 0.3:  # ties: nodes that share a centre
            cs.append(np.array([0.0, 0.25, 0.25, 0.5, 1.0]))
        x = unit_ramp(int(rng.integers(2, 60)))
        i0, w = _interp_weights_all(cs, x)
        for i, c in enumerate(cs):
            j0, w0, w1 = _interp_weights(c, x)
            assert i0[i].tolist() == j0.tolist()
            assert w[i].tobytes() == w1.ravel().tobytes()
            assert (1.0 - w[i]).tobytes() == w0.ravel().tobytes()


def test_early_peak_test_is_peak_frames(builtin_graphs):
    from sim.motion.synth import PEAK_SLACK, Synthesizer
    from sim.motion.timing import peak_frames

    s = Synthesizer(builtin_graphs)
    rng = np.random.default_rng(2)
    for _ in range(300):
        n = int(rng.integers(1, 40))
        frames = s.neutral + rng.normal(scale=rng.choice([0.05, 1.0, 4.0]), size=(n, 68, 2))
        frames = frames.astype(np.float32)
        if n > 3 and rng.random() < 0.5:  # a held peak: ties at the top
            frames[n // 2 :] = frames[n // 2]
        d = frames - s.neutral
        mag = np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) @ s._region_mean
        f = peak_frames(mag)
        want = (f >= 0) & (f < n - 1 - PEAK_SLACK)
        assert s._peaks_early(frames, n).tolist() == want.tolist()


def _clip_digest(graphs) -> str:
    """sha256 of clips of every kind: each label from neutral, hints, no variation,
    a chain from varied ends with returns to neutral, and cold rebuilds."""
    import hashlib

    from sim.motion.synth import Synthesizer

    labels = ("anger", "contempt", "disgust", "fear", "happiness", "sadness", "surprise")
    h = hashlib.sha256()

    def add(clip):
        h.update(np.ascontiguousarray(clip.frames).tobytes())
        h.update(repr(sorted(clip.end_nodes.items())).encode() + clip.kind.encode())
        for name in sorted(clip.paths):
            h.update(np.asarray(clip.paths[name], np.int64).tobytes())

    for seed in (0, 1):
        s, rng = Synthesizer(graphs), np.random.default_rng(seed)
        for lab in labels:
            add(s.clip(lab, rng))
            add(s.clip(lab, None, variation=False))
            add(s.hint(lab, rng))
        end = s.clip("fear", rng).end_nodes
        for i in range(24):
            lab = labels[(3 * i + seed) % 7]
            c = s.to_neutral(end, rng) if i % 4 == 3 else s.clip(lab, rng, start=end)
            add(c)
            end = c.end_nodes
        for lab in labels[:3]:
            s.cache_clear()
            add(s.clip(lab, rng))
    return h.hexdigest()


#: ``_clip_digest`` of the ``builtin`` graphs on 0756f64, before the speed work of
#: session 4: the fast paths give the same clips, byte for byte. Changed deliberately
#: once since, by session 7's quick sigmoid fit (``sim.data.sigmoid.fit_sigmoid_quick``;
#: 3d3929e9... before): the same end nodes and lengths; frames move by 0.14 px at most
#: (0.03 px, the median of each clip's largest move). And by session 9's call cuts in
#: that fit (stacked state, first step from grid tables; the same math in another
#: float32 rounding; 3799dafb... before): the same end nodes, paths and lengths; frames
#: move by 0.0016 px at most (0.0001 px, the median of each clip's largest move).
CLIPS_SHA256 = "a9c894b5820778a2ae6d8aa31279b55b7817f0747640387b6dce4464a49e7e71"


def test_clips_are_the_bytes_before_the_speed_work(builtin_graphs):
    assert _clip_digest(builtin_graphs) == CLIPS_SHA256
