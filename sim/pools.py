"""Columnar per-character state of a crowd, the shared clip frame store and tick queues.

Every hot value a system touches each tick is a numpy column indexed by the
character's row; components only hold rows. Shapes: N characters, E emotions,
L landmarks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.behaviour.decay import DecayPool
from sim.behaviour.mindmap import MindMap
from sim.data.labels import LABELS

# Face states (``CrowdPools.state``).
IDLE, PLAYING, HOLDING = 0, 1, 2
# Clip kinds (``CrowdPools.kind``): what plays and what follows it.
ACTION, HINT, NEUTRAL = 0, 1, 2
#: Frames over which a clip's start blends from the face's pose (no jumps).
BLEND_FRAMES = 6.0


class CrowdPools:
    """All per-character columns of one world.

    Parameters
    ----------
    n, n_emotions, n_landmarks : sizes N, E, L.
    regions : region names (one current-node column each).
    """

    def __init__(self, n: int, n_emotions: int, n_landmarks: int, regions: tuple[str, ...]) -> None:
        e = n_emotions
        self.n = n
        self.position = np.zeros((n, 2), np.float32)  # metres
        self.radius = np.zeros(n, np.float32)  # perception radius, metres
        self.mindmap_id = np.zeros(n, np.int16)
        # mood model (eq. 2-4); decay columns (start, elapsed, curve, hints) in ``decay``
        self.mood = np.zeros((n, e), np.float32)
        self.personality = np.zeros((n, e), np.float32)
        self.context = np.zeros((n, e), np.float32)
        self.decay = DecayPool(n, e, np.float32)
        # contagion
        self.last_perceived = np.full(n, -np.inf, np.float64)
        self.hop = np.zeros(n, np.int16)  # hops of the stimulus behind the current reaction
        # face playback
        self.state = np.zeros(n, np.int8)
        self.kind = np.zeros(n, np.int8)
        self.clip_id = np.full(n, -1, np.int32)
        self.action = np.full(n, -1, np.int32)  # code of the action shown (-1: none)
        self.has_chain = np.zeros(n, bool)  # FaceTrack.chain is not empty
        self.cursor = np.zeros(n, np.float32)  # frames into the clip
        self.hold_left = np.zeros(n, np.float32)  # seconds left at the peak
        self.nodes = {r: np.zeros(n, np.int32) for r in regions}  # graph node per region
        self.pose = np.zeros((n, n_landmarks, 2), np.float32)
        # pose at a clip's start minus its first frame, faded out over BLEND_FRAMES
        self.offset = np.zeros((n, n_landmarks, 2), np.float32)

    def nbytes(self) -> int:
        """Bytes held by the columns."""
        cols = [*vars(self).values(), *vars(self.decay).values(), *self.nodes.values()]
        return sum(v.nbytes for v in cols if isinstance(v, np.ndarray))


@dataclass(slots=True)
class StoredClip:
    """A clip in the frame store: frames ``offset:offset+length``; where it ends."""

    offset: int
    length: int
    end_nodes: dict[str, int]
    label: str


class FrameStore:
    """One growing (F, L, 2) float32 array holding the frames of every live clip.

    Playback of the whole crowd is one gather ``frames[offset + cursor]``. Clips are
    registered once and may be shared by many characters. When full, ``compact``
    keeps only the clips still referenced.
    """

    def __init__(
        self,
        n_landmarks: int,
        regions: tuple[str, ...],
        capacity: int = 4096,
        max_frames: int = 1 << 16,
    ) -> None:
        self.regions = regions
        self.frames = np.zeros((capacity, n_landmarks, 2), np.float32)
        self.end = np.zeros((0, len(regions)), np.int32)  # clip id -> end node per region
        self.used = 0
        self.max_frames = max_frames
        self.clips: list[StoredClip | None] = []
        self.offsets = np.zeros(0, np.int64)  # clip id -> offset (mirrors clips)
        self.lengths = np.zeros(0, np.int32)

    def add(self, frames: np.ndarray, end_nodes: dict[str, int], label: str) -> int:
        """Store ``frames`` (T, L, 2); return the new clip id."""
        t = len(frames)
        if self.used + t > len(self.frames):
            grow = max(len(self.frames) * 2, self.used + t)
            bigger = np.zeros((grow, *self.frames.shape[1:]), np.float32)
            bigger[: self.used] = self.frames[: self.used]
            self.frames = bigger
        self.frames[self.used : self.used + t] = frames
        self.clips.append(StoredClip(self.used, t, dict(end_nodes), label))
        self.offsets = np.append(self.offsets, self.used)
        self.lengths = np.append(self.lengths, t)
        ends = np.array([[end_nodes[r] for r in self.regions]], np.int32)
        self.end = np.concatenate([self.end, ends])
        self.used += t
        return len(self.clips) - 1

    def full(self) -> bool:
        return self.used > self.max_frames

    def compact(self, live: np.ndarray) -> None:
        """Drop every clip not in ``live`` (clip ids); ids of live clips stay valid."""
        keep = np.unique(live[live >= 0]).tolist()
        keep_set = set(keep)
        for cid in range(len(self.clips)):
            if cid not in keep_set:
                self.clips[cid] = None
                self.lengths[cid] = 0
        new = np.zeros_like(self.frames)
        used = 0
        for cid in keep:
            c = self.clips[cid]
            new[used : used + c.length] = self.frames[c.offset : c.offset + c.length]
            c.offset = used
            self.offsets[cid] = used
            used += c.length
        self.frames, self.used = new, used


@dataclass(slots=True)
class Clock:
    """The world's fixed-step clock: ``time`` is the time of the tick being processed."""

    dt: float
    tick: int = 0
    time: float = 0.0


@dataclass(slots=True)
class Stimulus:
    """A stimulus to deliver this tick."""

    target: int  # row
    name: str
    source: int = -1  # row of the performer, -1 = nobody (scripted or the player)
    weights: np.ndarray | None = None  # (E,) world stimulus weights
    hop: int = 0  # 0 scripted, k = perceived through k reactions
    origin: tuple[float, float] | None = None  # where a sourceless stimulus came from


@dataclass(slots=True)
class Requests:
    """Clips to synthesise, as one batch: rows (n,), a kind, label and action codes (n,).

    Label codes index ``sim.data.labels.LABELS``; action codes index the world's
    action table (``World.action_names``).
    """

    rows: np.ndarray
    kind: int  # ACTION | HINT | NEUTRAL
    labels: np.ndarray
    actions: np.ndarray


@dataclass(slots=True)
class TickQueues:
    """What systems hand each other within and across ticks (a shared resource)."""

    stimuli: list[Stimulus] = field(default_factory=list)
    performed: list[tuple[int, str]] = field(default_factory=list)  # (row, action) to perceive
    requests: list[Requests] = field(default_factory=list)
    log: list[tuple] = field(default_factory=list)  # raw events.jsonl records


class ActionTable:
    """Every performing action of a scene's mind maps, by integer code.

    Parameters
    ----------
    mindmaps : mind maps in ``pools.mindmap_id`` order.
    emotions : the scene's emotions (E).
    """

    def __init__(self, mindmaps: list[MindMap], emotions: tuple[str, ...]) -> None:
        self.names: list[str] = []
        labels: list[int] = []
        self.code: list[dict[str, int]] = []
        self.representative = np.full((len(mindmaps), len(emotions)), -1, np.int32)
        for mid, mm in enumerate(mindmaps):
            codes = {}
            for name, action in mm.actions.items():
                codes[name] = len(self.names)
                self.names.append(name)
                labels.append(LABELS.index(action.label))
            self.code.append(codes)
            for emotion, name in mm.representative.items():
                if emotion in emotions and name in codes:
                    self.representative[mid, emotions.index(emotion)] = codes[name]
        self.labels = np.array(labels, np.int16)
