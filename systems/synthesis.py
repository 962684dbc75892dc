"""SynthesisSystem: requested expressions -> clips in the shared frame store."""

from __future__ import annotations

from typing import TYPE_CHECKING

import esper
import numpy as np

from sim.data.labels import LABELS
from sim.frames import FrameStore
from sim.motion.lags import RegionLags, lag_patterns
from sim.scene.schema import FaceSettings
from sim.tables import ClipKind, FaceState, FaceTable, RequestTable
from sim.tick import TickQueues

if TYPE_CHECKING:
    from sim.face.life import LifeTable
    from sim.face.play import PlayingPoses
    from sim.face.table import AppearanceTable
    from sim.motion.clip import Clip
    from sim.motion.source import ClipSource

#: Rank of a request by ``ClipKind`` (ACTION > HINT > NEUTRAL; NONE: nothing pending).
_RANK = np.array([2, 1, 0, -1], np.int8)


class SynthesisSystem(esper.Processor):
    """Serve clip requests of faces that are not mid-clip.

    Requests are columns (``RequestTable``, one pending request per face): a face
    mid-clip keeps its request until the clip ends (no pose jumps); a newer request of
    a higher or equal rank (action > hint > return to neutral) replaces an older one.
    Clips start from the face's anchor nodes (``face.anchor``: the neutral source, or
    the node its last clip ended on) and are cached by (kind, label, start nodes,
    variant): faces share ``face.variants`` clips per start, drawn with the seeded
    rng, stored once; faces served the same request in one tick take the variants in
    turn, and a group over twice ``face.variants`` then burst variants up to
    ``face.burst_variants``; the second and later faces on one clip in a tick play
    versions of it (``lagged``: other peaks, regions setting off apart). At most
    ``face.max_clips_per_tick`` new clips are synthesised per tick (cache hits are
    free); other requests wait, in order, for the next tick.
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
        self.cache: dict[tuple, int] = {}
        self.clips_made = 0
        self.lags = self._lag_patterns()
        self.clips_lagged = 0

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

    @property
    def pending(self) -> np.ndarray:
        """Rows with a request waiting."""
        return np.nonzero(self.requests.kind != ClipKind.NONE)[0]

    def merge(self) -> None:
        """Fold this tick's request batches into the request table."""
        rq = self.requests
        for req in self.queues.requests:
            rows = np.asarray(req.rows, np.int64)
            take = _RANK[req.kind] >= _RANK[rq.kind[rows]]
            r = rows[take]
            fresh = r[rq.kind[r] == ClipKind.NONE]
            rq.seq[fresh] = self.next_seq + np.arange(len(fresh))
            self.next_seq += len(fresh)
            rq.kind[r], rq.label[r], rq.action[r] = req.kind, req.labels[take], req.actions[take]
        self.queues.requests = []

    def process(self, dt: float) -> None:
        self.merge()
        f, rq = self.face, self.requests
        cand = self.pending
        ready = cand[f.state[cand] != FaceState.PLAYING]
        if not len(ready):
            return
        ready = ready[np.argsort(rq.seq[ready], kind="stable")]
        if self.store.full():
            self.compact()
        cids = self.serve(ready)
        ok = cids >= 0
        rows = ready[ok]
        f.state[rows], f.kind[rows], f.clip_id[rows], f.cursor[rows] = (
            FaceState.PLAYING,
            rq.kind[rows],
            cids[ok],
            0.0,
        )
        if self.poses is not None:
            self.poses.settle(rows)
        f.offset[rows] = f.pose[rows] - self.store.frames[self.store.offsets[cids[ok]]]
        if self.life is not None and self.life.config.timing:
            # an action starts after the face's own latency plus its distance term:
            # a negative cursor holds the current pose until then
            acts = rows[rq.kind[rows] == ClipKind.ACTION]
            fps = float(getattr(self.clips, "fps", 30.0))
            f.cursor[acts] = -(self.life.latency[acts] + self.appearance.delay[acts]) * fps
            self.appearance.delay[acts] = 0.0
        shown = rows[rq.kind[rows] != ClipKind.NEUTRAL]
        f.action[shown] = rq.action[shown]
        rq.kind[rows] = ClipKind.NONE

    def serve(self, ready: np.ndarray) -> np.ndarray:
        """Clip id for each of ``ready`` (rows, in request order); -1: wait a tick.

        Faces asking for the same clip (kind, label, start nodes) in one tick get
        different variants: in turn from the first one's draw through the bank, then
        burst variants (made like any clip, within the synthesis budget, and kept for
        later bursts). Each its own draw would give some variants several faces and
        others none: faces reacting together would move alike. Burst variants only for
        groups over twice the bank (an event reaching many faces at once): the small
        groups contagion makes every tick share the bank, two faces a variant at most,
        so the steady tick makes no more clips. The k-th face to take a clip plays its
        version k (``lagged``). Grouping is numpy; Python runs once per distinct clip.
        """
        f, rq, st = self.face, self.requests, self.settings
        n = len(ready)
        start = f.anchor[:, ready].T  # (n, R)
        variants = self.rng.integers(st.variants, size=n) if st.variation else np.zeros(n, int)
        n_var = st.variants if st.variation else 1
        n_burst = max(n_var, st.burst_variants) if st.variation else 1
        request = np.column_stack([rq.kind[ready], rq.label[ready], start]).astype(np.int64)
        _, first, group, size = np.unique(
            request, axis=0, return_index=True, return_inverse=True, return_counts=True
        )
        group = group.reshape(-1)
        # k: the face's turn within its group, in request order
        order = np.argsort(group, kind="stable")
        k = np.empty(n, np.int64)
        k[order] = np.arange(n) - np.repeat(np.cumsum(size) - size, size)
        burst = (k >= n_var) & (size[group] > 2 * n_var)
        variant = np.where(burst, k % n_burst, (variants[first[group]] + k) % n_var)
        slots = np.where(burst, n_burst, n_var)
        n_versions = 1 if self.lags is None else len(self.lags)
        version = np.where(k >= slots, (k // slots) % n_versions, 0)
        # one step per distinct clip (make) and distinct version, at its first face
        clip_of = group * n_burst + variant
        _, clip_first, clip_inv = np.unique(clip_of, return_index=True, return_inverse=True)
        ver_of = clip_of * n_versions + version
        _, ver_first, ver_inv = np.unique(ver_of, return_index=True, return_inverse=True)
        ver_cid = np.full(len(ver_first), -1, np.int64)
        ver_first = ver_first[version[ver_first] > 0]
        steps = sorted([(i, 0) for i in clip_first.tolist()] + [(i, 1) for i in ver_first.tolist()])
        clip_cid = np.full(len(clip_first), -1, np.int64)
        kinds, labels = request[:, 0].tolist(), request[:, 1].tolist()
        made, cache, regions = 0, self.cache, f.regions
        for i, is_version in steps:
            key = (kinds[i], labels[i], tuple(start[i].tolist()), int(variant[i]))
            if is_version:
                base = int(clip_cid[clip_inv[i]])
                if base >= 0:
                    ver_cid[ver_inv[i]] = self.lagged(key, base, int(version[i]))
                continue
            cid = cache.get(key)
            if cid is None:
                if made >= st.max_clips_per_tick:
                    continue  # over this tick's synthesis budget: wait for the next
                clip = self.make(key[0], LABELS[key[1]], dict(zip(regions, key[2], strict=True)))
                cid = cache[key] = self.store.add(clip.frames, clip.end_nodes, clip.label)
                self.clips_made += 1
                made += 1
            clip_cid[clip_inv[i]] = cid
        cids = clip_cid[clip_inv]
        lagged = (version > 0) & (cids >= 0)
        cids[lagged] = ver_cid[ver_inv[lagged]]
        return cids.astype(np.int32)

    def lagged(self, key: tuple, cid: int, pattern: int) -> int:
        """Clip id of clip ``cid`` (cache ``key``) in its version ``pattern`` (0: ``cid``).

        An action clip first ends on other peaks of its label where the synthesiser
        can do that (``repeak``: the same expression from another sample), then every
        clip plays with lag pattern ``pattern``. Made from the stored frames (no
        synthesis, outside the synthesis budget) and cached like any clip."""
        if pattern == 0:
            return cid
        lag_key = (*key, "lag", pattern)
        out = self.cache.get(lag_key)
        if out is None:
            st = self.store
            frames = st.frames[st.offsets[cid] : st.offsets[cid] + st.lengths[cid]]
            stored = st.clips[cid]
            ends = stored.end_nodes
            repeak = getattr(self.clips, "repeak", None)
            if key[0] == ClipKind.ACTION and repeak is not None:
                frames, ends = repeak(frames, ends, stored.label, self.lag_rng)
            lagged = self.lags.apply(frames, pattern)
            out = self.cache[lag_key] = st.add(lagged, ends, stored.label)
            self.clips_lagged += 1
        return out

    def make(self, kind: int, label: str, start: dict[str, int]) -> Clip:
        variation = self.settings.variation
        if kind == ClipKind.ACTION:
            return self.clips.clip(label, self.rng, start=start, variation=variation)
        if kind == ClipKind.HINT:
            return self.clips.hint(label, self.rng, start=start, variation=variation)
        return self.clips.to_neutral(start, self.rng, variation=variation)

    def compact(self) -> None:
        """Free frames of clips nobody plays; forget their cache entries."""
        f = self.face
        live = f.clip_id[f.state == FaceState.PLAYING]
        self.store.compact(live)
        keep = set(np.unique(live).tolist())
        self.cache = {k: v for k, v in self.cache.items() if v in keep}
