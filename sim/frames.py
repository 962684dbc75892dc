"""The shared clip frame store: every live clip's frames in one growing array."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Frames of room past ``max_frames`` (compaction runs at the next tick's start).
GROW_SLACK = 8192

#: Room the store reserves up front, in ``max_frames`` (address space: see ``FrameStore``).
RESERVE = 4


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
        capacity: int | None = None,
        max_frames: int = 1 << 16,
    ) -> None:
        self.regions = regions
        # Room for RESERVE x max_frames up front. It costs address space, not memory:
        # the zeros come from calloc, so pages are mapped as clips first write them and
        # the store never holds more than the most it ever used. A compaction waits
        # until the store holds twice what the last one kept (``full``), and a 100k
        # crowd keeps ~93k frames: room for twice max_frames doubled the store mid-tick
        # (a 76 MB copy into fresh pages, a 252 ms tick 5 s in). Where even this room
        # is short, the store grows while it compacts (``compact``).
        if capacity is None:
            capacity = RESERVE * max_frames + GROW_SLACK
        self.frames = np.zeros((capacity, n_landmarks, 2), np.float32)
        self.used = 0
        self.max_frames = max_frames
        self.kept = 0  # frames the last compaction kept
        self.clips: list[StoredClip | None] = []
        # per clip id, with room to grow: ids are never reused, so a run makes ever
        # more of them, and growing these by one row per clip copied them every time
        self._offsets = np.zeros(64, np.int64)
        self._lengths = np.zeros(64, np.int32)
        self._end = np.zeros((64, len(regions)), np.int32)

    @property
    def offsets(self) -> np.ndarray:
        """(C,) int64 clip id -> first frame (a view: writes go to the store)."""
        return self._offsets[: len(self.clips)]

    @property
    def lengths(self) -> np.ndarray:
        """(C,) int32 clip id -> frames (0 once dropped; a view)."""
        return self._lengths[: len(self.clips)]

    @property
    def end(self) -> np.ndarray:
        """(C, R) int32 clip id -> end node per region (a view)."""
        return self._end[: len(self.clips)]

    def add(self, frames: np.ndarray, end_nodes: dict[str, int], label: str) -> int:
        """Store ``frames`` (T, L, 2); return the new clip id."""
        self.reserve(len(frames))[...] = frames
        return self.commit(len(frames), end_nodes, label)

    def reserve(self, t: int) -> np.ndarray:
        """(t, L, 2) float32 view of the next free frames, for a clip written in place
        (no temporary and no copy): ``commit`` makes it a clip; a reservation never
        committed is free again (the next one overwrites it)."""
        if self.used + t > len(self.frames):
            grow = max(len(self.frames) * 2, self.used + t)
            bigger = np.zeros((grow, *self.frames.shape[1:]), np.float32)
            bigger[: self.used] = self.frames[: self.used]
            self.frames = bigger
        return self.frames[self.used : self.used + t]

    def commit(self, t: int, end_nodes: dict[str, int], label: str) -> int:
        """Make the ``t`` frames of the last ``reserve`` a clip; return its id."""
        cid = len(self.clips)
        if cid == len(self._offsets):  # double the per-clip columns
            self._offsets = np.concatenate([self._offsets, np.zeros_like(self._offsets)])
            self._lengths = np.concatenate([self._lengths, np.zeros_like(self._lengths)])
            self._end = np.concatenate([self._end, np.zeros_like(self._end)])
        ends = [end_nodes[r] for r in self.regions]  # before the clip: a missing region raises
        self._offsets[cid], self._lengths[cid], self._end[cid] = self.used, t, ends
        self.clips.append(StoredClip(self.used, t, dict(end_nodes), label))
        self.used += t
        return cid

    def full(self) -> bool:
        """Whether it is time to compact: over ``max_frames`` and over twice what the
        last compaction kept (amortised: a crowd whose live clips alone fill the store
        would otherwise compact every tick)."""
        return self.used > max(self.max_frames, 2 * self.kept)

    def room(self, kept: int) -> int:
        """Frames the store may hold before the compaction after one that keeps
        ``kept``: up to ``full`` then one tick's clips (``GROW_SLACK``)."""
        return max(self.max_frames, 2 * kept) + GROW_SLACK

    def compact(self, live: np.ndarray) -> None:
        """Drop every clip not in ``live`` (clip ids); ids of live clips stay valid.

        Where the room until the next compaction (``room``) is more than the store
        holds, the kept clips move into a bigger store now, which they do anyway: a
        ``reserve`` that grew it mid-tick copied every frame in use into fresh pages."""
        n = len(self.clips)
        keep = np.unique(live[live >= 0])  # sorted ids
        lengths = self._lengths[:n]
        drop = lengths > 0  # clips not dropped before (every clip has frames)
        drop[keep] = False
        for cid in np.flatnonzero(drop).tolist():
            self.clips[cid] = None
        lengths[drop] = 0
        # In place, lowest offset first: a clip only ever moves down, onto frames of
        # dropped clips or its own (a fresh array of the store's size costs page faults:
        # seconds at 100k faces). Offsets grow with ids, so the layout is the id order,
        # and clips that lay side by side move as one block.
        old = self._offsets[keep]
        size = lengths[keep].astype(np.int64)
        new = np.cumsum(size) - size
        self._offsets[keep] = new
        for cid, at in zip(keep.tolist(), new.tolist(), strict=True):
            self.clips[cid].offset = at
        shift = old - new
        cut = np.flatnonzero((shift[1:] != shift[:-1]) | (old[1:] != old[:-1] + size[:-1])) + 1
        firsts = np.concatenate([[0], cut]).astype(np.int64)
        ends = np.concatenate([cut, [keep.size]]).astype(np.int64)
        self.kept = int(size.sum())
        room = self.room(self.kept)
        if room > len(self.frames):
            # zeros then the kept blocks: only their pages are written now
            bigger = np.zeros((max(2 * len(self.frames), room), *self.frames.shape[1:]), np.float32)
            for a, b in zip(firsts.tolist(), ends.tolist(), strict=True):
                if a < b:
                    at, count = int(new[a]), int(new[b - 1] + size[b - 1] - new[a])
                    src = at + int(shift[a])
                    bigger[at : at + count] = self.frames[src : src + count]
            self.frames = bigger
        else:
            for a, b in zip(firsts.tolist(), ends.tolist(), strict=True):
                if a < b and shift[a] > 0:
                    count = int(new[b - 1] + size[b - 1] - new[a])
                    self._move_down(int(new[a]), int(shift[a]), count)
        self.used = self.kept  # frames past it are free

    def _move_down(self, dst: int, shift: int, count: int) -> None:
        """Frames ``dst + shift ..`` (``count`` of them) to ``dst ..``, in pieces that do
        not overlap their source (numpy copies an overlapping source first: a temporary
        as big as the block)."""
        piece = max(shift, 256)
        f = self.frames
        for at in range(dst, dst + count, piece):
            m = min(piece, dst + count - at)
            f[at : at + m] = f[at + shift : at + shift + m]
