"""Motion synthesis from region motion graphs (paper sec. 5 and 5.1).

A request (go to a label, return to neutral, hint) becomes, per region, a shortest
walk through the region graph (``paths``), timed from the nodes' merge counts and the
peaks' remembered durations (``timing``), with every region resampled to one common
length (step 3; ``length_rule``) and smoothed (``smoothing``). That deterministic
*base* clip depends only on the start and target nodes, so it is cached (LRU): a
repeated request costs a lookup, while a start not seen before (an idle hop, the
varied end of the last clip) builds its base, sigmoid fit included (bench records
``synth_clip_cold_ms`` and ``synth_chain_ms`` beside the cache-hit ``synth_clip_ms``).

Variation (sec. 5.1) is applied on top of the base, per clip and per region: the
peak is swapped for another peak of the same label (another sample's version of the
expression, also where the nearest peak is the start itself, as for a region a label
leaves still) and shifts the region along the clip's progress curve; the duration is
drawn from the chosen peaks' normal distributions (the base is resampled in time);
interior nodes swapped for labelled neighbours add their pose difference
(interpolated at the nodes' times and Savitzky-Golay smoothed, so the sigmoid fit
does not erase it); and each region's onset is warped in time on its own, ends fixed.
A warp or swap that would make a neutral-to-peak region peak early is undone. All
draws come from the caller's generator, in a fixed order.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from sim.data.labels import LABELS, NEUTRAL, normalise_label
from sim.errors import SynthesisError
from sim.motion.clip import Clip
from sim.motion.paths import RegionPaths
from sim.motion.smoothing import pin_ends, savgol, smooth
from sim.motion.timing import PEAK_TOL, PEAK_TOL_PX, STILL_PX, RegionTiming, resample
from sim.motion.variation import Neighbours, draw_z
from sim.motion.versions import fastest_speed, region_progress, unit_ramp

NEUTRAL_TO_PEAK = "neutral-to-peak"
PEAK_TO_PEAK = "peak-to-peak"
TO_NEUTRAL = "to-neutral"
HINT = "hint"
#: Kinds whose coordinates follow an onset curve, so the sigmoid fit applies.
SIGMOID_KINDS = frozenset({NEUTRAL_TO_PEAK, TO_NEUTRAL})
#: Frames before the end a varied neutral-to-peak region may peak (else its swap is undone).
PEAK_SLACK = 2
#: Rules for the common region length (see ``Synthesizer``).
LENGTH_RULES = ("precision", "longest")
#: Floor (frames) added to a peak's length spread in the precision weights.
LENGTH_STD_FLOOR = 1.0
#: Onset warps (see ``Synthesizer._warp``): region i gets ``a = GLOBAL_WARP * u0 +
#: REGION_WARP * ui`` (u uniform in [-1, 1], ``|a| <= MAX_WARP``), which moves its
#: onset centre by about a / 4 of the clip. Measured on ``builtin`` (time at which a
#: region is half way, as a share of the clip): across samples it varies by 0.085
#: (std; base clips 0.04) and across one sample's regions by 0.064 (sigmoid-cleaned;
#: 0.089 raw; base clips 0.056); these warps give 0.089 and 0.076.
GLOBAL_WARP = 0.6
REGION_WARP = 0.4
MAX_WARP = 0.95
#: Share of the graphs' 99.9th percentile node speed that variation may reach.
SPEED_SHARE = 0.9
#: Base clips kept (least recently used dropped first; ~16 kB each).
CACHE_SIZE = 1024
#: Smoothed region walks kept (``Synthesizer._smooth_regions``; ~1-5 kB each).
SMOOTHED_SIZE = 4096
#: Timed region walks kept (``Synthesizer._walk``; ~1-5 kB each, like the smoothed ones).
WALKS_SIZE = 4096
#: A start whose every region is within this (mean landmark px) of the neutral source,
#: as idle hops leave a face, counts as neutral: its clip is neutral-to-peak.
NEAR_NEUTRAL_PX = 1.5


@dataclass(slots=True)
class _Region:
    name: str
    paths: RegionPaths
    timing: RegionTiming
    nbrs: Neighbours
    lm: np.ndarray | slice  # landmark selector into (L,): a slice when contiguous
    disp: np.ndarray  # (N, Lr, 2)


@dataclass(slots=True)
class _Base:
    frames: np.ndarray  # (T0, L, 2) float32, smoothed
    paths: list[np.ndarray]  # per region, the walk
    lengths: np.ndarray  # (R,) neutral-to-peak (or transition) frames at the db rate
    stds: np.ndarray  # (R,) their spread, for variation
    own_stds: np.ndarray  # (R,) the peaks' own spread, for the common length's weights
    centres: list[np.ndarray]  # per region (P,), node centres in normalised time
    progress: np.ndarray  # (T0, R) float32, 0 at the start pose .. 1 at the end pose
    label: int  # label index the swaps look for (-1: none)
    kind: str
    out_label: str  # the Clip's label
    # what variation needs that depends on the base (and the varied length n) only,
    # filled on first use: each clip would otherwise recompute it
    n_draws: int = 0  # uniform draws of one variation (swaps, then warps)
    path_lists: list | None = None  # the walks as lists
    lists: tuple | None = None  # lengths, stds and own_stds as lists of floats
    swap_tables: list | None = None  # per region (None: no swaps), per interior node,
    # its neighbours that carry the label
    alts: list | None = None  # per region, the peaks its end may be swapped for
    at_n: dict | None = None  # per n (and "size", "table"): what variation reads


@dataclass(slots=True)
class _RegionChoice:
    path: np.ndarray  # the walk after the swaps (the base's, read-only, if unchanged)
    swaps: tuple[np.ndarray, np.ndarray] | None  # (positions in the walk, new nodes)
    alt: int  # the peak swapped in (-1: the walk's own peak)


@dataclass(slots=True)
class _Choice:
    """Every random choice of one variation (``Synthesizer._choose``)."""

    z: float  # the duration draw (standard normal)
    lengths: list[float] | np.ndarray  # (R,) onset lengths of the chosen peaks
    stds: list[float] | np.ndarray  # (R,) their spread
    own: list[float] | np.ndarray  # (R,) the peaks' own spread
    regions: list[_RegionChoice]
    warps: np.ndarray | None  # (R,) onset warps; None for hints


class Synthesizer:
    """Clips from the region graphs of one database.

    Parameters
    ----------
    graphs : MotionGraphs
    smoothing : bool
        Savitzky-Golay (+ sigmoid fit where it applies); off gives the raw timed walk.
    fps : float
        Frame rate of the clips made.
    db_fps : float
        Frame rate of the database the graphs were learned from (CK+: 30).
    swap_prob : float
        Chance that an interior walk node is swapped for a neighbour (variation).
    peak_swap_prob : float
        Chance that the peak is swapped for a nearby peak of the same label.
    length_rule : str
        The one length every region is resampled to (step 3). ``"precision"``
        (default): the regions' peak lengths averaged with weights
        ``1 / (own std + 1 frame)^2``, so a peak whose samples agree on their duration
        counts most; ``"longest"``: the paper's longest region, which is the maximum of
        noisy estimates and so runs long (on ``builtin`` at 90% compression: 1.74 +- 3.16
        frames off the samples' lengths, against 0.07 +- 0.49 for ``"precision"``).
    max_speed : float or None
        Fastest landmark motion (px per database frame) variation may produce: a
        varied clip that moves any landmark faster (a short draw, a swap) is stretched
        in time until it does not (a base already faster is never made faster).
        Default: ``SPEED_SHARE`` of the 99.9th percentile of the graphs' node landmark
        speeds, i.e. just under the fastest motion recorded.
    """

    def __init__(
        self,
        graphs,
        *,
        smoothing: bool = True,
        fps: float = 30.0,
        db_fps: float = 30.0,
        swap_prob: float = 0.3,
        peak_swap_prob: float = 0.9,
        length_rule: str = "precision",
        max_speed: float | None = None,
    ) -> None:
        if length_rule not in LENGTH_RULES:
            raise SynthesisError(
                f"unknown length rule {length_rule!r} (expected one of {', '.join(LENGTH_RULES)})",
                param="length_rule",
            )
        self.length_rule = length_rule
        for name, v in (("fps", fps), ("db_fps", db_fps)):
            if not (math.isfinite(v) and v > 0):
                raise SynthesisError(f"{name} must be a positive number, got {v!r}", param=name)
        for name, v in (("swap_prob", swap_prob), ("peak_swap_prob", peak_swap_prob)):
            if not 0.0 <= v <= 1.0:
                raise SynthesisError(f"{name} must lie in [0, 1], got {v!r}", param=name)
        self.graphs = graphs
        self.neutral = np.asarray(graphs.neutral, dtype=np.float32)
        self.n_landmarks = int(graphs.n_landmarks)
        if self.neutral.shape != (self.n_landmarks, 2):
            raise SynthesisError(
                f"graphs: neutral face of shape {self.neutral.shape} for "
                f"{self.n_landmarks} landmarks",
                param="graphs",
            )
        self.smoothing = smoothing
        self.fps = float(fps)
        self.db_fps = float(db_fps)
        self.swap_prob = float(swap_prob)
        self.peak_swap_prob = float(peak_swap_prob)
        self._regions = [self._region(g) for g in graphs.regions.values()]
        if max_speed is None:
            speeds = np.concatenate(
                [np.linalg.norm(r.timing.vel, axis=-1).ravel() for r in self._regions]
            )
            max_speed = SPEED_SHARE * float(np.percentile(speeds, 99.9))
        if not (math.isfinite(max_speed) and max_speed > 0):
            raise SynthesisError(
                f"max_speed must be positive, got {max_speed!r}", param="max_speed"
            )
        self.max_speed = float(max_speed)
        self._index = {r.name: i for i, r in enumerate(self._regions)}
        self._sources = tuple(0 for _ in self._regions)
        covered = np.zeros(self.n_landmarks, dtype=bool)
        # (L, R): region means of per-landmark values
        self._region_mean = np.zeros((self.n_landmarks, len(self._regions)), np.float32)
        for i, g in enumerate(graphs.regions.values()):
            lm = np.asarray(g.landmarks, dtype=np.int64)
            covered[lm] = True
            self._region_mean[lm, i] = 1.0 / lm.size
        self._outside = np.flatnonzero(~covered)  # landmarks that stay at the neutral
        self._landmarks = [np.asarray(g.landmarks, np.int64) for g in graphs.regions.values()]
        self._widths = [lm.size for lm in self._landmarks]
        self._column_sets: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
        self._all_regions = tuple(range(len(self._landmarks)))
        self._region_starts = np.cumsum([0] + self._widths[:-1])  # where each region begins
        # region of each landmark (variation moves a landmark with its region's
        # progress); an outside landmark's shift is 0, so any column does
        self._region_of = np.argmax(self._region_mean > 0, axis=1)
        # the same per coordinate (L * 2,): one take spreads (n, R) values to (n, L, 2)
        self._region_of2 = np.repeat(self._region_of, 2)
        self._overlap = bool((np.count_nonzero(self._region_mean, axis=1) > 1).any())
        self._region_mask = (self._region_mean > 0).astype(np.float32)  # (L, R) 0/1
        self._cache: OrderedDict[tuple, _Base] = OrderedDict()
        # (region, walk, length, hint turn, sigmoid) -> smoothed (T, Lr, 2) frames
        self._smoothed: OrderedDict[tuple, np.ndarray] = OrderedDict()
        # (region, kind, label, start, target) -> what ``_walk`` returns
        self._walks: dict[tuple, tuple] = {}
        # (label, start) -> the nearest peaks and the clip kind (``clip``); like the
        # shortest-path trees they depend on the graphs only, so cache_clear keeps them
        self._targets: dict[tuple, tuple] = {}

    def _region(self, g) -> _Region:
        lm = np.asarray(g.landmarks, dtype=np.int64)
        if lm.size == 0:
            raise SynthesisError(f"graphs: region {g.name!r} has no landmarks", param="graphs")
        if lm.min() < 0 or lm.max() >= self.n_landmarks:
            raise SynthesisError(
                f"graphs: region {g.name!r} indexes landmarks {int(lm.min())}..{int(lm.max())} "
                f"but the face has {self.n_landmarks}",
                param="graphs",
            )
        disp = np.asarray(g.disp, dtype=np.float32)
        if disp.ndim != 3 or disp.shape[1:] != (lm.size, 2) or disp.shape[0] < 1:
            raise SynthesisError(
                f"graphs: region {g.name!r} has node poses of shape {disp.shape} "
                f"for {lm.size} landmarks",
                param="graphs",
            )
        contiguous = bool(np.all(np.diff(lm) == 1))
        sel = slice(int(lm[0]), int(lm[-1]) + 1) if contiguous else lm
        return _Region(g.name, RegionPaths(g), RegionTiming(g), Neighbours(g), sel, disp)

    # -- public API ------------------------------------------------------------------

    @property
    def regions(self) -> list[str]:
        return [r.name for r in self._regions]

    @property
    def landmark_regions(self) -> np.ndarray:
        """(L,) int: the region (index into ``regions``) of each landmark, -1 outside
        every region (a landmark in two regions counts as the first's)."""
        out = self._region_of.copy()
        out[self._outside] = -1
        return out

    def source_nodes(self) -> dict[str, int]:
        """The neutral source node of every region (node 0)."""
        return {r.name: 0 for r in self._regions}

    def clip(
        self,
        to_label: str,
        rng: np.random.Generator | None = None,
        *,
        start: Mapping[str, int] | None = None,
        variation: bool = True,
    ) -> Clip:
        """Walk from ``start`` (default: neutral) to the nearest peaks of ``to_label``.

        From the neutral source (or nodes within ``NEAR_NEUTRAL_PX`` of it, where idle
        hops leave a face) this is a neutral-to-peak clip; from another expression's
        peak, a peak-to-peak transition. ``to_label='neutral'`` is
        ``to_neutral``. Raises ``SynthesisError`` for an unknown label, a label no
        peak carries, or an unknown start node.
        """
        k = self._label(to_label)
        starts = self._starts(start)
        if k == LABELS.index(NEUTRAL):
            return self.to_neutral(
                dict(zip(self.regions, starts, strict=True)), rng, variation=variation
            )
        hit = self._targets.get((k, starts))
        if hit is None:  # kept: the crowd asks the same few (label, start) pairs again
            targets = tuple(
                r.paths.nearest_peak(s, k) for r, s in zip(self._regions, starts, strict=True)
            )
            hit = (targets, self._kind(starts))
            if len(self._targets) >= WALKS_SIZE:  # oldest first
                del self._targets[next(iter(self._targets))]
            self._targets[(k, starts)] = hit
        targets, kind = hit
        return self._make(kind, k, starts, targets, rng, variation)

    def clip_to(
        self,
        targets: Mapping[str, int],
        to_label: str,
        rng: np.random.Generator | None = None,
        *,
        start: Mapping[str, int] | None = None,
        variation: bool = False,
    ) -> Clip:
        """Like ``clip`` but to given target nodes (one per region), e.g. one sample's peaks."""
        k = self._label(to_label)
        starts = self._starts(start)
        missing = [r.name for r in self._regions if r.name not in targets]
        if missing:
            raise SynthesisError(
                f"no target node for region(s) {', '.join(missing)}", param="targets"
            )
        tg = tuple(r.paths.check_node(targets[r.name]) for r in self._regions)
        kind = self._kind(starts)
        return self._make(kind, k, starts, tg, rng, variation)

    def to_neutral(
        self,
        start: Mapping[str, int],
        rng: np.random.Generator | None = None,
        *,
        variation: bool = True,
    ) -> Clip:
        """Return from ``start`` to the neutral source through the reversed copies."""
        starts = self._starts(start)
        return self._make(TO_NEUTRAL, LABELS.index(NEUTRAL), starts, self._sources, rng, variation)

    def hint(
        self,
        to_label: str,
        rng: np.random.Generator | None = None,
        *,
        start: Mapping[str, int] | None = None,
        fraction: float = 0.35,
        variation: bool = True,
    ) -> Clip:
        """A hint of ``to_label``: out along the first nodes of each walk and back.

        Used by mood decay. The clip follows the first ``fraction`` of the timed walk
        towards the label's peaks (the initial path nodes only), then retraces it, so it
        starts and ends on ``start``: ``end_nodes == start`` and no return clip is
        needed. Variation draws the duration only (swapping a node on a walk that is
        retraced would make the way back differ from the way out).
        """
        if not (math.isfinite(fraction) and 0.0 < fraction <= 1.0):
            raise SynthesisError(
                f"hint fraction must lie in (0, 1], got {fraction!r}", param="fraction"
            )
        k = self._label(to_label)
        if k == LABELS.index(NEUTRAL):
            raise SynthesisError("a hint needs an expression label, got 'neutral'", param="label")
        starts = self._starts(start)
        targets = tuple(
            r.paths.nearest_peak(s, k) for r, s in zip(self._regions, starts, strict=True)
        )
        return self._make(HINT, k, starts, targets, rng, variation, fraction=float(fraction))

    def repeak(
        self, frames: np.ndarray, end_nodes: Mapping[str, int], label: str, rng: np.random.Generator
    ) -> tuple[np.ndarray, dict[str, int]]:
        """Another version of a made clip that ends on other peaks of ``label``.

        Each region's end node is swapped for one of its nearest other peaks of the
        label (``Neighbours.peak_alternatives``; a region without one keeps its end),
        and the region moves there along its own progress through the clip, as a peak
        swap of variation does: the start is kept, the new peak is reached at the end.
        A swap that would make a region of the clip peak before its end, or move
        faster than ``max_speed``, is not made.
        The clip keeps its length (what the crowd does, and when, is unchanged). Costs
        a few array operations per region, no walk, timing or smoothing: it is how
        faces that share a clip in one tick (``SynthesisSystem``) get their own.

        Parameters
        ----------
        frames : ndarray, shape (T, L, 2)
            The clip (e.g. from the frame store); not changed.
        end_nodes : region -> its end node.
        label : the clip's label (a peak label; ``neutral`` returns the clip as is).
        rng : the draws (one per region, in region order).

        Returns
        -------
        frames : ndarray, shape (T, L, 2), float32, a new array
        end_nodes : dict, region -> node
        """
        k = self._label(label)
        ends = {r.name: int(end_nodes[r.name]) for r in self._regions}
        out = np.array(frames, dtype=np.float32)
        draws = rng.random(len(self._regions)).tolist()
        if k == LABELS.index(NEUTRAL) or out.shape[0] < 2 or self._overlap:
            return out, ends
        shift = np.zeros(out.shape[1:], np.float32)  # (L, 2): each region's peak change
        alts = {}
        for i, r in enumerate(self._regions):
            cand = r.nbrs.peak_alternative_list(ends[r.name], k)
            if cand:
                alt = cand[min(int(draws[i] * len(cand)), len(cand) - 1)]
                shift[r.lm] = r.disp[alt] - r.disp[ends[r.name]]
                alts[i] = alt
        if not alts:
            return out, ends
        # each region's progress, 0 at the first frame .. 1 at the last (as _build's)
        prog = region_progress(out, self._region_mask)
        # both coordinates spelled out (see _moved_at_n), by one take
        moved = out + prog.take(self._region_of2, axis=1).reshape(out.shape) * shift
        # a swap that would make its region peak early (and come back), or move faster
        # than the speed cap (see _cap_speed), is not made
        bad = self._peaks_early(moved, out.shape[0]) & ~self._peaks_early(out, out.shape[0])
        cap = self.max_speed * self.db_fps / self.fps
        fast_new, fast_old = self._region_speeds(np.stack([moved, out]))  # one pass, both
        bad |= (fast_new > cap) & (fast_new > fast_old)
        for i, alt in alts.items():
            r = self._regions[i]
            if bad[i]:
                moved[:, r.lm] = out[:, r.lm]
            else:
                ends[r.name] = alt
        return moved, ends

    def _region_speeds(self, frames: np.ndarray) -> np.ndarray:
        """(..., R) the fastest landmark speed of each region in (..., T, L, 2) frames
        (clips of one length stacked: ``repeak`` reads two), px/frame (regions that
        share no landmark: ``repeak``'s case).

        Each landmark's fastest frame first, then each region's fastest landmark in
        one ``maximum.reduceat`` over the landmarks in region order: maxima, so the
        same numbers as a max per region, and the square root after (monotone). The
        squares are taken on the contiguous differences, then x and y summed: the
        bits of ``d_x * d_x + d_y * d_y``."""
        d = frames[..., 1:, :, :] - frames[..., :-1, :, :]
        np.square(d, out=d)
        sq = np.add(d[..., 0], d[..., 1])  # (..., T - 1, L)
        lm, _ = self._columns(self._all_regions)
        top = np.maximum.reduceat(sq.max(axis=-2).take(lm, axis=-1), self._region_starts, axis=-1)
        return np.sqrt(top.astype(np.float64))

    def cache_clear(self) -> None:
        """Forget the cached base clips, region walks and smoothed regions (shortest-path
        trees stay)."""
        self._cache.clear()
        self._smoothed.clear()
        self._walks.clear()

    # -- internals -------------------------------------------------------------------

    def _label(self, name: str) -> int:
        canon = normalise_label(name) if isinstance(name, str) else None
        if canon is None:
            raise SynthesisError(
                f"unknown label {name!r} (expected one of {', '.join(LABELS)})", param="label"
            )
        return LABELS.index(canon)

    def _starts(self, start: Mapping[str, int] | None) -> tuple[int, ...]:
        if start is None:
            return self._sources
        unknown = sorted(set(start) - set(self._index))
        if unknown:
            raise SynthesisError(
                f"unknown region(s) {', '.join(map(repr, unknown))} "
                f"(known: {', '.join(self.regions)})",
                param="start",
            )
        return tuple(
            r.paths.check_node(start[r.name]) if r.name in start else 0 for r in self._regions
        )

    def _kind(self, starts: tuple[int, ...]) -> str:
        """Neutral-to-peak from (near) the source in every region, else peak-to-peak."""
        near = all(
            r.timing.mean_disp[s] <= NEAR_NEUTRAL_PX
            for r, s in zip(self._regions, starts, strict=True)
        )
        return NEUTRAL_TO_PEAK if near else PEAK_TO_PEAK

    def _n_out(self, length: float) -> int:
        """Frames at ``fps`` for a motion of ``length`` frames at ``db_fps``."""
        return max(2, int(round((max(length, 1.0) - 1.0) * self.fps / self.db_fps)) + 1)

    def _common_length(self, lengths: list[float], stds: list[float]) -> float:
        """Step 3: the one length (db frames) every region is resampled to.

        On Python floats (a few regions): the array form's squares, quotients and
        in-order sums (``_sum``), bit for bit, at a fraction of its numpy calls."""
        if self.length_rule == "longest":
            return max(lengths)
        # the spreads are finite (RegionTiming keeps its own spreads nan_to_num'd and
        # _plan gives 0 where there is none), so no nan_to_num: the same numbers
        w = [1.0 / ((s + LENGTH_STD_FLOOR) * (s + LENGTH_STD_FLOOR)) for s in stds]
        return _sum([a * b for a, b in zip(w, lengths, strict=True)]) / _sum(w)

    def _make(self, kind, k, starts, targets, rng, variation, fraction=1.0) -> Clip:
        key = (kind, k, starts, targets, fraction)
        base = self._cache.get(key)
        if base is None:
            base = self._build(kind, k, starts, targets, fraction)
            if len(self._cache) >= CACHE_SIZE:
                self._cache.popitem(last=False)
            self._cache[key] = base
        else:
            self._cache.move_to_end(key)
        if not variation:
            return Clip(
                frames=base.frames.copy(),
                paths={r.name: p for r, p in zip(self._regions, base.paths, strict=True)},
                end_nodes={
                    r.name: int(p[-1]) for r, p in zip(self._regions, base.paths, strict=True)
                },
                label=base.out_label,
                fps=self.fps,
                kind=kind,
            )
        if rng is None:
            raise SynthesisError("variation needs a random generator (rng)", param="rng")
        return self._vary(base, rng)

    def _plan(self, r: _Region, kind: str, k: int, s: int, t: int, fraction: float):
        """Walk, length, its spread for variation and the peak's own spread (steps 1-2).

        The own spread (0 for a peak one sample ended in) weighs the region in the
        common length; the variation spread borrows the label's spread for such peaks.
        """
        tm = r.timing
        path = r.paths.path(s, t)
        if kind == TO_NEUTRAL:
            length = tm.transition_length(path, self._neutral_to(r, s), 0.0)
            std, own = (
                (
                    float(tm.len_std[s][tm.peak[s]].mean()),
                    float(tm.len_std_own[s][tm.peak[s]].mean()),
                )
                if tm.peak[s].any()
                else (0.0, 0.0)
            )
        else:
            length = float(tm.len_mean[t, k])
            std, own = float(tm.len_std[t, k]), float(tm.len_std_own[t, k])
            if not math.isfinite(length):  # target is not a peak of k (clip_to misuse)
                length, std, own = float(tm.n_poses(path)), 0.0, 0.0
            if s != 0:
                length = tm.transition_length(path, self._neutral_to(r, s), length)
        return path, length, std, own

    def _neutral_to(self, r: _Region, node: int) -> float:
        """Neutral-to-``node`` frames: the peak's mean length, else the walk's pose count."""
        if node == 0:
            return 0.0
        fallback = None
        if not np.isfinite(r.timing.node_len[node]):
            try:
                fallback = r.timing.n_poses(r.paths.path(0, node))
            except SynthesisError:
                fallback = 1.0
        return r.timing.neutral_to(node, fallback if fallback is not None else 1.0)

    def _walk(self, i: int, kind: str, k: int, s: int, t: int) -> tuple:
        """Region i's plan (``_plan``), timed poses (``RegionTiming.sequence``) and node
        centres (``_centres``) from node s to t, kept: the crowd's bases (every start
        an idle hop or a varied end leaves) share most of their regions' walks."""
        key = (i, kind, k, s, t)
        hit = self._walks.get(key)
        if hit is None:
            r = self._regions[i]
            path, length, std, own = self._plan(r, kind, k, s, t, 1.0)
            seq = r.timing.sequence(path)
            seq.setflags(write=False)
            counts = r.timing.counts_list
            centres = _centres([counts[v] for v in path.tolist()], seq.shape[0])
            centres.setflags(write=False)
            if len(self._walks) >= WALKS_SIZE:  # oldest first (dicts keep their order)
                del self._walks[next(iter(self._walks))]
            hit = self._walks[key] = (path, length, std, own, seq, centres)
        return hit

    def _build(self, kind, k, starts, targets, fraction) -> _Base:
        plans = [
            self._walk(i, kind, k, s, t)
            for i, (s, t) in enumerate(zip(starts, targets, strict=True))
        ]
        lengths = np.array([p[1] for p in plans])
        stds = np.array([p[2] for p in plans])
        own = np.array([p[3] for p in plans])
        n = self._n_out(self._common_length([p[1] for p in plans], [p[3] for p in plans]))
        centres = [p[5] for p in plans]
        paths = [p[0] for p in plans]
        # out along the first m frames of the walk, then back (see hint)
        turn = max(2, math.ceil(fraction * (n - 1)) + 1) if kind == HINT else 0
        sigmoid = kind in SIGMOID_KINDS
        if self.smoothing and not self._overlap:
            # what a region's smoothed frames depend on: its walk, the common length
            # and the hint's turn (smoothing works on each coordinate alone)
            keys = [
                (i, p.tobytes(), n, fraction if kind == HINT else 0.0, sigmoid)
                for i, p in enumerate(paths)
            ]
            frames, moves = self._smoothed_regions(plans, n, turn, keys, sigmoid)
        else:
            frames = self._raw_frames(plans, n, turn)
            if self.smoothing:
                frames = smooth(frames, sigmoid=sigmoid)
                frames[:, self._outside] = self.neutral[self._outside]  # exactly, not ~1e-6 off
            moved = frames - frames[0]
            moves = [_progress_of(moved[:, r.lm]) for r in self._regions]
        if kind == HINT:
            share = frames.shape[0] / n
            lengths, stds, own = lengths * share, stds * share, own * share
            for i, c in enumerate(centres):
                out = paths[i][: max(1, int(np.searchsorted(c, fraction, side="right")))]
                paths[i] = np.concatenate([out, out[-2::-1]])
        n = frames.shape[0]
        progress = np.empty((n, len(self._regions)), dtype=np.float32)
        moving = np.zeros(len(self._regions), dtype=bool)
        for i, p in enumerate(moves):
            if p is not None:
                progress[:, i] = p
                moving[i] = True
        # A region that stays put (its nearest peak is where it starts, e.g. the source
        # for a label some samples leave still) follows the moving regions' mean
        # progress, so a swap to another peak of the label peaks with the rest.
        still = ~moving
        if still.any():
            if moving.any():  # np.mean(axis=1) without its wrapper: sum, then / count
                shared = np.add.reduce(progress[:, moving], axis=1)
                np.true_divide(shared, np.intp(moving.sum()), out=shared, casting="unsafe")
            else:
                shared = np.linspace(0.0, 1.0, n)
            progress[:, still] = shared[:, None]
        swap_label = -1 if kind == HINT else k
        if kind == TO_NEUTRAL:  # swaps keep to the expression being undone
            votes = sum(
                r.timing.peak[s].astype(int) for r, s in zip(self._regions, starts, strict=True)
            )
            swap_label = int(np.argmax(votes)) if np.any(votes) else -1
        frames.setflags(write=False)
        return _Base(
            frames=frames,
            paths=paths,
            lengths=lengths,
            stds=stds,
            own_stds=own,
            centres=centres,
            progress=progress,
            label=swap_label,
            kind=kind,
            out_label=LABELS[k],
        )

    def _raw_frames(self, plans: list[tuple], n: int, turn: int) -> np.ndarray:
        """(T, L, 2) float32: the neutral plus each region's timed walk resampled to n
        frames, turned back after ``turn`` frames for a hint (0: no turn)."""
        frames = np.empty((n, self.n_landmarks, 2), dtype=np.float32)
        frames[:] = self.neutral
        for r, p in zip(self._regions, plans, strict=True):
            frames[:, r.lm] += resample(p[4], n)
        if turn:
            frames = np.concatenate([frames[:turn], frames[turn - 2 :: -1]])
        return frames

    def _smoothed_regions(
        self, plans: list[tuple], n: int, turn: int, keys: list[tuple], sigmoid: bool
    ) -> tuple[np.ndarray, list]:
        """``smooth`` of ``_raw_frames`` region by region, reusing regions smoothed
        before, and each region's progress (``_progress_of``).

        Savitzky-Golay, the sigmoid fit and the pinned ends treat every coordinate on
        its own, so a region's smoothed frames (and its progress) depend on its walk
        and the clip length only: a base whose start differs in one region (the varied
        end of the last clip, an idle hop) times, resamples and smooths that region
        alone. The regions not seen before are smoothed in one call, as one base's
        regions were. Landmarks outside every region stay exactly at the neutral.
        """
        cache = self._smoothed
        parts = [cache.get(key) for key in keys]
        missing = [i for i, part in enumerate(parts) if part is None]
        if missing:
            lm, neutral = self._columns(tuple(missing))
            # the raw frames' region columns side by side: neutral + walk (the same
            # one sum per number as the whole face's), turned back for a hint
            raw = np.concatenate([resample(plans[i][4], n) for i in missing], axis=1)
            raw += neutral
            if turn:
                raw = np.concatenate([raw[:turn], raw[turn - 2 :: -1]])
            done = smooth(raw, sigmoid=sigmoid)
            moved = done - done[0]  # every region's way from its first pose
            at = 0
            for i in missing:  # np.split's views, by hand
                width = self._widths[i]
                part = done[:, at : at + width]
                part.setflags(write=False)
                parts[i] = (part, _progress_of(moved[:, at : at + width]))
                at += width
        frames = np.empty((parts[0][0].shape[0], self.n_landmarks, 2), dtype=np.float32)
        frames[:, self._outside] = self.neutral[self._outside]
        if len(missing) == len(parts):  # every region at once, in the same order
            frames[:, lm] = done
        else:
            for i, part in enumerate(parts):
                frames[:, self._regions[i].lm] = part[0]
        for key, part in zip(keys, parts, strict=True):
            cache[key] = part
            cache.move_to_end(key)
        while len(cache) > SMOOTHED_SIZE:
            cache.popitem(last=False)
        return frames, [part[1] for part in parts]

    def _columns(self, regions: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """The landmarks (M,) of ``regions`` side by side and their neutral (M, 2), kept
        per set of regions (a base smooths the regions it has not seen together)."""
        hit = self._column_sets.get(regions)
        if hit is None:
            lm = np.concatenate([self._landmarks[i] for i in regions])
            hit = self._column_sets[regions] = (lm, self.neutral[lm])
        return hit

    def _peaks_early(self, frames: np.ndarray, n: int) -> np.ndarray:
        """(R,) bool: regions of a neutral-to-peak clip that peak before the end's slack."""
        d = frames - self.neutral
        sq = d[..., 0] * d[..., 0]  # (d * d).sum(-1), bit for bit (see versions._dot2)
        sq += d[..., 1] * d[..., 1]
        mag = np.sqrt(sq, out=sq) @ self._region_mean  # (n, R)
        # ``peak_frames(mag)`` is in [0, n - 1 - PEAK_SLACK) exactly where the region
        # moves (top >= STILL_PX) and none of its last frames is within the peak's
        # tolerance of its top: the same test without locating the peak
        cut = n - 1 - PEAK_SLACK
        if cut <= 0:
            return np.zeros(mag.shape[1], dtype=bool)
        top = mag.max(axis=0)
        late = (mag[cut:] >= top - np.maximum(top * PEAK_TOL, PEAK_TOL_PX)).any(axis=0)
        return (top >= STILL_PX) & ~late

    def _warp(self, frames: np.ndarray, x: np.ndarray, a: np.ndarray) -> np.ndarray:
        """``frames`` (n, L, 2) with region i replayed at times ``x + a[i] x (1 - x)``.

        ``x`` (n,) runs 0..1. Monotone for ``|a| < 1`` with both ends fixed: ``a > 0``
        moves a region's onset earlier, ``a < 0`` later, by at most ``|a| / 4`` of the
        clip at its middle. Landmarks outside every region are left as they are.
        Each region's linear interpolation is one (n, n) matrix product.
        """
        n, r = frames.shape[0], a.size
        xa, xx, rows = _warp_grid(x, r)
        pos = (xa + xx * a[:, None]) * (n - 1)  # (R, n)
        i0 = np.minimum(pos.astype(np.int64), n - 2)
        w = (pos - i0).astype(np.float32)
        m = np.zeros((r, n, n), dtype=np.float32)
        at = rows + i0  # flat slots of m[i, t, i0[i, t]]
        flat = m.reshape(-1)
        flat[at] = 1.0 - w
        flat[at + 1] = w  # i0 + 1 != i0: the slot holds 0, and 0 + w is w
        # every landmark is rewritten below unless some lie outside all regions
        out = frames.copy() if self._outside.size else np.empty_like(frames)
        for i, reg in enumerate(self._regions):
            out[:, reg.lm] = (m[i] @ frames[:, reg.lm].reshape(n, -1)).reshape(n, -1, 2)
        return out

    def _vary(self, base: _Base, rng: np.random.Generator) -> Clip:
        """A fresh version of ``base``: choose (every draw), time, swap, undo, cap speed."""
        choice = self._choose(base, rng)
        n = self._n_out(self._varied_length(choice))
        plain = base.at_n.get((n, "plain")) if base.at_n is not None else None
        if plain is None:
            plain = resample(base.frames, n)  # read-only: every stage copies it first
            plain.setflags(write=False)
            if base.at_n is not None:
                base.at_n[(n, "plain")] = plain
        frames, paths = self._apply_swaps(base, choice, plain)
        if choice.warps is not None and n > 2:
            warped = self._warp(frames, unit_ramp(n), choice.warps)
        else:
            warped = frames
        if base.kind == NEUTRAL_TO_PEAK:
            warped = self._undo_early_peaks(base, warped, frames, plain, paths, n)
        return Clip(
            frames=self._cap_speed(base, warped),
            paths=paths,
            end_nodes={name: int(p[-1]) for name, p in paths.items()},
            label=base.out_label,
            fps=self.fps,
            kind=base.kind,
        )

    def _choose(self, base: _Base, rng: np.random.Generator) -> _Choice:
        """Stage 1: every random choice of a variation, in a fixed order.

        The duration draw, then per region its interior swaps and its peak swap, then
        the onset warps. A swapped peak of a neutral-to-peak clip brings its own onset
        length (another sample's version of the expression comes with its duration).
        """
        z = draw_z(rng)
        peak_kind = base.kind in (NEUTRAL_TO_PEAK, PEAK_TO_PEAK)
        if base.alts is None:
            self._prepare_choices(base, peak_kind)
        # lists (base.lists): a swapped peak's lengths replace its region's
        lengths, stds, own = (list(v) for v in base.lists)
        # one call for what used to be one draw per region and one for the warps: a
        # Generator's doubles come one after the other, so the numbers are the same
        draws = rng.random(base.n_draws)
        # Region i's draws are two rows of its walk's length: u0 (swap or not) and u1
        # (which neighbour). Walks are a few nodes long, so the choices are made on
        # Python floats: the same comparisons and products as the array form
        # (``Neighbours.pick``), without a numpy call per node.
        u = draws.tolist()
        regions = []
        at = 0
        swap_prob, peak_prob = self.swap_prob, self.peak_swap_prob
        for i, r in enumerate(self._regions):
            path = base.paths[i]
            p = path.size
            new, swaps, alt = None, None, -1
            nbrs = base.swap_tables[i]  # per interior node, its labelled neighbours
            if nbrs is not None:
                moved_at, moved_to = [], []
                nodes = base.path_lists[i]
                for pos in range(1, p - 1):
                    if u[at + pos] < swap_prob and nbrs[pos - 1]:
                        deg = len(nbrs[pos - 1])
                        cand = nbrs[pos - 1][min(int(u[at + p + pos] * deg), deg - 1)]
                        if cand != nodes[pos]:
                            moved_at.append(pos)
                            moved_to.append(cand)
                if moved_at:
                    walk = nodes.copy()
                    for pos, v in zip(moved_at, moved_to, strict=True):
                        walk[pos] = v
                    new = np.array(walk, np.int64)
                    swaps = (np.array(moved_at, np.int64), np.array(moved_to, np.int64))
            if peak_kind and u[at + p - 1] < peak_prob:
                alts = base.alts[i]
                if alts:
                    alt = alts[min(int(u[at + 2 * p - 1] * len(alts)), len(alts) - 1)]
                    if p == 1:  # already on a peak of the label: go to another
                        new = np.array([path[0], alt], dtype=np.int64)
                    else:
                        if new is None:
                            new = path.copy()
                        new[-1] = alt
                    if base.kind == NEUTRAL_TO_PEAK:
                        tm = r.timing
                        lengths[i] = float(tm.len_mean[alt, base.label])
                        stds[i] = float(tm.len_std[alt, base.label])
                        own[i] = float(tm.len_std_own[alt, base.label])
            # an unchanged walk is the base's own (read-only) array, as a clip without
            # variation (or a region whose swaps are undone) hands out
            regions.append(_RegionChoice(path if new is None else new, swaps, alt))
            at += 2 * p
        # Onsets are warped in time (ends fixed), the whole face by one draw and each
        # region by a smaller one of its own: real samples differ in when their onset
        # happens and their regions do not move in lockstep. Hints only vary in
        # duration (see hint).
        warps = None
        if base.kind != HINT:
            # on Python floats: the array form's products, sums and bounds, bit for bit
            g = GLOBAL_WARP * (2.0 * u[at] - 1.0)
            warps = np.array(
                [
                    min(MAX_WARP, max(-MAX_WARP, g + REGION_WARP * (2.0 * v - 1.0)))
                    for v in u[at + 1 :]
                ]
            )
        return _Choice(z, lengths, stds, own, regions, warps)

    def _prepare_choices(self, base: _Base, peak_kind: bool) -> None:
        """Fill ``base``'s draw count, swap tables and peak alternatives (once per base)."""
        base.n_draws = sum(2 * p.size for p in base.paths)
        if base.kind != HINT:
            base.n_draws += len(self._regions) + 1
        base.path_lists = [p.tolist() for p in base.paths]
        base.at_n = {"size": max(p.size for p in base.paths)}
        base.lists = (base.lengths.tolist(), base.stds.tolist(), base.own_stds.tolist())
        base.swap_tables = []
        for r, p in zip(self._regions, base.paths, strict=True):
            if p.size > 2 and base.label >= 0:
                table = r.nbrs.label_lists(base.label)
                base.swap_tables.append([table[v] for v in p[1:-1].tolist()])
            else:
                base.swap_tables.append(None)
        base.alts = [
            r.nbrs.peak_alternative_list(p[-1], base.label) if peak_kind else []
            for r, p in zip(self._regions, base.paths, strict=True)
        ]

    def _at_n(self, base: _Base, n: int) -> tuple:
        """``base``'s progress resampled to n frames, 1 - that, each region's node
        interpolation at n frames (``_interp_nodes``' indices and weights) and the
        progress per landmark (n, L), cached (regions that share landmarks)."""
        hit = base.at_n.get(n)
        if hit is None:
            progress = resample(base.progress, n)
            i0, w = _interp_weights_all(base.centres, unit_ramp(n))
            w1 = w.reshape(w.shape + (1, 1))
            interp = [(i0[i], (1.0 - w1)[i], w1[i]) for i in range(len(base.centres))]
            per_landmark = progress[:, self._region_of]
            hit = base.at_n[n] = (progress, 1.0 - progress, interp, per_landmark)
        return hit

    def _moved_at_n(self, base: _Base, n: int) -> np.ndarray:
        """(n, L, 2) float32: each landmark's region progress at n frames, cached.

        Both coordinates are spelled out so that products with (n, L, 2) arrays run
        over whole rows (an axis of 2 broadcast from 1 makes numpy loop two numbers at
        a time: several times slower at clip sizes)."""
        key = (n, "moved")
        hit = base.at_n.get(key)
        if hit is None:
            moved = resample(base.progress, n).take(self._region_of2, axis=1)
            hit = base.at_n[key] = moved.reshape(n, self.n_landmarks, 2)
        return hit

    def _swaps_at_n(self, base: _Base, n: int) -> tuple[np.ndarray, ...]:
        """What swaps of disjoint regions read at n frames, cached: each landmark's
        lower and upper node as flat rows (n L,) of a (P L,) node table, and its
        region's weights and taper (``1 - progress``), (n, L, 2) float32."""
        key = (n, "swaps")
        hit = base.at_n.get(key)
        if hit is None:
            table = base.at_n.get("table")
            if table is None:  # the centres' table does not depend on n
                table = base.at_n["table"] = _interp_table(base.centres)
            i0, w = _interp_at(table, unit_ramp(n))
            size = self.n_landmarks
            rows = (i0.T.take(self._region_of, axis=1) * size + np.arange(size)).ravel()
            w1 = np.take(w.T, self._region_of2, axis=1).reshape(n, size, 2)
            taper = 1.0 - self._moved_at_n(base, n)
            hit = base.at_n[key] = (rows, rows + self.n_landmarks, 1.0 - w1, w1, taper)
        return hit

    def _varied_length(self, c: _Choice) -> float:
        """Stage 2: the varied clip's length (db frames) from the chosen peaks' lengths
        (on Python floats, as ``_common_length``)."""
        lengths, stds, own = (_floats(v) for v in (c.lengths, c.stds, c.own))
        if self.length_rule == "longest":
            return max(
                max(a + c.z * s, 0.5 * a) for a, s in zip(lengths, stds, strict=True)
            )  # np.maximum(...).max(): the lengths are finite
        # The mean is precision-weighted, but a peak met by two samples of equal length
        # says little about how much the expression's duration varies: draw from the
        # regions' typical spread instead (the speed cap still holds).
        mean = self._common_length(lengths, own)
        return max(mean + c.z * (_sum(stds) / len(stds)), 0.5 * mean)  # np.mean

    def _apply_swaps(
        self, base: _Base, c: _Choice, plain: np.ndarray
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Stage 3: the chosen swaps as pose changes on the base resampled to n frames.

        Returns the frames (T, L, 2) and the walked paths by region.
        """
        if not self._overlap:
            return self._apply_swaps_disjoint(base, c, plain)
        n = plain.shape[0]
        frames = plain.copy()
        if any(rc.swaps is not None or rc.alt >= 0 for rc in c.regions):
            progress, remaining, interp, per_landmark = self._at_n(base, n)
        delta = shifts = None
        swapped: list[tuple[_Region, np.ndarray]] = []  # disjoint regions: their deltas
        paths: dict[str, np.ndarray] = {}
        for i, (r, rc) in enumerate(zip(self._regions, c.regions, strict=True)):
            path = base.paths[i]
            if rc.swaps is not None:
                at, cand = rc.swaps
                d = np.zeros((path.size,) + r.disp.shape[1:], dtype=np.float32)
                d[at] = r.disp[cand] - r.disp[path[at]]
                # Tapered by the clip's remaining progress: a swap near the peak must
                # not carry the region past its peak pose (it would peak early and come
                # back: the "distinguishable region timings").
                taper = remaining[:, i, None, None]
                i0, w0, w1 = interp[i]
                part = (d[i0] * w0 + d[i0 + 1] * w1) * taper
                if self._overlap:
                    if delta is None:
                        delta = np.zeros_like(frames)
                    delta[:, r.lm] += part
                else:
                    swapped.append((r, part))
            if rc.alt >= 0 and self._overlap:  # regions that share landmarks add up
                shift = r.disp[rc.alt] - r.disp[path[-1]]
                frames[:, r.lm] += progress[:, i, None, None] * shift
            elif rc.alt >= 0:
                if shifts is None:
                    shifts = np.zeros(frames.shape[1:], np.float32)
                shifts[r.lm] = r.disp[rc.alt] - r.disp[path[-1]]
            paths[r.name] = rc.path
        if shifts is not None:  # each landmark moves with its own region's progress
            frames += per_landmark[:, :, None] * shifts
        if delta is not None:
            frames += self._smooth_delta(delta.reshape(n, -1)).reshape(frames.shape)
        elif swapped:
            # only the swapped regions' columns: Savitzky-Golay and the pinned ends treat
            # every column on its own, and the other columns' delta is 0
            flat = self._smooth_delta(
                np.concatenate([part.reshape(n, -1) for _, part in swapped], axis=1)
            )
            at = 0
            for r, part in swapped:
                width = part.shape[1] * 2
                frames[:, r.lm] += flat[:, at : at + width].reshape(part.shape)
                at += width
        return frames, paths

    def _apply_swaps_disjoint(
        self, base: _Base, c: _Choice, plain: np.ndarray
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """``_apply_swaps`` for regions that share no landmark, all regions at once.

        Every region's node deltas go into one (P, L, 2) table (zero where a region has
        no swap) read through per-landmark interpolation, and the whole face's delta
        is smoothed in one call: Savitzky-Golay and the pinned ends treat each column
        on its own and leave a zero column zero, so these are the bytes of the region
        by region form.
        """
        n = plain.shape[0]
        paths = {r.name: rc.path for r, rc in zip(self._regions, c.regions, strict=True)}
        nodes = shifts = None
        for i, (r, rc) in enumerate(zip(self._regions, c.regions, strict=True)):
            if rc.swaps is not None:
                if nodes is None:
                    nodes = np.zeros((base.at_n["size"], self.n_landmarks, 2), np.float32)
                at, cand = rc.swaps
                path = base.paths[i]
                rows = (at, r.lm) if isinstance(r.lm, slice) else (at[:, None], r.lm)
                # take(axis=0): the rows [] gives, with less indexing overhead
                nodes[rows] = r.disp.take(cand, axis=0) - r.disp.take(path.take(at), axis=0)
            if rc.alt >= 0:
                if shifts is None:
                    shifts = np.zeros(plain.shape[1:], np.float32)
                shifts[r.lm] = r.disp[rc.alt] - r.disp[base.paths[i][-1]]
        if nodes is None and shifts is None:
            return plain.copy(), paths
        # each landmark moves with its own region's progress
        moved = None if shifts is None else self._moved_at_n(base, n)
        frames = plain.copy() if moved is None else plain + moved * shifts
        if nodes is not None:
            i0, i1, w0, w1, taper = self._swaps_at_n(base, n)
            # a landmark's (x, y) as one 8-byte item: one flat take per node row
            flat = nodes.view(np.complex64).ravel()
            lo = flat.take(i0).view(np.float32).reshape(frames.shape)
            hi = flat.take(i1).view(np.float32).reshape(frames.shape)
            part = (lo * w0 + hi * w1) * taper
            frames += self._smooth_delta(part.reshape(n, -1)).reshape(frames.shape)
        return frames, paths

    def _smooth_delta(self, flat: np.ndarray) -> np.ndarray:
        """Swap deltas (n, D): Savitzky-Golay (if smoothing), both ends pinned to 0."""
        if self.smoothing:  # the ends are pinned to 0 below, so "nearest" edges do
            flat = savgol(flat, mode="nearest")
        zero = np.zeros(flat.shape[1], dtype=np.float32)
        return pin_ends(flat, zero, zero)

    def _undo_early_peaks(
        self,
        base: _Base,
        frames: np.ndarray,
        unwarped: np.ndarray,
        plain: np.ndarray,
        paths: dict[str, np.ndarray],
        n: int,
    ) -> np.ndarray:
        """Stage 4: a warp or swap that makes a region peak before the end (and come
        back) is undone, the warp first, then the swaps: region peaks must stay
        together (sec. 5 step 3). Writes ``frames`` and ``paths`` in place."""
        early = self._peaks_early(frames, n)
        if early.any() and frames is not unwarped:
            for i in np.flatnonzero(early):
                frames[:, self._regions[i].lm] = unwarped[:, self._regions[i].lm]
            early = self._peaks_early(frames, n)
        for i in np.flatnonzero(early):
            r = self._regions[i]
            frames[:, r.lm] = plain[:, r.lm]
            paths[r.name] = base.paths[i]
        return frames

    def _cap_speed(self, base: _Base, frames: np.ndarray) -> np.ndarray:
        """Stage 5: a short draw (or a swap) must not move a landmark faster than
        ``max_speed``: stretch the clip in time if so (a base path faster than that,
        e.g. a jump between two peaks, is slowed too: no clip the crowd plays outruns
        the data). Linear resampling cannot raise the top speed above
        v * (n - 1) / (m - 1)."""
        cap = self.max_speed * self.db_fps / self.fps
        fastest = fastest_speed(frames)
        if fastest > cap:
            frames = resample(frames, 1 + math.ceil((len(frames) - 1) * fastest / cap))
        return frames


def _clip(a: np.ndarray, lo, hi) -> np.ndarray:
    """``np.clip(a, lo, hi)`` without its Python wrapper (~5 us a call at clip sizes).
    The bound comes first: where a equals it, maximum/minimum return the bound, as
    clip does (so a -0.0 clipped at 0.0 is 0.0, bit for bit)."""
    return np.minimum(hi, np.maximum(lo, a))


def _sum(xs: list[float]) -> float:
    """``np.add.reduce`` of a short float64 list: numpy adds fewer than 8 numbers in
    order from the first (more, pairwise: left to numpy)."""
    if len(xs) >= 8:
        return float(np.add.reduce(np.array(xs, dtype=np.float64)))
    out = xs[0]
    for v in xs[1:]:
        out += v
    return out


def _floats(v) -> list[float]:
    return v.tolist() if isinstance(v, np.ndarray) else v


def _progress_of(d: np.ndarray) -> np.ndarray | None:
    """(T,) float32 share of the way from the first to the last pose of one region
    done so far, made monotone, from its frames less the first ``d`` (T, Lr, 2); None
    for a region that stays put. Products and sums run on fresh contiguous arrays, as
    they always did."""
    e = d[-1]
    ee = float((e * e).sum())
    if ee > 1e-9:
        return np.maximum.accumulate(_clip((d * e).sum(axis=(1, 2)) / ee, 0.0, 1.0))
    return None


def _centres(counts: np.ndarray | list[int], n: int) -> np.ndarray:
    """Normalised time (0..1) of each walk node's centre in a sequence of ``n`` poses
    (``counts``: the nodes' merge counts, an array or a list of ints)."""
    cl = counts.tolist() if isinstance(counts, np.ndarray) else counts
    if n <= 1 or len(cl) < 2:
        return np.linspace(0.0, 1.0, max(len(cl), 1))
    # A walk is a few nodes: Python ints and floats make the same IEEE doubles as the
    # array form ((first + (counts - 1) / 2 - head) / (n - 1), clipped to [0, 1], then
    # a running maximum) at a fraction of its numpy calls.
    head = (cl[0] - 1) // 2
    span = n - 1
    out = [0.0]
    first = cl[0]
    top = 0.0
    for c in cl[1:-1]:
        v = min(1.0, max(0.0, (first + (c - 1) / 2.0 - head) / span))
        top = v if v > top else top
        out.append(top)
        first += c
    out.append(1.0)
    return np.array(out)


def _interp_nodes(centres: np.ndarray, values: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation of per-node ``values`` (P, L, 2) at times ``x`` (n,)."""
    i0, w0, w1 = _interp_weights(centres, x)
    return values[i0] * w0 + values[i0 + 1] * w1


def _interp_weights(centres: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, ...]:
    """``_interp_nodes``' lower node (n,) and its weights 1 - w and w, float32 (n, 1, 1)."""
    p = centres.size
    i0 = np.clip(np.searchsorted(centres, x, side="right") - 1, 0, p - 2)
    span = centres[i0 + 1] - centres[i0]
    w = np.where(span > 0, (x - centres[i0]) / np.where(span > 0, span, 1.0), 0.0)
    w = np.clip(w, 0.0, 1.0).astype(np.float32).reshape(-1, 1, 1)
    return i0, 1.0 - w, w


def _interp_weights_all(centres: list[np.ndarray], x: np.ndarray) -> tuple[np.ndarray, ...]:
    """``_interp_weights`` of every region's centres at times ``x`` (n,), in one pass:
    the lower nodes (R, n) and the weights w (R, n) float32 of the upper ones.

    The centres are padded with inf to one (R, P + 1) table; a lower node is the count
    of centres at or before x, less one (``searchsorted(side="right")`` on sorted
    centres), and the weights come from the same float64 differences, bit for bit.
    """
    return _interp_at(_interp_table(centres), x)


def _interp_table(centres: list[np.ndarray]) -> tuple[np.ndarray, ...]:
    """``_interp_weights_all``'s parts that do not depend on the times: the padded
    table (R, P + 1), each row's last lower node (R, 1) and its first flat slot (R, 1)."""
    r = len(centres)
    sizes = np.array([c.size for c in centres])
    width = int(sizes.max()) + 1
    table = np.full((r, width), np.inf)
    for i, c in enumerate(centres):
        table[i, : c.size] = c
    return table, (sizes - 2)[:, None], (np.arange(r) * width)[:, None]


def _interp_at(parts: tuple[np.ndarray, ...], x: np.ndarray) -> tuple[np.ndarray, ...]:
    """``_interp_weights_all`` at times ``x`` (n,) from ``_interp_table``'s parts."""
    table, last, offsets = parts
    count = (table[:, None, :] <= x[None, :, None]).sum(axis=2)  # (R, n)
    i0 = _clip(count - 1, 0, last)
    # rows of the flat table; a one-node walk's -1 reads the padding before its row
    # (inf), as the table's own -1 would: its weight is 0 either way
    at = i0 + offsets
    flat = table.ravel()
    lo = flat.take(at)
    span = flat.take(at + 1) - lo
    # (a one-node walk reads inf below a finite centre: span -inf, weight 0, no NaN)
    w = np.where(span > 0, (x - lo) / np.where(span > 0, span, 1.0), 0.0)
    return i0, _clip(w, 0.0, 1.0).astype(np.float32)


def _warp_grid(x: np.ndarray, r: int) -> tuple[np.ndarray, ...]:
    """``_warp``'s fixed parts for times ``x`` (n,) and r regions, cached by (n, r)."""
    return _warp_grid_n(x.size, r) if x is unit_ramp(x.size) else _warp_parts(x, r)


@lru_cache(maxsize=256)
def _warp_grid_n(n: int, r: int) -> tuple[np.ndarray, ...]:
    return _warp_parts(unit_ramp(n), r)


def _warp_parts(x: np.ndarray, r: int) -> tuple[np.ndarray, ...]:
    """x (1, n), x (1 - x) (1, n) and the flat first slot (R, n) of each matrix row."""
    n = x.size
    rows = (np.arange(r)[:, None] * n + np.arange(n)[None]) * n
    out = (x[None], (x * (1.0 - x))[None], rows)
    for a in out:
        a.setflags(write=False)
    return out
