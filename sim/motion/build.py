"""Build the region motion graphs from a prepared database (paper sec. 4.1).

Per region:

1. **Sample graphs.** Every sequence becomes a sample graph. A frame's pose is its
   displacement from the sample's neutral (frame 0; the last frame of a reversed copy)
   added to the region's mean neutral. Node 0 of every sample graph is that neutral
   and takes the neutral frame. Each other frame is compared (eq. 1) with every node
   of its sample graph so far; it merges into the most similar node when that
   similarity is below the *sample threshold*, else it becomes a new node. An edge
   runs from the previous frame's node to this one (none when both are the same).
2. **Final graph.** A sample graph drawn by the seeded generator starts the final
   graph; the others follow one by one in database order. Each node of the incoming
   sample graph (its node 0 always goes to the final source) is compared with every
   node the final graph held before this sample graph came in, and merges into the
   most similar one below the *merge threshold*, else it is added; its edges follow it.

A node keeps sums (pose, velocity, frame count, run count, labels, peak lengths), so
merging is adding and every mean is exact. The source's pose stays the mean neutral.
The last frame of a forward sample marks its node as a peak of the sample's label,
with the sample's frame count. Edge weights are eq. 1 between the two final node
poses, plus ``EDGE_EPS``.

Reversed copies (``Sequence.reversed``) hold the same poses as their forward twin,
peak first. Merged on their own, their apex could land in another node than the
twin's peak (the greedy grouping starts from the other end), leaving that peak with
no way back. So a reversed copy whose forward twin is in the database (same label,
subject and frames in reverse order) walks the twin's nodes backwards: it adds its
frames to the same final nodes and the peak-to-neutral edges between them, and marks
no peak. Every node then lies on a path source -> peak -> source. A reversed copy
without a twin is built like any sample (no peak).

Speed: the frames of a batch of samples are compared with their sample graphs in
lock step (one numpy call per frame index for the whole batch), and the final merge
finds candidates with matrix products (the Frobenius distance is a lower bound of
eq. 1), then evaluates eq. 1 only on those.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse

from sim.data.labels import LABELS, NEUTRAL
from sim.data.sequence import MotionDB
from sim.errors import InputError
from sim.motion.graph import BuildParams, MotionGraphs, RegionGraph
from sim.motion.regions import DEFAULT_REGIONS, check_regions
from sim.motion.similarity import prepare_velocity, similarity_prepared

#: Added to every edge weight so that zero-distance edges survive in csgraph.
EDGE_EPS = 1e-6
#: Samples compared in lock step in stage 1, and the padded frames a batch may hold
#: (samples x longest length: bounds the batch arrays' memory for long tracks).
_BATCH = 256
_BATCH_FRAMES = 256 * 64
_K = len(LABELS)
#: m * n * k below which OpenBLAS keeps a product on one thread (65536 * 4).
_GEMM_ONE_THREAD = 262_144

#: A build's progress reporter, ``progress(done, total, note)``: called before each
#: step with the steps done so far (region builds), ``total`` None while unknown (a
#: threshold search) and ``note`` saying what runs now; the last call of a finished
#: build has ``done == total`` (``sim.motion.cache`` also ends a cache hit or a failure
#: so). The caller draws it (the CLI: a bar on a terminal).
Progress = Callable[[int, int | None, str], None]


@dataclass
class BuildInputs:
    """What the builder needs from a prepared database, computed once per database.

    Attributes
    ----------
    disp : list of ndarray, shape (T_i, L, 2), float64
        Every frame's displacement from its sample's neutral frame.
    vel : list of ndarray, shape (T_i, L, 2), float64
        Landmark velocities (``np.gradient`` over frames, px/frame), neutral-to-peak
        direction (negated for reversed copies).
    ref : ndarray, shape (S,), int64
        Index of each sample's neutral frame (0, or T_i - 1 when reversed).
    label : ndarray, shape (S,), int64
        Index of each sample's label in ``LABELS``.
    reversed : ndarray, shape (S,), bool
    twin : ndarray, shape (S,), int64
        For a reversed copy, the index of its forward twin; -1 otherwise.
    neutral : ndarray, shape (L, 2), float32
        Mean neutral face (``meta["mean_neutral"]`` of the prepared database, else the
        mean of the forward samples' first frames).
    regions : dict of str to ndarray
        Region name -> sorted landmark indices.
    db_hash : str
    """

    disp: list[np.ndarray]
    vel: list[np.ndarray]
    ref: np.ndarray
    label: np.ndarray
    reversed: np.ndarray
    twin: np.ndarray
    neutral: np.ndarray
    regions: dict[str, np.ndarray]
    db_hash: str

    @property
    def n_samples(self) -> int:
        return len(self.disp)

    @property
    def lengths(self) -> np.ndarray:
        return np.array([d.shape[0] for d in self.disp], dtype=np.int64)

    @property
    def n_poses(self) -> int:
        return int(self.lengths.sum())

    @property
    def n_transitions(self) -> int:
        return int((self.lengths - 1).sum())

    @classmethod
    def from_db(
        cls, db: MotionDB, regions: Mapping[str, tuple[int, ...] | list[int]] = DEFAULT_REGIONS
    ) -> BuildInputs:
        regs = check_regions(regions, db.n_landmarks)
        disp, vel, ref, label, rev = [], [], [], [], []
        forward: dict[tuple, int] = {}
        for i, s in enumerate(db.sequences):
            if not s.reversed:
                forward.setdefault(_twin_key(s.label, s.subject, s.frames), i)
        twin = np.full(len(db.sequences), -1, dtype=np.int64)
        for i, s in enumerate(db.sequences):
            if s.reversed:
                twin[i] = forward.pop(_twin_key(s.label, s.subject, s.frames[::-1]), -1)
        for s in db.sequences:
            f = s.frames.astype(np.float64)
            r = f.shape[0] - 1 if s.reversed else 0
            v = np.gradient(f, axis=0)
            disp.append(f - f[r])
            vel.append(-v if s.reversed else v)
            ref.append(r)
            label.append(LABELS.index(s.label))
            rev.append(s.reversed)
        neutral = db.meta.get("mean_neutral")
        if neutral is None:
            firsts = [s.frames[0] for s in db.sequences if not s.reversed]
            neutral = np.mean(firsts or [s.frames[-1] for s in db.sequences], axis=0)
        neutral = np.asarray(neutral, dtype=np.float32)
        if neutral.shape != (db.n_landmarks, 2):
            raise InputError(
                f"mean neutral of shape {neutral.shape} does not match {db.n_landmarks} landmarks",
                db.meta.get("spec", "db"),
            )
        return cls(
            disp=disp,
            vel=vel,
            ref=np.array(ref, dtype=np.int64),
            label=np.array(label, dtype=np.int64),
            reversed=np.array(rev, dtype=bool),
            twin=twin,
            neutral=neutral,
            regions=regs,
            db_hash=db.content_hash(),
        )


def _twin_key(label: str, subject: str, frames: np.ndarray) -> tuple:
    digest = hashlib.sha256(np.ascontiguousarray(frames, dtype=np.float32).tobytes())
    return (label, subject, frames.shape, digest.hexdigest())


@dataclass
class SampleGraph:
    """One sample's graph in sums (stage 1 output), for one region.

    Attributes
    ----------
    pose_sum, vel_sum : ndarray, shape (n, Lr, 2), float64
        Sums over the frames merged into each node.
    frames : ndarray, shape (n,), float64
        Frames merged into each node.
    runs : ndarray, shape (n,), float64
        Runs of consecutive frames merged into each node.
    edges : ndarray, shape (E, 2), int64
        Directed (from, to) node pairs, in frame order.
    peak : int
        Node of the last frame of a forward sample, -1 for reversed copies.
    """

    pose_sum: np.ndarray
    vel_sum: np.ndarray
    frames: np.ndarray
    runs: np.ndarray
    edges: np.ndarray
    peak: int


def build_graphs(
    db: MotionDB,
    params: BuildParams,
    regions: Mapping[str, tuple[int, ...] | list[int]] = DEFAULT_REGIONS,
    *,
    progress: Progress | None = None,
) -> MotionGraphs:
    """Build one motion graph per region from a prepared database.

    Parameters
    ----------
    db : MotionDB
        Prepared (``sim.data.prepare.prepare``): aligned, reversed copies appended.
    params : BuildParams
        Thresholds, or a target compression to search the thresholds for.
    regions : mapping of str to sequence of int
        Region name -> landmark indices.
    progress : Progress or None
        Told about every region build (``Progress``); None: silent.

    Returns
    -------
    MotionGraphs
    """
    return build_from_inputs(BuildInputs.from_db(db, regions), params, progress=progress)


def build_from_inputs(
    inputs: BuildInputs, params: BuildParams, *, progress: Progress | None = None
) -> MotionGraphs:
    """``build_graphs`` on precomputed inputs (the threshold search reuses them)."""
    if not params.has_thresholds:
        from sim.motion.thresholds import search_thresholds

        return search_thresholds(inputs, params, progress=progress)
    t0 = time.perf_counter()
    rng = np.random.default_rng(params.seed)
    first = int(rng.integers(int((inputs.twin < 0).sum())))  # among samples built on their own
    graphs = {}
    n = len(inputs.regions)
    for k, (name, idx) in enumerate(inputs.regions.items()):
        if progress is not None:
            progress(k, n, name)
        graphs[name] = _build_region(inputs, name, idx, params, first)
    if progress is not None:
        progress(n, n, "built")
    return MotionGraphs(
        regions=graphs,
        neutral=inputs.neutral.copy(),
        n_landmarks=int(inputs.neutral.shape[0]),
        params=params,
        db_hash=inputs.db_hash,
        n_poses=inputs.n_poses,
        n_transitions=inputs.n_transitions,
        meta={"build_s": round(time.perf_counter() - t0, 4)},
    )


def build_params_with(params: BuildParams, scale: float) -> BuildParams:
    """``params`` with thresholds ``scale`` and ``ratio * scale``."""
    return replace(params, sample_threshold=scale, merge_threshold=params.ratio * scale)


# --------------------------------------------------------------------------- stage 1


def sample_graphs(
    inputs: BuildInputs, landmarks: np.ndarray, threshold: float, lam: float
) -> list[SampleGraph | None]:
    """Stage 1 for one region: one ``SampleGraph`` per sample, in database order
    (None for reversed copies with a twin: they follow the twin's nodes)."""
    lengths = inputs.lengths
    order = np.argsort(-lengths, kind="stable")
    order = order[inputs.twin[order] < 0]
    out: list[SampleGraph | None] = [None] * inputs.n_samples
    start = 0
    while start < order.size:
        rows = max(1, min(_BATCH, _BATCH_FRAMES // int(lengths[order[start]])))
        batch = order[start : start + rows]
        start += rows
        for i, g in zip(
            batch, _sample_batch(inputs, batch, landmarks, threshold, lam), strict=True
        ):
            out[i] = g
    return out  # type: ignore[return-value]


def _sample_batch(
    inputs: BuildInputs, batch: np.ndarray, landmarks: np.ndarray, thr: float, lam: float
) -> list[SampleGraph]:
    """Stage 1 for samples ``batch`` (sorted by length, longest first) in lock step."""
    lengths = inputs.lengths[batch]
    c, tmax, lr = batch.size, int(lengths[0]), landmarks.size
    x = np.zeros((c, tmax, lr, 2))
    v = np.zeros((c, tmax, lr, 2))
    for j, i in enumerate(batch):
        x[j, : lengths[j]] = inputs.disp[i][:, landmarks]
        v[j, : lengths[j]] = inputs.vel[i][:, landmarks]
    uv = prepare_velocity(v)
    ref = inputs.ref[batch]
    rev = inputs.reversed[batch]

    psum = np.zeros((c, tmax, lr, 2))  # a sample graph has at most T nodes
    vsum = np.zeros((c, tmax, lr, 2))
    mean = np.zeros((c, tmax, lr, 2))
    umean = np.zeros((c, tmax, lr, 3))
    frames = np.zeros((c, tmax))
    runs = np.zeros((c, tmax))
    n = np.ones(c, dtype=np.int64)  # node 0 (the neutral) exists from the start
    prev = np.full(c, -1, dtype=np.int64)
    e_src = np.full((c, tmax), -1, dtype=np.int64)
    e_dst = np.full((c, tmax), -1, dtype=np.int64)
    peak = np.full(c, -1, dtype=np.int64)
    slots = np.arange(tmax)

    for t in range(tmax):
        a = int((lengths > t).sum())  # sorted longest first: rows :a are still running
        rows = np.arange(a)
        nmax = int(n[:a].max())
        s = similarity_prepared(
            x[:a, t, None], uv[:a, t, None], mean[:a, :nmax], umean[:a, :nmax], lam
        )
        s[slots[None, :nmax] >= n[:a, None]] = np.inf
        best = np.argmin(s, axis=1)
        merge = s[rows, best] < thr
        force = ref[:a] == t
        target = np.where(force, 0, np.where(merge, best, n[:a]))
        n[:a] += ~(merge | force)

        psum[rows, target] += x[rows, t]
        vsum[rows, target] += v[rows, t]
        frames[rows, target] += 1.0
        p = prev[:a]
        runs[rows, target] += target != p
        step = (p >= 0) & (target != p)
        e_src[rows[step], t] = p[step]
        e_dst[rows[step], t] = target[step]
        prev[:a] = target
        last = (lengths[:a] == t + 1) & ~rev[:a]
        peak[rows[last]] = target[last]

        w = frames[rows, target][:, None, None]
        mean[rows, target] = np.where(target[:, None, None] == 0, 0.0, psum[rows, target] / w)
        umean[rows, target] = prepare_velocity(vsum[rows, target] / w)

    out = []
    for j in range(c):
        k = int(n[j])
        keep = e_src[j] >= 0
        out.append(
            SampleGraph(
                pose_sum=psum[j, :k].copy(),
                vel_sum=vsum[j, :k].copy(),
                frames=frames[j, :k].copy(),
                runs=runs[j, :k].copy(),
                edges=np.stack([e_src[j, keep], e_dst[j, keep]], axis=1),
                peak=int(peak[j]),
            )
        )
    return out


# --------------------------------------------------------------------------- stage 2


class _FinalGraph:
    """Growing node arrays (capacity doubles) of the final graph of one region."""

    def __init__(self, lr: int, cap: int = 256) -> None:
        self.lr = lr
        self.n = 0
        self._alloc(cap)
        self.edges: list[np.ndarray] = []

    def _alloc(self, cap: int) -> None:
        lr = self.lr
        new = {
            "psum": np.zeros((cap, lr, 2)),
            "vsum": np.zeros((cap, lr, 2)),
            "frames": np.zeros(cap),
            "runs": np.zeros(cap),
            "labels": np.zeros((cap, _K), dtype=bool),
            "pk_n": np.zeros((cap, _K)),
            "pk_s": np.zeros((cap, _K)),
            "pk_q": np.zeros((cap, _K)),
            "mean": np.zeros((cap, lr, 2)),
            "umean": np.zeros((cap, lr, 3)),
            "sqn": np.zeros(cap),
        }
        for k, arr in new.items():
            old = getattr(self, k, None)
            if old is not None:
                arr[: self.n] = old[: self.n]
            setattr(self, k, arr)
        self.cap = cap

    def reserve(self, extra: int) -> None:
        if self.n + extra > self.cap:
            self._alloc(max(2 * self.cap, self.n + extra))

    def refresh(self, idx: np.ndarray) -> None:
        """Recompute the means of nodes ``idx`` from their sums (source pinned at 0)."""
        w = self.frames[idx][:, None, None]
        m = self.psum[idx] / w
        m[idx == 0] = 0.0
        self.mean[idx] = m
        self.umean[idx] = prepare_velocity(self.vsum[idx] / w)
        self.sqn[idx] = np.einsum("nij,nij->n", m, m)


def _small_products(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a.reshape(M, -1) @ b.reshape(N, -1).T`` as products small enough for BLAS to
    run on one thread: threading a (10 x 40) by (40 x 5000) product costs far more than
    it gains, worst of all on a pinned core where the threads take turns."""
    a2, b2 = a.reshape(a.shape[0], -1), b.reshape(b.shape[0], -1)
    step = max(64, _GEMM_ONE_THREAD // max(1, a2.shape[0] * a2.shape[1]))
    if b2.shape[0] <= step:
        return a2 @ b2.T
    out = np.empty((a2.shape[0], b2.shape[0]))
    for j in range(0, b2.shape[0], step):
        np.matmul(a2, b2[j : j + step].T, out=out[:, j : j + step])
    return out


def _merge_sample(
    fg: _FinalGraph, g: SampleGraph, label: int, length: int, thr: float, lam: float
) -> np.ndarray:
    """Merge sample graph ``g`` into the final graph ``fg`` (first call: copy it in).

    Returns the final node of each sample node, shape (n,), int64.
    """
    m = g.frames.size
    mapping = np.zeros(m, dtype=np.int64)
    if fg.n and m > 1:
        qm = g.pose_sum[1:] / g.frames[1:, None, None]
        qu = prepare_velocity(g.vel_sum[1:] / g.frames[1:, None, None])
        nf = fg.n
        fm = fg.mean[:nf]
        # Frobenius distance <= eq. 1 (sum of landmark distances >= their root sum of
        # squares; the velocity term only adds): a product finds every candidate.
        qsq = np.einsum("nij,nij->n", qm, qm)
        d2 = qsq[:, None] + fg.sqn[None, :nf] - 2.0 * _small_products(qm, fm)
        qi, fj = np.nonzero(d2 < thr * thr * (1 + 1e-9) + 1e-9)
        best = np.full(m - 1, -1, dtype=np.int64)
        if qi.size:
            s = similarity_prepared(qm[qi], qu[qi], fm[fj], fg.umean[fj], lam)
            ok = s < thr
            qi, fj, s = qi[ok], fj[ok], s[ok]
            o = np.lexsort((s, qi))
            first = np.unique(qi[o], return_index=True)[1]
            best[qi[o][first]] = fj[o][first]
        mapping[1:] = best
        new = np.flatnonzero(mapping < 0)
    else:
        new = np.arange(1 if fg.n else 0, m)
    fg.reserve(new.size)
    mapping[new] = fg.n + np.arange(new.size)
    fg.n += new.size
    _accumulate(fg, g, mapping, label, length)
    return mapping


def _accumulate(
    fg: _FinalGraph, g: SampleGraph, mapping: np.ndarray, label: int, length: int
) -> None:
    """Add sample graph ``g``'s sums, labels, peak and edges to final nodes ``mapping``."""
    np.add.at(fg.psum, mapping, g.pose_sum)
    np.add.at(fg.vsum, mapping, g.vel_sum)
    np.add.at(fg.frames, mapping, g.frames)
    np.add.at(fg.runs, mapping, g.runs)
    fg.labels[mapping, label] = True
    if g.peak >= 0:
        p = mapping[g.peak]
        fg.pk_n[p, label] += 1.0
        fg.pk_s[p, label] += length
        fg.pk_q[p, label] += float(length) ** 2
    fg.refresh(np.unique(mapping))
    if g.edges.size:
        e = mapping[g.edges]
        fg.edges.append(e[e[:, 0] != e[:, 1]])


def _build_region(
    inputs: BuildInputs, name: str, landmarks: np.ndarray, params: BuildParams, first: int
) -> RegionGraph:
    lam = params.lam
    sgs = sample_graphs(inputs, landmarks, float(params.sample_threshold), lam)
    lengths = inputs.lengths
    fg = _FinalGraph(landmarks.size, cap=max(256, 2 * max(int(lengths.max()), 1)))
    thr = float(params.merge_threshold)
    twins = {int(t): i for i, t in enumerate(inputs.twin) if t >= 0}
    own = [i for i, g in enumerate(sgs) if g is not None]
    for i in [own[first], *own[:first], *own[first + 1 :]]:
        mapping = _merge_sample(fg, sgs[i], int(inputs.label[i]), int(lengths[i]), thr, lam)
        j = twins.get(i)
        if j is not None:  # the reversed copy walks the same nodes backwards
            _accumulate(fg, _reversed(sgs[i]), mapping, int(inputs.label[j]), int(lengths[j]))
    return _finish(fg, name, landmarks, inputs.neutral[landmarks], lam)


def _reversed(g: SampleGraph) -> SampleGraph:
    """The sample graph of ``g``'s reversed copy: same nodes, edges backwards, no peak."""
    return SampleGraph(g.pose_sum, g.vel_sum, g.frames, g.runs, g.edges[::-1, ::-1], -1)


def _finish(
    fg: _FinalGraph, name: str, landmarks: np.ndarray, neutral: np.ndarray, lam: float
) -> RegionGraph:
    n = fg.n
    labels = fg.labels[:n].copy()
    labels[0, LABELS.index(NEUTRAL)] = True
    pk_n = fg.pk_n[:n]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_len = fg.pk_s[:n] / pk_n
        var = np.maximum(fg.pk_q[:n] / pk_n - mean_len**2, 0.0)
    edges = np.concatenate(fg.edges) if fg.edges else np.zeros((0, 2), dtype=np.int64)
    key = np.unique(edges[:, 0] * n + edges[:, 1])
    src, dst = key // n, key % n
    w = similarity_prepared(fg.mean[src], fg.umean[src], fg.mean[dst], fg.umean[dst], lam)
    mat = scipy.sparse.csr_matrix(
        ((w + EDGE_EPS).astype(np.float32), (src.astype(np.int32), dst.astype(np.int32))),
        shape=(n, n),
    )
    w_frames = fg.frames[:n]
    return RegionGraph(
        name=name,
        landmarks=landmarks.astype(np.int64),
        neutral=np.asarray(neutral, dtype=np.float32),
        disp=fg.mean[:n].astype(np.float32),
        vel=(fg.vsum[:n] / w_frames[:, None, None]).astype(np.float32),
        merge_count=(w_frames / fg.runs[:n]).astype(np.float32),
        labels=labels,
        peak=pk_n > 0,
        peak_len_mean=mean_len.astype(np.float32),
        peak_len_std=np.sqrt(var).astype(np.float32),
        edges=mat,
    )
