"""The shared clip frame store: every live clip's frames in one growing array."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
        self.used = 0
        self.max_frames = max_frames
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
        t = len(frames)
        if self.used + t > len(self.frames):
            grow = max(len(self.frames) * 2, self.used + t)
            bigger = np.zeros((grow, *self.frames.shape[1:]), np.float32)
            bigger[: self.used] = self.frames[: self.used]
            self.frames = bigger
        self.frames[self.used : self.used + t] = frames
        cid = len(self.clips)
        if cid == len(self._offsets):  # double the per-clip columns
            self._offsets = np.concatenate([self._offsets, np.zeros_like(self._offsets)])
            self._lengths = np.concatenate([self._lengths, np.zeros_like(self._lengths)])
            self._end = np.concatenate([self._end, np.zeros_like(self._end)])
        ends = [end_nodes[r] for r in self.regions]  # before the clip: a missing region raises
        self._offsets[cid], self._lengths[cid], self._end[cid] = self.used, t, ends
        self.clips.append(StoredClip(self.used, t, dict(end_nodes), label))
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
        # in place, lowest offset first: a clip only ever moves down, onto frames of
        # dropped clips or its own (a fresh array of the store's size costs page faults:
        # seconds at 100k faces). Offsets grow with ids, so the layout is the id order.
        used = 0
        for cid in sorted(keep, key=lambda c: self.clips[c].offset):
            c = self.clips[cid]
            if c.offset != used:
                self.frames[used : used + c.length] = self.frames[c.offset : c.offset + c.length]
            c.offset = used
            self.offsets[cid] = used
            used += c.length
        self.used = used  # frames past ``used`` are free (never read)
