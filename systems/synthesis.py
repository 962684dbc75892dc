"""SynthesisSystem: requested expressions -> clips in the shared frame store."""

from __future__ import annotations

from collections.abc import Sequence

import esper
import numpy as np

from components import FaceTrack
from sim.pools import (
    ACTION,
    HINT,
    NEUTRAL,
    PLAYING,
    CrowdPools,
    FrameStore,
    Request,
    TickQueues,
)
from sim.scene.schema import FaceSettings
from systems.idle import IdleLink

_RANK = {ACTION: 2, HINT: 1, NEUTRAL: 0}


class SynthesisSystem(esper.Processor):
    """Serve clip requests of faces that are not mid-clip, up to a budget per tick.

    A face mid-clip keeps its request until the clip ends (no pose jumps); a newer
    request of a higher rank (action > hint > return to neutral) replaces an older
    one. Clips start from the face's current graph nodes and are cached by (kind,
    label, start nodes, variant): a crowd shares ``variants`` clips per start, drawn
    with the seeded rng, and the frames are stored once. At most
    ``face.max_clips_per_tick`` new clips are synthesised per tick (cache hits are
    free); the other requests wait, in order, for the next tick.
    """

    def __init__(
        self,
        pools: CrowdPools,
        store: FrameStore,
        synth,
        queues: TickQueues,
        rng: np.random.Generator,
        face: FaceSettings,
        tracks: Sequence[FaceTrack],
        idle: IdleLink | None,
    ) -> None:
        self.pools, self.store, self.synth, self.queues = pools, store, synth, queues
        self.rng, self.face, self.tracks, self.idle = rng, face, tracks, idle
        self.regions = tuple(pools.nodes)
        self.pending: dict[int, Request] = {}
        self.cache: dict[tuple, int] = {}
        self.clips_made = 0

    def process(self, dt: float) -> None:
        pending = self.pending
        for req in self.queues.requests:
            old = pending.get(req.row)
            if old is None or _RANK[req.kind] >= _RANK[old.kind]:
                pending[req.row] = req
        self.queues.requests = []
        if not pending:
            return
        if self.store.full():
            self.compact()
        p = self.pools
        rows = np.fromiter(pending, np.int64, len(pending))
        ready = rows[p.state[rows] != PLAYING].tolist()  # in request order
        made = 0
        for row in ready:
            req = pending[row]
            start = self.current_nodes(row)
            variant = int(self.rng.integers(self.face.variants)) if self.face.variation else 0
            key = (req.kind, req.label, tuple(start.values()), variant)
            cid = self.cache.get(key)
            if cid is None:
                if made >= self.face.max_clips_per_tick:
                    continue  # over this tick's synthesis budget: wait for the next
                clip = self.make(req, start)
                cid = self.cache[key] = self.store.add(clip.frames, clip.end_nodes, clip.label)
                self.clips_made += 1
                made += 1
            del pending[row]
            self.start(row, req, cid)

    def current_nodes(self, row: int) -> dict[str, int]:
        nodes = self.idle.nodes() if self.idle is not None else self.pools.nodes
        return {r: int(nodes[r][row]) for r in self.regions}

    def start(self, row: int, req: Request, cid: int) -> None:
        p = self.pools
        p.state[row], p.kind[row], p.clip_id[row], p.cursor[row] = PLAYING, req.kind, cid, 0.0
        if req.kind != NEUTRAL:
            track = self.tracks[row]
            track.action, track.label = req.action, req.label

    def make(self, req: Request, start: dict[str, int]):
        variation = self.face.variation
        if req.kind == ACTION:
            return self.synth.clip(req.label, self.rng, start=start, variation=variation)
        if req.kind == HINT:
            return self.synth.hint(req.label, self.rng, start=start)
        return self.synth.to_neutral(start, self.rng, variation=variation)

    def compact(self) -> None:
        """Free frames of clips nobody plays; forget their cache entries."""
        p = self.pools
        live = p.clip_id[p.state == PLAYING]
        self.store.compact(live)
        keep = set(np.unique(live).tolist())
        self.cache = {k: v for k, v in self.cache.items() if v in keep}
