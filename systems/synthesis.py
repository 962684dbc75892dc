"""SynthesisSystem: requested expressions -> clips in the shared frame store."""

from __future__ import annotations

from typing import TYPE_CHECKING

import esper
import numpy as np

from sim.data.labels import LABELS, NEUTRAL
from sim.frames import FrameStore
from sim.motion.lags import RegionLags, lag_patterns
from sim.motion.versions import (
    region_progress,
    restart,
    restart_fade,
    restart_many,
    top_speed,
)
from sim.scene.schema import FaceSettings
from sim.tables import NO_ACTION, ClipKind, FaceState, FaceTable, RequestTable, anchors_of
from sim.tick import TickQueues
from sim.unique import distinct

if TYPE_CHECKING:
    from sim.face.life import LifeTable
    from sim.face.play import PlayingPoses
    from sim.face.table import AppearanceTable
    from sim.motion.clip import Clip
    from sim.motion.source import ClipSource

#: Share of the store's ``max_frames`` that compaction keeps for recently served clips
#: nobody plays at that moment (the cache's bank).
KEEP_SHARE = 0.5

#: Seconds before its start that an action's clip is made (``SynthesisSystem.process``).
DUE_AHEAD_S = 0.1

#: ``returns``: the face waits for the next tick (its return is over the version budget).
WAIT = -2

#: ``_stand``: the clip's stand-in is not known yet (``_stand_ins_of`` finds it).
NOT_YET = -2

#: ``_back``: the clip's return to neutral is not made (nor known to be synthesised) yet.
NOT_MADE = -3

#: Rank of a request by ``ClipKind`` (ACTION > HINT > NEUTRAL; NONE: nothing pending).
_RANK = np.array([2, 1, 0, -1], np.int8)


def row_groups(rows: np.ndarray) -> np.ndarray:
    """(n,) int64 group of each of ``rows`` (n, C) non-negative ints: equal rows, equal
    groups, numbered 0.. in sorted order (``np.unique(rows, axis=0)``'s inverse).

    Rows become one int64 each (mixed radix) where their ranges allow, so grouping is
    a 1-D sort: ``np.unique`` along an axis is ten times slower on a blast's rows.
    ``rows`` held column by column (the transpose of a C-contiguous (C, n) array) is
    read as it is: a max along the short axis of an (n, C) array is ten times slower.
    """
    if not len(rows):
        return np.zeros(0, np.int64)
    cols = rows.T if rows.T.flags.c_contiguous else np.ascontiguousarray(rows.T)  # (C, n)
    dims = cols.max(axis=1).astype(np.int64) + 1
    if float(np.prod(dims.astype(np.float64))) < 2.0**62:
        keys = np.ravel_multi_index(tuple(cols.astype(np.int64, copy=False)), tuple(dims.tolist()))
        return np.unique(keys, return_inverse=True)[1].reshape(-1)
    return np.unique(rows, axis=0, return_inverse=True)[1].reshape(-1)


def first_and_inverse(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(x, return_index=True, return_inverse=True)[1:]`` of (n,) ints: the
    index of each distinct value's first occurrence and the (n,) int64 group of each,
    in sorted order. An unstable sort, the first occurrences a min per group: the
    stable sort ``np.unique`` needs for them costs three times more."""
    if not len(x):
        return np.zeros(0, np.intp), np.zeros(0, np.int64)
    order = np.argsort(x)
    s = x[order]
    new = np.empty(len(s), bool)
    new[0] = True
    np.not_equal(s[1:], s[:-1], out=new[1:])
    first = np.minimum.reduceat(order, np.flatnonzero(new))
    inv = np.empty(len(x), np.int64)
    inv[order] = np.cumsum(new) - 1
    return first, inv


class SynthesisSystem(esper.Processor):
    """Serve clip requests of faces that are not mid-clip.

    Requests are columns (``RequestTable``, one pending request per face): a face
    mid-clip keeps its request until the clip ends (no pose jumps); a newer request of
    a higher or equal rank (action > hint > return to neutral) replaces an older one.
    A face takes its turn when it asks (``_take_turns``: the bank's ``face.variants``
    in turn, burst variants up to ``face.burst_variants``, then versions) and an
    action is served when due (its latency nearly over). Clips start from the face's
    anchor nodes (the neutral source, or the nodes its last clip ended on; for a clip
    with a stand-in, the stand-in's, restarted from the face's peak) and are cached by
    (kind, label, start nodes, variant). At most ``face.max_clips_per_tick`` clips are
    synthesised and ``face.max_versions_per_tick`` made from stored frames (versions,
    restarts, returns) per tick; other requests wait, their wait taken off their
    latency. Returns to neutral are made from stored frames (``returns``).
    """

    READS = frozenset(
        {"face.state", "face.anchor", "face.pose", "face.clip_id"}
        | {f"requests.{c}" for c in ("kind", "label", "action", "seq")}
        | {"appearance.delay", "life.latency"}
        | {f"idle.{c}" for c in ("pose_prev", "pose_cur", "pose_w", "stale")}  # settle
    )
    WRITES = frozenset(
        {"face.state", "face.kind", "face.clip_id", "face.cursor", "face.offset", "face.action"}
        | {f"requests.{c}" for c in ("kind", "label", "action", "seq")}
        | {"appearance.delay"}
        | {"face.pose", "idle.stale"}  # a clip blends from the pose idle left: settle it
    )

    def __init__(
        self,
        face: FaceTable,
        requests: RequestTable,
        store: FrameStore,
        clips: ClipSource,
        queues: TickQueues,
        rng: np.random.Generator,
        settings: FaceSettings,
        appearance: AppearanceTable | None = None,
        life: LifeTable | None = None,
        poses: PlayingPoses | None = None,
    ) -> None:
        self.face, self.requests, self.store, self.clips = face, requests, store, clips
        self.poses = poses  # settles the idle poses a clip start blends from
        # reaction latency per face (None: clips start at once)
        self.appearance, self.life = appearance, life
        self.queues, self.rng, self.settings = queues, rng, settings
        self.next_seq = 0
        self.clips_made = 0
        self.lags = self._lag_patterns()
        # clip key -> key id (kept for good: a key's versions outlive its clip), and
        # per key id its versions' clip ids (P patterns; -1: not made or dropped); pattern
        # 0, the clip itself, is the clip cache (the key's clip id, -1: none)
        self._kid: dict[tuple, int] = {}
        n_patterns = 1 if self.lags is None else len(self.lags)
        self._lag = np.full((64, n_patterns), -1, np.int64)
        # the keys as int64 (``_int_keys``): the radix (kind, label, start node per
        # region, variant; None: beyond an int64) and (sorted int keys, their key ids)
        self._radix: tuple[int, ...] | None = (1,) * (3 + len(face.regions))
        self._index: tuple[np.ndarray, np.ndarray] | None = None
        self._reindex()
        self.clips_lagged = 0
        self.clips_reversed = 0  # returns to neutral made by reversing an onset
        self.clips_restarted = 0  # clips restarted from another peak (no synthesis)
        self.ticks = 0
        self.sources = dict(clips.source_nodes())
        # (R, 1) the sources as a column of face.anchor's (R, n) layout
        self._source_col = np.array([self.sources[r] for r in face.regions], np.int64)[:, None]
        self._n_var = settings.variants if settings.variation else 1
        self._mask, self._region_idx, self._cap = self._region_map()
        # per clip id (ids only grow): the tick it was last served, and whether it is
        # an onset (an action from the neutral source) whose reverse is a return
        self._last_used = np.zeros(64, np.int64)
        self._onset = np.zeros(64, bool)
        self._base_of = np.full(64, -1, np.int64)  # a re-peaked version's base clip
        self._stand = np.full(64, NOT_YET, np.int64)  # an action clip's stand-in (-1: none)
        # an action clip's return to neutral (``returns``; -1: synthesised; ``NOT_MADE``):
        # a column, so the hundreds of hits a tick are one gather
        self._back = np.full(64, NOT_MADE, np.int64)
        self._near: dict[int, int] = {}  # within ``returns``: clip -> nearest bank onset
        self._restarted: dict[tuple[int, int], int] = {}  # (clip, version) -> restart
        # clip -> (its fade, its top speed): what a restart from it reads
        self._restart_src: dict[int, tuple[np.ndarray, float]] = {}
        # clip -> its region speeds (``RegionLags.region_speeds``): what its versions read
        self._lag_speeds: dict[int, np.ndarray] = {}
        self._kept = 0  # frames the last compaction kept
        # per face: the turn of its waiting request (variant * 2**16 + version in one
        # int32: one cold read per face, as one 1-D gather; -1: none yet) and the tick
        # it asked (a wait for the budget is taken off its latency)
        n = len(face.state)
        self._slot = np.full(n, -1, np.int32)
        self._asked = np.zeros(n, np.int32)
        self._derived_left = settings.max_versions_per_tick
        # (tick, rows that asked (sorted), their ``_requests``): ``_requests_now``
        self._asked_now: tuple | None = None

    def _lag_patterns(self) -> RegionLags | None:
        """The lag patterns (``sim.motion.lags``), None when ``face.region_lag`` is 0.

        Drawn from a child of the world's rng (``spawn`` leaves the parent's stream
        as it is), which also makes the versions' peak swaps: switching lags on moves
        no draw of the world's rng by itself."""
        region_of = getattr(self.clips, "landmark_regions", None)
        fps = float(getattr(self.clips, "fps", 30.0))
        max_lag = int(round(self.settings.region_lag * fps))
        if region_of is None or max_lag < 1 or self.settings.lag_patterns < 2:
            return None
        region_of = np.asarray(region_of, np.int64)
        n_regions = int(region_of.max()) + 1
        (self.lag_rng,) = self.rng.spawn(1)
        patterns = lag_patterns(self.settings.lag_patterns, n_regions, max_lag, self.lag_rng)
        # px per clip frame: the synthesiser's cap on landmark speed
        cap = getattr(self.clips, "max_speed", None)
        if cap is not None:
            cap = cap * float(getattr(self.clips, "db_fps", fps)) / fps
        return RegionLags(patterns, region_of, cap)

    def _region_map(self) -> tuple[np.ndarray | None, np.ndarray | None, float | None]:
        """(L, R) region mask, (L,) region of each landmark (0 outside every region,
        which never moves) and the speed cap in px per clip frame, for restarts;
        Nones for a clip source without ``landmark_regions``."""
        region_of = getattr(self.clips, "landmark_regions", None)
        if region_of is None:
            return None, None, None
        region_of = np.asarray(region_of, np.int64)
        mask = (region_of[:, None] == np.arange(int(region_of.max()) + 1)).astype(np.float32)
        cap = getattr(self.clips, "max_speed", None)
        if cap is not None:
            fps = float(getattr(self.clips, "fps", 30.0))
            cap = cap * float(getattr(self.clips, "db_fps", fps)) / fps
        return mask, np.maximum(region_of, 0), cap

    @property
    def pending(self) -> np.ndarray:
        """Rows with a request waiting."""
        return np.nonzero(self.requests.kind != ClipKind.NONE)[0]

    def merge(self) -> None:
        """Fold this tick's request batches into the request table; give the faces
        that asked their turns (``_take_turns``)."""
        rq = self.requests
        asked = []
        for req in self.queues.requests:
            rows = np.asarray(req.rows, np.int64)
            take = _RANK[req.kind] >= _RANK[rq.kind[rows]]
            r = rows[take]
            fresh = r[rq.kind[r] == ClipKind.NONE]
            rq.seq[fresh] = self.next_seq + np.arange(len(fresh))
            self.next_seq += len(fresh)
            rq.kind[r], rq.label[r], rq.action[r] = req.kind, req.labels[take], req.actions[take]
            self._asked[r] = self.ticks  # its wait counts from now
            asked.append(r)
        self.queues.requests = []
        if not asked:
            return
        rows = distinct(np.concatenate(asked))
        if self.life is not None and self.life.config.timing:
            # the faces due first take the first turns (the bank, then bursts), so a
            # blast's burst variants are made as its wave needs them
            late = self.life.latency[rows] + self.appearance.delay[rows]
            order = np.lexsort((rq.seq[rows], late))
        else:
            order = np.argsort(rq.seq[rows], kind="stable")
        # the request rows of this tick's askers, kept for serve (``_requests_now``);
        # their turns read the requests' keys (one int64 each) in turn order
        self._asked_now = (self.ticks, rows, *self._requests(rows))
        self._take_turns(rows[order], self._request_keys(self._asked_now[2])[order])

    def process(self, dt: float) -> None:
        self.ticks += 1
        self.merge()
        f, rq = self.face, self.requests
        # pending and not mid-clip, in one pass over the two columns (a gather of the
        # pending rows' states cost more than the scan)
        ready = np.flatnonzero((rq.kind != ClipKind.NONE) & (f.state != FaceState.PLAYING))
        timing = self.life is not None and self.life.config.timing
        kind = rq.kind[ready]
        if timing and len(ready):
            # an action is served when it is due (its latency nearly over), not when
            # asked: a face far from a blast keeps its idle life meanwhile, and the
            # clips a blast needs are made as its wave spreads
            late = self._late(ready, dt)  # kept for the cursors of the actions served
            due = (kind != ClipKind.ACTION) | (late <= DUE_AHEAD_S)
            ready, kind, late = ready[due], kind[due], late[due]
        stay = self._not_home(ready, kind)
        if not stay.all():
            ready, kind = ready[stay], kind[stay]
            if timing:
                late = late[stay]
        if not len(ready):
            return
        order = np.argsort(rq.seq[ready], kind="stable")
        ready, kind = ready[order], kind[order]
        if self.store.full():  # over max_frames and twice what the last compaction kept
            self.compact()
        self._derived_left = self.settings.max_versions_per_tick
        cids = np.full(len(ready), -1, np.int32)
        back = kind == ClipKind.NEUTRAL
        if self.settings.returns == "reversed" and back.any():
            cids[back] = self.returns(ready[back])
        todo = cids == -1
        cids[todo] = self.serve(ready[todo])
        cids[cids < 0] = -1
        self._last_used[cids[cids >= 0]] = self.ticks
        ok = cids >= 0
        rows = ready[ok]
        f.state[rows], f.kind[rows], f.clip_id[rows], f.cursor[rows] = (
            FaceState.PLAYING,
            rq.kind[rows],
            cids[ok],
            0.0,
        )
        first = self.store.offsets[cids[ok]]  # each clip's first frame
        if self.poses is not None:  # settles the rows and starts their blends in one pass
            self.poses.start(rows, first)
        else:
            f.offset.start(rows, f.pose, self.store.frames, first)
        if timing:
            # an action starts after the face's own latency plus its distance term,
            # counted from when it was asked: a negative cursor holds the pose for
            # what is left of it
            act = kind[ok] == ClipKind.ACTION
            acts = rows[act]
            fps = float(getattr(self.clips, "fps", 30.0))
            f.cursor[acts] = -np.maximum(late[order][ok][act], 0.0) * fps
            self.appearance.delay[acts] = 0.0
        shown = rows[kind[ok] != ClipKind.NEUTRAL]
        f.action[shown] = rq.action[shown]
        rq.kind[rows] = ClipKind.NONE

    def _not_home(self, ready: np.ndarray, kind: np.ndarray) -> np.ndarray:
        """(n,) bool: which of ``ready`` (their request kinds ``kind``) stay; the faces
        asking to return to neutral from the neutral source itself (after a hint, which
        ends where it began) go idle now.

        Their return would not move (a clip of 2-6 frames on the source's pose), yet it
        cost a clip start and end (about 200 faces a tick at 100k)."""
        stay = np.ones(len(ready), bool)
        back = np.flatnonzero(kind == ClipKind.NEUTRAL)
        if not len(back):
            return stay
        home = back[(anchors_of(self.face.anchor, ready[back]) == self._source_col).all(axis=0)]
        if len(home):
            rows = ready[home]
            self.face.state[rows], self.face.action[rows] = FaceState.IDLE, NO_ACTION
            self.requests.kind[rows] = ClipKind.NONE
            stay[home] = False
        return stay

    def _late(self, rows: np.ndarray, dt: float) -> np.ndarray:
        """(n,) seconds until the actions of ``rows`` are to start (<= 0: due)."""
        waited = (self.ticks - self._asked[rows]) * dt
        return self.life.latency[rows] + self.appearance.delay[rows] - waited

    def serve(self, ready: np.ndarray) -> np.ndarray:
        """Clip id for each of ``ready`` (rows, in request order); -1: wait a tick.

        Each face plays the variant and version of its turn (``_take_turns``): the
        clip of its (kind, label, start nodes, variant) from the cache, or synthesised
        within ``face.max_clips_per_tick``, then its version (``lagged``) and, for a
        face on a re-peaked version, restarted from there (``_restarted_many``), both within
        ``face.max_versions_per_tick``. Grouping is numpy; Python runs once per
        distinct clip (its cache lookup), per miss and per distinct restart: a
        version's hit is a gather from the lag table (``_lag``).
        """
        f, st = self.face, self.settings
        # a face on a re-peaked version asks for the clip from its base's end nodes,
        # restarted from the version's end pose (``sim.motion.versions``)
        request, via, base, _ = self._requests_now(ready)  # (2 + R, n), (n,), (n,), _
        held = via >= 0
        n_burst = max(st.variants, st.burst_variants) if st.variation else 1
        slot = np.maximum(self._slot[ready], 0).astype(np.int64)  # none yet: 0, 0
        variant, version = slot >> 16, slot & 0xFFFF
        n_versions = 1 if self.lags is None else len(self.lags)
        # one step per distinct clip (make) and distinct version, at its first face;
        # a clip key (kind, label, start nodes, variant) is one int64 (its order theirs)
        key = self._int_keys(request, variant)
        if key is None:  # beyond an int64: numbered by a sort of the rows
            key = row_groups(request.T) * n_burst + variant
        clip_first, clip_inv = first_and_inverse(key)
        ver_at, ver_inv = first_and_inverse(clip_inv * n_versions + version)
        ver_first = ver_at[version[ver_at] > 0]
        # the key ids: a search of the sorted int keys (``_key_ids``); Python runs per
        # new key and per cache miss; a version's hit is a gather from the lag table
        made, regions = 0, f.regions
        sources = tuple(self.sources.values())
        kids = self._key_ids(request, variant, clip_first, key[clip_first])
        clip_ids = self._lag[kids, 0].tolist()  # the cache's clip ids
        ver_clip = clip_inv[ver_first]  # each version step's clip slot
        ver_pat = version[ver_first]
        ver_ids = self._lag[kids[ver_clip], ver_pat]
        # the misses in (face, clip before version) order, as sorted (i, is_version)
        clip_miss = np.flatnonzero(np.array(clip_ids, np.int64) < 0)
        ver_miss = np.flatnonzero(ver_ids < 0)
        at = np.concatenate([clip_first[clip_miss], ver_first[ver_miss]])
        flags = np.repeat(np.array([False, True]), [len(clip_miss), len(ver_miss)])
        slot = np.concatenate([clip_miss, ver_miss])
        order = np.lexsort((flags, at))
        for is_version, s in zip(flags[order].tolist(), slot[order].tolist(), strict=True):
            if is_version:
                j = int(ver_clip[s])
                if clip_ids[j] >= 0:
                    kind = int(request[0, clip_first[j]])
                    ver_ids[s] = self.lagged(int(kids[j]), kind, clip_ids[j], int(ver_pat[s]))
                continue
            if made >= st.max_clips_per_tick:
                continue  # over this tick's synthesis budget: wait for the next
            kind, label, starts, _ = self._key_at(request, variant, int(clip_first[s]))
            clip = self.make(kind, LABELS[label], dict(zip(regions, starts, strict=True)))
            cid = self._lag[kids[s], 0] = self.store.add(clip.frames, clip.end_nodes, clip.label)
            self._note(cid, kind == ClipKind.ACTION and starts == sources)
            self.clips_made += 1
            made += 1
            clip_ids[s] = cid
        cids = np.array(clip_ids, np.int64)[clip_inv]
        lagged = (version > 0) & (cids >= 0)
        by_version = np.full(len(ver_at), -1, np.int64)
        by_version[ver_inv[ver_first]] = ver_ids
        cids[lagged] = by_version[ver_inv[lagged]]
        held &= cids >= 0
        if held.any():
            pair = np.stack([cids[held], via[held], base[held]])  # (3, h)
            # grouped by (clip, version) in that order: a version has one stand-in
            one, inv = first_and_inverse(pair[0] * (int(pair[1].max()) + 1) + pair[1])
            cids[held] = self._restarted_many(pair[:, one])[inv]
        return cids.astype(np.int32)

    def _requests_now(self, rows: np.ndarray) -> tuple[np.ndarray, ...]:
        """``_requests(rows)``, the columns of the rows that asked this tick taken from
        ``merge``'s (about half of those served): nothing a request row reads (the
        requests, the faces' clips, kinds and anchors, the stand-ins and the store's
        clips) changes between the two but by a compaction, which drops them."""
        hit, at = self._asked_at(rows)
        if hit is None:
            return self._requests(rows)
        kept = self._asked_now[2:]
        if hit.all():
            return np.take(kept[0], at, axis=1), *(k[at] for k in kept[1:])
        miss = ~hit
        out = np.empty((len(kept[0]), len(rows)), np.int64)
        out[:, hit] = np.take(kept[0], at, axis=1)
        cols = [out] + [np.empty(len(rows), np.int64) for _ in kept[1:]]
        for col, k in zip(cols[1:], kept[1:], strict=True):
            col[hit] = k[at]
        for col, new in zip(cols, self._requests(rows[miss]), strict=True):
            col[..., miss] = new
        return tuple(cols)

    def _asked_at(self, rows: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Which of ``rows`` asked this tick (``merge``'s ``_asked_now``) and where they
        are among those; None, None where nothing is kept."""
        kept = self._asked_now
        if kept is None or kept[0] != self.ticks or not len(kept[1]):
            return None, None
        asked = kept[1]
        pos = np.minimum(np.searchsorted(asked, rows), len(asked) - 1)
        hit = asked[pos] == rows
        return hit, pos[hit]

    def _requests(self, rows: np.ndarray) -> tuple[np.ndarray, ...]:
        """(2 + R, n) int64 (kind, label, start node per region) of the requests of
        ``rows`` (n,), column by column (``row_groups(out.T)``), and (n,) ``via``,
        ``base`` and ``ended``: the clip each face ended its last action on where that
        clip has a stand-in, the stand-in (``_stand_ins_of``; -1: none), and the action
        clip whose end it holds (``_ended``). A face starts from its anchor nodes, or
        with a stand-in from the stand-in's end nodes (then restarted from its own
        peak). The anchor nodes are gathered once: the stand-in test (still where its
        clip ended) reads them from the rows."""
        f, rq, st = self.face, self.requests, self.store
        out = np.empty((2 + len(f.regions), len(rows)), np.int64)
        out[0] = rq.kind[rows]
        out[1] = rq.label[rows]
        out[2:] = anchors_of(f.anchor, rows)
        via, base = np.full(len(rows), -1, np.int64), np.full(len(rows), -1, np.int64)
        ended = self._ended(rows, out[2:])
        if self._mask is None:
            return out, via, base, ended
        at = np.flatnonzero(ended >= 0)
        if at.size:
            c = ended
            stand = self._stand_ins_of(c[at])
            at, stand = at[stand >= 0], stand[stand >= 0]
            live = st.lengths[stand] > 0
            at, stand = at[live], stand[live]
            via[at], base[at] = c[at], stand
            out[2:, at] = np.take(st.end, stand, axis=0).T
        return out, via, base, ended

    def _ended(self, rows: np.ndarray, anchor: np.ndarray | None = None) -> np.ndarray:
        """(n,) the action clip each of ``rows`` still holds the end of (its anchor nodes
        that clip's end nodes), -1: none. ``anchor`` (R, n): the rows' anchor nodes
        where gathered already (else the candidates' are)."""
        f, st = self.face, self.store
        out = np.full(len(rows), -1, np.int64)
        if not len(st.clips):
            return out
        cid = f.clip_id[rows].astype(np.int64)
        known = (cid >= 0) & (cid < min(len(st.clips), len(self._base_of)))
        c = np.where(known, cid, 0)
        at = np.flatnonzero(known & (st.lengths[c] > 0) & (f.kind[rows] == ClipKind.ACTION))
        # still where it ended (compared for the candidates only, region by region)
        nodes = anchors_of(f.anchor, rows[at]) if anchor is None else anchor[:, at]
        # ``take`` of the (C, R) end rows: fancy indexing of rows this short costs 5x
        at = at[(nodes == np.take(st.end, c[at], axis=0).T).all(axis=0)]
        out[at] = c[at]
        return out

    def _request_keys(self, request: np.ndarray) -> np.ndarray:
        """(n,) int64 of the requests ``request`` (2 + R, n) whose order is theirs
        (``_int_keys`` without a variant, else ``row_groups``' numbers)."""
        key = self._int_keys(request, np.zeros(request.shape[1], np.int64))
        return row_groups(request.T) if key is None else key

    @staticmethod
    def _key_at(request: np.ndarray, variant: np.ndarray, i: int) -> tuple:
        """The clip key (kind, label, start nodes, variant) of column ``i`` of ``request``."""
        col = request[:, i].tolist()
        return col[0], col[1], tuple(col[2:]), int(variant[i])

    def _int_keys(self, request: np.ndarray, variant: np.ndarray) -> np.ndarray | None:
        """(n,) int64 clip keys of ``request`` (2 + R, n) and ``variant`` (n,) in one number
        each (mixed radix ``_radix``: their order the keys' order); None where the
        radix grows beyond an int64. A value over its digit grows the radix (powers of
        two) and re-indexes the known keys (``_reindex``)."""
        if self._radix is not None:
            try:
                return np.ravel_multi_index((*request, variant), self._radix)
            except ValueError:  # a value over its digit
                pass
            top = np.append(request.max(axis=1), variant.max()) + 1
            need = 1 << np.ceil(np.log2(np.maximum(top, 1))).astype(np.int64)
            radix = tuple(np.maximum(need, self._radix).tolist())
            if float(np.prod(np.array(radix, np.float64))) < 2.0**62:
                self._radix = radix
                self._reindex()
                return np.ravel_multi_index((*request, variant), self._radix)
            self._radix = self._index = None  # from now on the keys' tuples alone
        return None

    def _reindex(self) -> None:
        """``_index``: the known keys' int keys (``_radix``), sorted, and their key ids."""
        if self._radix is None:
            return
        rows = [(k[0], k[1], *k[2], k[3]) for k in self._kid]
        ids = np.fromiter(self._kid.values(), np.int64, len(rows))
        if not rows:
            self._index = (np.zeros(0, np.int64), ids)
            return
        ik = np.ravel_multi_index(tuple(np.array(rows, np.int64).T), self._radix)
        order = np.argsort(ik)
        self._index = (ik[order], ids[order])

    def _key_ids(
        self, request: np.ndarray, variant: np.ndarray, at: np.ndarray, ik: np.ndarray | None
    ) -> np.ndarray:
        """(m,) key ids of the clip keys of columns ``at`` (m,) of ``request``, whose int
        keys ``ik`` (m,) ascend (None: none); a new key gets the next id, in order. The
        int keys are searched in ``_index``: the dict of keys only for new ones."""
        kid_of = self._kid
        if ik is None or self._index is None:
            keys = [self._key_at(request, variant, i) for i in at.tolist()]
            kids = np.array([kid_of.setdefault(k, len(kid_of)) for k in keys], np.int64)
        else:
            known, ids = self._index
            pos = np.searchsorted(known, ik)
            if len(known):
                near = np.minimum(pos, len(known) - 1)
                hit = known[near] == ik
                kids = np.where(hit, ids[near], -1)
            else:
                hit, kids = np.zeros(len(ik), bool), np.full(len(ik), -1, np.int64)
            new = np.flatnonzero(~hit)
            if new.size:
                keys = [self._key_at(request, variant, i) for i in at[new].tolist()]
                fresh = np.array([kid_of.setdefault(k, len(kid_of)) for k in keys], np.int64)
                kids[new] = fresh
                self._index = (np.insert(known, pos[new], ik[new]), np.insert(ids, pos[new], fresh))
        self._lag_rows(len(kid_of))
        return kids

    def _lag_rows(self, n: int) -> None:
        """Room for ``n`` key ids in the lag table (doubling)."""
        if n > len(self._lag):
            grow = np.full((max(n, 2 * len(self._lag)), self._lag.shape[1]), -1, np.int64)
            grow[: len(self._lag)] = self._lag
            self._lag = grow

    def _take_turns(self, rows: np.ndarray, key: np.ndarray | None = None) -> None:
        """Give the faces that asked this tick (``rows``, in turn order) their turns:
        the variant and version each will play (``_slot``).

        Faces asking for the same clip (kind, label, start nodes) in one tick take the
        bank's variants in turn from the request's own draw: each its own draw would
        give some variants several faces and others none, and faces reacting together
        would move alike. A group over twice the bank (an event reaching many faces at
        once) then takes burst variants (made like any clip, within the synthesis
        budget, kept for later bursts); the small groups contagion makes every tick
        share the bank, two faces a variant at most, so the steady tick makes no more
        clips. The k-th face past those plays version k of its clip (``lagged``).
        Turns are taken when asked, not when served: a face keeps its turn while it
        waits for its latency or a budget, so faces reacting together stay apart.
        """
        st = self.settings
        n_var = st.variants if st.variation else 1
        n_burst = max(n_var, st.burst_variants) if st.variation else 1
        if key is None:  # (n,) the rows' request keys (``_request_keys``)
            key = self._request_keys(self._requests(rows)[0])
        group = first_and_inverse(key)[1]
        size = np.bincount(group)
        order = np.argsort(group, kind="stable")
        k = np.empty(len(rows), np.int64)
        k[order] = np.arange(len(rows)) - np.repeat(np.cumsum(size) - size, size)
        v0 = self.rng.integers(st.variants, size=len(size)) if st.variation else 0 * size
        burst = (k >= n_var) & (size[group] > 2 * n_var)
        variant = np.where(burst, k % n_burst, (v0[group] + k) % n_var)
        slots = np.where(burst, n_burst, n_var)
        n_versions = 1 if self.lags is None else len(self.lags)
        version = np.where(k >= slots, (k // slots) % n_versions, 0)
        self._slot[rows] = (variant << 16) + version  # both < 2**15, as int16 columns held

    def _stand_ins_of(self, clips: np.ndarray) -> np.ndarray:
        """(n,) the stand-in of each of action clips ``clips`` (n,): the clip whose end
        nodes the follow-ups of the clip are made from (then restarted from its peak),
        -1: its own.

        A clip that ends on the end nodes of a bank onset of its label (``face.variants``
        from the neutral source, or a lagged version of one) keeps its own. Any other
        (a burst variant, a re-peaked version, a transition, a chain, a restart) has the
        bank onset of its label nearest its peak (``_nearest``'s per-landmark distances
        and means): the transitions a crowd makes then start from a few peaks per
        label, not from every peak a clip ever ended on (misses would multiply at every
        step). Known ones are a gather (``_stand``); those not known yet are found
        together per label: a 100k crowd meets dozens of new clips a tick, and one small
        gather and distance per clip cost more than the arithmetic."""
        out = self._stand[clips]
        if not (out == NOT_YET).any():
            return out
        st = self.store
        by_label: dict[str, list[int]] = {}
        for u in distinct(clips[out == NOT_YET]).tolist():
            by_label.setdefault(st.clips[u].label, []).append(u)
        for label, cids in by_label.items():
            bank = self._bank(label)
            c = np.array(cids, np.int64)
            if not bank:
                self._stand[c] = -1
                continue
            own = (st.end[bank][None] == st.end[c][:, None]).all(axis=2).any(axis=1)
            self._stand[c] = np.where(own, -1, self._nearest_many(c, bank))
        return self._stand[clips]

    def _nearest_many(self, clips: np.ndarray, bank: list[int]) -> np.ndarray:
        """(M,) ``_nearest(c, bank)`` of each of ``clips`` (M,), in one pass: the same
        per-landmark distances and means (a mean along the last axis, row by row)."""
        st = self.store
        last = st.frames[st.offsets[clips] + st.lengths[clips] - 1]  # (M, L, 2)
        peaks = st.frames[st.offsets[bank] + st.lengths[bank] - 1]  # (B, L, 2)
        d = peaks[None] - last[:, None]  # (M, B, L, 2)
        sq = d[..., 0] * d[..., 0]
        sq += d[..., 1] * d[..., 1]
        return np.array(bank, np.int64)[np.argmin(np.sqrt(sq).mean(axis=2), axis=1)]

    def _nearest(self, cid: int, clips: list[int]) -> int:
        """Of ``clips``, the one whose last frame is nearest clip ``cid``'s, -1: none."""
        if not clips:
            return -1
        st = self.store
        last = st.frames[st.offsets[cid] + st.lengths[cid] - 1]  # (L, 2)
        peaks = st.frames[st.offsets[clips] + st.lengths[clips] - 1]  # (B, L, 2)
        d = peaks - last
        sq = d[..., 0] * d[..., 0]  # ((peaks - last) ** 2).sum(-1), bit for bit, without
        sq += d[..., 1] * d[..., 1]  # a reduction over the axis of 2 (numpy's slowest)
        gap = np.sqrt(sq).mean(axis=1)
        return clips[int(np.argmin(gap))]

    def _bank(self, label: str) -> list[int]:
        """The stored bank onsets of ``label`` (``face.variants`` clips from the neutral
        source), clip ids; [] for none or for ``neutral``."""
        if label not in LABELS or label == NEUTRAL:
            return []
        st, k, sources = self.store, LABELS.index(label), tuple(self.sources.values())
        kids = [self._kid.get((ClipKind.ACTION, k, sources, v)) for v in range(self._n_var)]
        bank = [int(self._lag[i, 0]) for i in kids if i is not None]
        return [b for b in bank if b >= 0 and st.lengths[b] > 0]

    def _restarted_many(self, pairs: np.ndarray) -> np.ndarray:
        """(g,) int64 clip id of each column (cid, version, base) of ``pairs`` (3, g):
        clip ``cid`` (made from the end nodes of ``base``, the stand-in of ``version``)
        restarted from ``version``'s end pose, made once and cached; -1: the face waits
        a tick. Where a restart would outrun the speed cap, ``version`` loses its
        stand-in: its faces' follow-ups are then made from its own end.

        The misses within the version budget, in order, are made together: written back
        to back into the store's reserve (``restart_many``: a dozen distinct restarts a
        tick at 100k faces, each a small numpy pipeline of its own before), those over
        the cap cut out, the rest committed in order (the ids and frames of one call
        each)."""
        st, rs = self.store, self._restarted
        keys = list(zip(pairs[0].tolist(), pairs[1].tolist(), strict=True))
        out = [rs.get(k, -1) for k in keys]  # a restart's id is >= 0
        miss = [i for i, o in enumerate(out) if o < 0]
        make = miss[: max(self._derived_left, 0)]
        if not make:
            return np.array(out, np.int64)
        self._derived_left -= len(make)
        c, v, b = pairs[:, make]
        lengths, offsets = st.lengths, st.offsets
        delta = st.frames[offsets[v] + lengths[v] - 1] - st.frames[offsets[b] + lengths[b] - 1]
        good = self._restart_block(c.tolist(), delta)
        n = lengths[c].tolist()
        for i in range(len(make)):
            cid, ver = int(c[i]), int(v[i])
            if not good[i]:
                self._stand[ver] = -1  # its faces' follow-ups start from its own end
                continue
            stored = st.clips[cid]
            new = rs[(cid, ver)] = st.commit(n[i], stored.end_nodes, stored.label)
            self._note(new, False, int(self._base_of[cid]))
            self.clips_restarted += 1
            out[make[i]] = new
        return np.array(out, np.int64)

    def _restart_block(self, src: list[int], delta: np.ndarray) -> list[bool]:
        """Stored clips ``src`` (M ids) restarted by ``delta`` (M, L, 2), written back to
        back into the store's reserve (``restart_many``), those over the speed cap (or
        under two frames: no restart) cut out; whether each is made. The caller commits
        the made ones in order (each its source's length)."""
        st = self.store
        n = st.lengths[src].tolist()
        use = [i for i, t in enumerate(n) if t >= 2]
        block = st.reserve(sum(n[i] for i in use))  # before the views: it may grow
        frames, fades, fastest = [], [], []
        for i in use:
            a = int(st.offsets[src[i]])
            clip = st.frames[a : a + n[i]]
            kept = self._restart_src.get(src[i])
            if kept is None:  # a fade is the clip's size, dropped with it at compaction
                fade = restart_fade(region_progress(clip, self._mask), self._region_idx)
                kept = self._restart_src[src[i]] = (fade, top_speed(clip))
            frames.append(clip)
            fades.append(kept[0])
            fastest.append(kept[1])
        ok = restart_many(
            frames, delta[use], fades, np.array(fastest, np.float64), self._cap, block
        )
        if not ok.all():  # the clips over the cap cut out: the rest back to back
            rows = np.repeat(ok, [n[i] for i in use])
            block[: int(rows.sum())] = block[rows]
        made = [False] * len(src)
        for i, good in zip(use, ok.tolist(), strict=True):
            made[i] = good
        return made

    def lagged(self, kid: int, kind: int, cid: int, pattern: int) -> int:
        """Clip id of clip ``cid`` (key id ``kid``, of ``kind``) in its version ``pattern``
        (0: ``cid``).

        An action clip first ends on other peaks of its label where the synthesiser
        can do that (``repeak``: the same expression from another sample), then every
        clip plays with lag pattern ``pattern``. Made from the stored frames (no
        synthesis, outside the synthesis budget) and cached per key and pattern
        (``_lag``: dropped with the version's frames, not with ``cid``'s)."""
        if pattern == 0:
            return cid
        out = int(self._lag[kid, pattern])
        if out < 0:
            if self._derived_left <= 0:
                return -1  # over this tick's version budget: wait for the next
            self._derived_left -= 1
            st = self.store
            stored = st.clips[cid]
            frames = st.frames[stored.offset : stored.offset + stored.length]
            ends = stored.end_nodes
            repeak = getattr(self.clips, "repeak", None)
            speeds = None
            if kind == ClipKind.ACTION and repeak is not None:
                frames, ends = repeak(frames, ends, stored.label, self.lag_rng)
            elif self.lags.cap is not None and len(frames) >= 3:
                # the clip's own frames: its versions share their region speeds
                speeds = self._lag_speeds.get(cid)
                if speeds is None:
                    speeds = self._lag_speeds[cid] = self.lags.region_speeds(frames)
            # written straight into the store (no temporary, no copy)
            self.lags.apply(frames, pattern, out=st.reserve(len(frames)), speeds=speeds)
            out = st.commit(len(frames), ends, stored.label)
            self._lag[kid, pattern] = out
            # the same start (an onset's version is an onset); other ends: a base
            base = cid if ends != stored.end_nodes else -1
            self._note(out, bool(self._onset[cid]), base)
            self.clips_lagged += 1
        return out

    def returns(self, rows: np.ndarray) -> np.ndarray:
        """Clip ids of the returns to neutral of ``rows`` made from stored frames, -1
        where the synthesiser must make one (``face.returns: reversed``).

        The synthesiser walks back to neutral through the database's reversed copies:
        without variation its return from an onset's peak is that onset reversed to
        within 0.01 px. So a face whose last clip was an onset (an action from the
        neutral source, or a version of one) plays it backwards, keeping the onset's
        variation and version. A face that reached its peak otherwise (a transition, a
        chain) plays the reversed bank onset of its label (``face.variants``, from the
        source) whose peak is nearest, restarted from its own peak
        (``sim.motion.versions``): 0.5-0.9 px RMS from the synthesiser's own return,
        as far as its variation moves that return (0.3-0.9 px). One per clip, cached,
        no synthesis, outside ``face.max_clips_per_tick``. A hint's return, a label
        with no onset in the bank yet, or a restart over the speed cap is synthesised.
        """
        st = self.store
        out = np.full(len(rows), -1, np.int64)
        if not len(st.clips):
            return out
        # the clip whose end each face holds, for those that asked this tick as
        # ``merge`` found it (most returns are asked and served in one tick)
        hit, at = self._asked_at(rows)
        if hit is None:
            c = self._ended(rows)
        else:
            c = np.empty(len(rows), np.int64)
            c[hit] = self._asked_now[5][at]
            c[~hit] = self._ended(rows[~hit])
        ok = c >= 0
        if ok.any():
            first, inv = first_and_inverse(c[ok])  # np.unique's, by an unstable sort
            clips = c[ok][first]
            back = self._back[clips]  # return_of's cache hits without the call
            miss = back == NOT_MADE
            if miss.any():  # the misses in order (one may make another's: looked up then)
                todo = clips[miss].tolist()
                self._near_onsets(todo)
                back[miss] = self._returns_of(todo)
            out[ok] = back[inv]
            self._last_used[clips] = self.ticks  # a kept clip keeps its return
            self._near = {}
        return out

    def _returns_of(self, clips: list[int]) -> list[int]:
        """``return_of`` of each of ``clips`` in order, the common case made together:
        a clip that is no onset, whose nearest bank onset's return is made, is that
        return restarted from its peak (one budget step, made or not), and runs of them
        are restarted in one block (``_restart_block``) and committed in order before
        any other case goes through ``return_of`` (its commits keep their order)."""
        out, run = [], []
        for u in clips:
            o = self._near.get(u, -1)
            if self._back[u] != NOT_MADE or self._onset[u] or o < 0 or self._back[o] < 0:
                self._restart_returns(run, out)
                out.append(self.return_of(u))
            elif self._derived_left <= 0:
                out.append(WAIT)  # over this tick's version budget: wait for the next
            else:
                self._derived_left -= 1
                run.append((len(out), u, int(self._back[o])))
                out.append(NOT_MADE)
        self._restart_returns(run, out)
        return out

    def _restart_returns(self, run: list[tuple[int, int, int]], out: list[int]) -> None:
        """Make the returns of ``run`` ((slot in ``out``, clip, its onset's return) each):
        the onset's return restarted from the clip's peak (``_restarted_return``'s),
        committed in order; a restart over the speed cap is synthesised (-1)."""
        if not run:
            return
        st = self.store
        slot, clips, backs = zip(*run, strict=True)
        u, b = np.array(clips, np.int64), np.array(backs, np.int64)
        delta = st.frames[st.offsets[u] + st.lengths[u] - 1] - st.frames[st.offsets[b]]
        made = self._restart_block(list(backs), delta)
        lengths = st.lengths[b].tolist()
        for i, cid, good, t in zip(slot, clips, made, lengths, strict=True):
            if good:
                self.clips_restarted += 1
                new = st.commit(t, self.sources, NEUTRAL)
                self._note(new, False)  # may grow the per-clip columns: ``_back`` after it
                self._back[cid] = new
            else:
                self._back[cid] = -1  # synthesised: asked once, not every tick
            out[i] = int(self._back[cid])
        run.clear()

    def _near_onsets(self, clips: list[int]) -> None:
        """``_near``: the bank onset nearest each of ``clips`` that is no onset itself
        (what ``_restarted_return`` restarts), found together per label; the bank does
        not change while ``returns`` makes returns (they go to ``_back``)."""
        st = self.store
        by_label: dict[str, list[int]] = {}
        for u in clips:
            if not self._onset[u]:
                by_label.setdefault(st.clips[u].label, []).append(u)
        for label, cids in by_label.items():
            bank = self._bank(label)
            if bank and self._mask is not None:
                near = self._nearest_many(np.array(cids, np.int64), bank)
                self._near.update(zip(cids, near.tolist(), strict=True))

    def return_of(self, cid: int) -> int:
        """The return to neutral from action clip ``cid``'s end (``returns``), -1: none."""
        out = int(self._back[cid])
        if out != NOT_MADE:
            return out
        if self._derived_left <= 0:
            return WAIT  # over this tick's version budget: wait for the next
        self._derived_left -= 1
        st = self.store
        if self._onset[cid]:
            a = int(st.offsets[cid])
            frames = st.frames[a : a + int(st.lengths[cid])][::-1]
            st.reserve(len(frames))[...] = frames
            self.clips_reversed += 1
        else:
            frames = self._restarted_return(cid)  # written into the store's reserve
            if frames is None:
                self._back[cid] = -1  # synthesised: asked once, not every tick
                return -1
            if isinstance(frames, int):  # WAIT: the bank onset's own return is over budget
                self._derived_left += 1  # nothing was made for cid
                return WAIT
        out = st.commit(len(frames), self.sources, NEUTRAL)
        self._note(out, False)  # may grow the per-clip columns: ``_back`` after it
        self._back[cid] = out
        return out

    def _restarted_return(self, cid: int) -> np.ndarray | int | None:
        """The reversed bank onset of clip ``cid``'s label nearest its peak, restarted
        from that peak, written into the store's ``reserve`` (for ``return_of`` to
        commit); None without a stored bank onset or a region map (or over the speed
        cap); ``WAIT`` when that onset's reversal is over this tick's budget."""
        st = self.store
        if self._mask is None:
            return None
        onset = self._near.get(cid)
        if onset is None:
            onset = self._nearest(cid, self._bank(st.clips[cid].label))
        if onset < 0:
            return None
        last = st.frames[st.offsets[cid] + st.lengths[cid] - 1]  # (L, 2)
        back = self.return_of(onset)
        if back < 0:  # an onset always reverses, so only WAIT: never index from the end
            return WAIT
        a = int(st.offsets[back])
        frames = st.frames[a : a + int(st.lengths[back])]
        out = self._restart(back, frames, last - frames[0], out=st.reserve(len(frames)))
        if out is not None:
            self.clips_restarted += 1
        return out

    def _restart(
        self, cid: int, frames: np.ndarray, delta: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray | None:
        """``restart`` of ``frames`` (stored clip ``cid``'s) by ``delta``, into ``out``: their fade
        (``restart_fade``) and top speed kept per clip (many versions and returns restart
        the same few; a fade is the clip's size, dropped with it at compaction)."""
        src = self._restart_src.get(cid)
        if src is None and cid >= 0 and len(frames) >= 2:
            progress = region_progress(frames, self._mask)
            fade = restart_fade(progress, self._region_idx)
            src = self._restart_src[cid] = (fade, top_speed(frames))
        fade, fastest = (None, None) if src is None else src
        return restart(
            frames,
            delta,
            self._mask,
            self._region_idx,
            self._cap,
            fade=fade,
            fastest=fastest,
            out=out,
        )

    def _note(self, cid: int, onset: bool, base: int = -1) -> None:
        """Record a new clip id: whether it is an onset, the base clip of a re-peaked
        version (-1: none); served this tick."""
        if cid >= len(self._onset):
            grow = max(2 * len(self._onset), cid + 1) - len(self._onset)
            self._onset = np.concatenate([self._onset, np.zeros(grow, bool)])
            self._last_used = np.concatenate([self._last_used, np.zeros(grow, np.int64)])
            self._base_of = np.concatenate([self._base_of, np.full(grow, -1, np.int64)])
            self._stand = np.concatenate([self._stand, np.full(grow, NOT_YET, np.int64)])
            self._back = np.concatenate([self._back, np.full(grow, NOT_MADE, np.int64)])
        self._onset[cid], self._base_of[cid] = onset, base
        self._last_used[cid] = self.ticks

    def make(self, kind: int, label: str, start: dict[str, int]) -> Clip:
        variation = self.settings.variation
        if kind == ClipKind.ACTION:
            return self.clips.clip(label, self.rng, start=start, variation=variation)
        if kind == ClipKind.HINT:
            return self.clips.hint(label, self.rng, start=start, variation=variation)
        return self.clips.to_neutral(start, self.rng, variation=variation)

    def compact(self) -> None:
        """Free the frames of clips nobody needs; forget their cache entries.

        Kept: the clips of faces playing, holding or waiting (a holding face's onset
        becomes its return), and besides them the most recently served clips up to
        ``KEEP_SHARE`` of the store's ``max_frames``: the bank a steady crowd keeps
        asking for. Keeping only the playing clips (as before) forgot every clip a
        100k crowd was not playing at that moment, at every tick once the live clips
        alone filled the store: most requests then missed. The next compaction waits
        until the store holds twice what this one kept (amortised, never every tick).
        """
        f, st = self.face, self.store
        live = distinct(f.clip_id[f.state != FaceState.IDLE])
        live = live[(live >= 0) & (live < len(st.clips))]
        spare = np.setdiff1d(np.flatnonzero(st.lengths > 0), live)
        # most recently served first; among equals, the newest
        spare = spare[np.lexsort((-spare, -self._last_used[spare]))]
        fits = np.cumsum(st.lengths[spare]) <= KEEP_SHARE * st.max_frames
        keep = np.union1d(live, spare[fits])
        bases = np.concatenate([self._base_of[keep], self._stand[keep]])  # NOT_YET: < 0
        keep = np.union1d(keep, bases[bases >= 0])  # a kept clip restarts from its stand-in
        st.compact(keep)
        self._asked_now = None  # its stand-ins and store rows may be gone
        self._kept = st.used
        kept = set(keep.tolist())
        alive = np.zeros(len(st.clips) + 1, bool)  # the last entry: -1 (none) stays -1
        alive[keep] = True
        self._lag[~alive[self._lag]] = -1
        # key ids of keys with a clip or a version left, renumbered (ids are internal)
        held = (self._lag >= 0).any(axis=1)
        keys = [k for k, i in self._kid.items() if held[i]]
        rows = np.array([self._kid[k] for k in keys], np.int64)
        self._kid = {k: i for i, k in enumerate(keys)}
        self._reindex()
        lag = np.full((max(64, 2 * len(keys)), self._lag.shape[1]), -1, np.int64)
        lag[: len(keys)] = self._lag[rows]
        self._lag = lag
        # a return is kept where the clip and its return are (-1, synthesised, is asked again)
        alive = np.zeros(len(self._back), bool)
        alive[keep] = True
        back = self._back
        back[~(alive & (back >= 0) & alive[np.maximum(back, 0)])] = NOT_MADE
        self._restarted = {k: v for k, v in self._restarted.items() if v in kept and {*k} <= kept}
        # a stand-in is kept where the clip and its stand-in are (-1 is found again)
        alive = np.zeros(len(self._stand), bool)
        alive[keep] = True
        stand = self._stand
        stand[~(alive & (stand >= 0) & alive[np.maximum(stand, 0)])] = NOT_YET
        self._restart_src = {k: v for k, v in self._restart_src.items() if k in kept}
        self._lag_speeds = {k: v for k, v in self._lag_speeds.items() if k in kept}
