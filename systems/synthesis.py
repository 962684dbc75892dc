"""SynthesisSystem: requested expressions -> clips in the shared frame store."""

from __future__ import annotations

from typing import TYPE_CHECKING

import esper
import numpy as np

from sim.data.labels import LABELS
from sim.pools import ACTION, HINT, NEUTRAL, PLAYING, CrowdPools, FrameStore, TickQueues
from sim.scene.schema import FaceSettings
from systems.idle import IdleLink

if TYPE_CHECKING:
    from sim.face.table import FaceTable
    from sim.motion.clip import Clip
    from sim.motion.synth import Synthesizer

_RANK = np.array([2, 1, 0, -1], np.int8)  # by kind ACTION, HINT, NEUTRAL; -1 = none pending


class SynthesisSystem(esper.Processor):
    """Serve clip requests of faces that are not mid-clip.

    Requests are columns (one pending request per face): a face mid-clip keeps its
    request until the clip ends (no pose jumps); a newer request of a higher or equal
    rank (action > hint > return to neutral) replaces an older one. Clips start from
    the face's anchor nodes (``pools.nodes``: the neutral source, or the node its last
    clip ended on) and are cached by (kind, label, start nodes, variant): faces share
    ``face.variants`` clips per start, drawn with the seeded rng, stored once. At most
    ``face.max_clips_per_tick`` new clips are synthesised per tick (cache hits are
    free); other requests wait, in order, for the next tick.
    """

    def __init__(
        self,
        pools: CrowdPools,
        store: FrameStore,
        synth: Synthesizer,
        queues: TickQueues,
        rng: np.random.Generator,
        face: FaceSettings,
        idle: IdleLink | None,
        timing: FaceTable | None = None,
    ) -> None:
        self.pools, self.store, self.synth, self.queues = pools, store, synth, queues
        self.timing = timing  # reaction latency per face (None: clips start at once)
        self.rng, self.face, self.idle = rng, face, idle
        self.regions = tuple(pools.nodes)
        n = pools.n
        self.kind = np.full(n, 3, np.int8)  # 3 = nothing pending
        self.label = np.zeros(n, np.int16)
        self.action = np.full(n, -1, np.int32)
        self.seq = np.zeros(n, np.int64)  # arrival order of the pending request
        self.next_seq = 0
        self.cache: dict[tuple, int] = {}
        self.clips_made = 0

    @property
    def pending(self) -> np.ndarray:
        """Rows with a request waiting."""
        return np.nonzero(self.kind != 3)[0]

    def merge(self) -> None:
        for req in self.queues.requests:
            rows = np.asarray(req.rows, np.int64)
            take = _RANK[req.kind] >= _RANK[self.kind[rows]]
            r = rows[take]
            fresh = r[self.kind[r] == 3]
            self.seq[fresh] = self.next_seq + np.arange(len(fresh))
            self.next_seq += len(fresh)
            self.kind[r], self.label[r], self.action[r] = (
                req.kind,
                req.labels[take],
                req.actions[take],
            )
        self.queues.requests = []

    def process(self, dt: float) -> None:
        self.merge()
        p = self.pools
        cand = self.pending
        ready = cand[p.state[cand] != PLAYING]
        if not len(ready):
            return
        ready = ready[np.argsort(self.seq[ready], kind="stable")]
        if self.store.full():
            self.compact()
        # clips start from the face's anchor (idle hops stay within a pixel or two of
        # it): a crowd then shares a few clips per anchor; playback blends the offset
        start = np.stack([p.nodes[r][ready] for r in self.regions], 1)
        if self.face.variation:
            variants = self.rng.integers(self.face.variants, size=len(ready)).tolist()
        else:
            variants = [0] * len(ready)
        kinds, labels = self.kind[ready].tolist(), self.label[ready].tolist()
        cids = np.full(len(ready), -1, np.int32)
        made, cache = 0, self.cache
        for i, key in enumerate(
            zip(kinds, labels, map(tuple, start.tolist()), variants, strict=True)
        ):
            cid = cache.get(key)
            if cid is None:
                if made >= self.face.max_clips_per_tick:
                    continue  # over this tick's synthesis budget: wait for the next
                clip = self.make(
                    key[0], LABELS[key[1]], dict(zip(self.regions, key[2], strict=True))
                )
                cid = cache[key] = self.store.add(clip.frames, clip.end_nodes, clip.label)
                self.clips_made += 1
                made += 1
            cids[i] = cid
        ok = cids >= 0
        rows = ready[ok]
        p.state[rows], p.kind[rows], p.clip_id[rows], p.cursor[rows] = (
            PLAYING,
            self.kind[rows],
            cids[ok],
            0.0,
        )
        p.offset[rows] = p.pose[rows] - self.store.frames[self.store.offsets[cids[ok]]]
        t = self.timing
        if t is not None and t.life.config.timing:
            # an action starts after the face's own latency plus its distance term:
            # a negative cursor holds the current pose until then
            acts = rows[self.kind[rows] == ACTION]
            fps = float(getattr(self.synth, "fps", 30.0))
            p.cursor[acts] = -(t.life.latency[acts] + t.delay[acts]) * fps
            t.delay[acts] = 0.0
        shown = rows[self.kind[rows] != NEUTRAL]
        p.action[shown] = self.action[shown]
        self.kind[rows] = 3

    def make(self, kind: int, label: str, start: dict[str, int]) -> Clip:
        variation = self.face.variation
        if kind == ACTION:
            return self.synth.clip(label, self.rng, start=start, variation=variation)
        if kind == HINT:
            return self.synth.hint(label, self.rng, start=start, variation=variation)
        return self.synth.to_neutral(start, self.rng, variation=variation)

    def compact(self) -> None:
        """Free frames of clips nobody plays; forget their cache entries."""
        p = self.pools
        live = p.clip_id[p.state == PLAYING]
        self.store.compact(live)
        keep = set(np.unique(live).tolist())
        self.cache = {k: v for k, v in self.cache.items() if v in keep}
