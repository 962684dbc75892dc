"""The behaviour pass's record: everything a face needs, compact, in flat numpy tables.

A bake runs the whole simulation once (``systems/bake.py`` watches it) and keeps, for
every face, only what changes its pose:

* the clip bank: every clip's frames as synthesised (clips are shared by many faces);
* clip starts: (tick, row, clip id, first cursor: negative is a reaction latency); the
  blend offset follows from the pose at the start;
* idle writes: (tick, row, blend weight) of each face idle motion rewrote;
* idle hops: (tick, row, previous and next node per region), the hop a write blends;
* keyframes every ``keyframe_every`` ticks: the recursive part of the face state
  (pose, blend offset, cursor, clip, playing flag, idle nodes), so a face-pass chunk
  starts at the nearest keyframe at or before its first tick;
* the face constants of composition (``sim.face.compose.compose``): each character's
  neutral and retarget maps, the mean face, the playback rate (time warp);
* per tick, the inputs of composition that are not a function of the recorded state
  (they depend on the mood, the action shown and the world's generator): amplitude,
  blink, gaze and head pose, (T, N) .. (T, N, 4), kept by the sink like the moods.

The face pass (``sim/bake/face.py``) replays these with the same pure functions the
world uses, so a baked face is bit-identical to ``crowdface run``'s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.motion.idle import IdleTables

#: Keyframe columns (name -> per-character shape after N), saved by ``KeyframeSink``.
KEYFRAME_FIELDS = ("pose", "offset", "cursor", "clip", "playing", "prev", "cur")


@dataclass(slots=True)
class Schedule:
    """Flat event tables of one behaviour pass (sorted by tick, then row).

    Attributes
    ----------
    n_ticks, n_chars, n_landmarks, n_regions : sizes T, N, L, R.
    step : clip frames per tick (clip fps * dt), the playback cursor's step.
    keyframe_every : K; keyframe i holds the face state before tick i * K.
    clip_frames : (F, L, 2) float32; clip_offsets (C,) int64; clip_lengths (C,) int32.
    start_tick, start_row, start_clip : (S,) int32; start_cursor (S,) float32.
    idle_tick, idle_row : (W,) int32; idle_w (W,) float32.
    hop_tick, hop_row : (H,) int32; hop_prev, hop_cur (H, R) int32.
    tables : the idle node poses, or None when the scene has no idle motion.
    looks : the composition constants (``Looks``), or None (no appearance table).
    """

    n_ticks: int
    n_chars: int
    n_landmarks: int
    n_regions: int
    step: float
    keyframe_every: int
    clip_frames: np.ndarray
    clip_offsets: np.ndarray
    clip_lengths: np.ndarray
    start_tick: np.ndarray
    start_row: np.ndarray
    start_clip: np.ndarray
    start_cursor: np.ndarray
    idle_tick: np.ndarray
    idle_row: np.ndarray
    idle_w: np.ndarray
    hop_tick: np.ndarray
    hop_row: np.ndarray
    hop_prev: np.ndarray
    hop_cur: np.ndarray
    tables: IdleTables | None = None
    looks: Looks | None = None

    def tables_dict(self) -> dict[str, np.ndarray]:
        """Every event table by name (what the store saves under ``schedule/``)."""
        return {
            name: getattr(self, name)
            for name in (
                "clip_frames",
                "clip_offsets",
                "clip_lengths",
                "start_tick",
                "start_row",
                "start_clip",
                "start_cursor",
                "idle_tick",
                "idle_row",
                "idle_w",
                "hop_tick",
                "hop_row",
                "hop_prev",
                "hop_cur",
            )
        } | ({} if self.looks is None else self.looks.tables_dict())


#: Per-tick composition inputs (name -> per-character shape after N), kept by the sinks.
LIFE_FIELDS = {"amplitude": (), "blink": (), "gaze": (2,), "head": (4,)}


@dataclass(slots=True)
class Looks:
    """What ``compose`` needs of each face beyond its pose and the per-tick inputs.

    mean (L, 2), neutral (N, L, 2), retarget (N, R, 2, 2) float32 (``AppearanceTable``);
    rate (N,) float32 playback speed, or None (no time warp). The regions follow from
    L (``sim.face.table.region_slices``).
    """

    mean: np.ndarray
    neutral: np.ndarray
    retarget: np.ndarray
    rate: np.ndarray | None

    def tables_dict(self) -> dict[str, np.ndarray]:
        out = {"face_mean": self.mean, "face_neutral": self.neutral}
        out["face_retarget"] = self.retarget
        if self.rate is not None:
            out["face_rate"] = self.rate
        return out


@dataclass(slots=True)
class ScheduleBuilder:
    """Grows a ``Schedule`` tick by tick (used by the bake's recording systems)."""

    n_chars: int
    n_landmarks: int
    n_regions: int
    step: float
    keyframe_every: int
    clips: list[np.ndarray] = field(default_factory=list)
    starts: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)
    idle: list[tuple[int, np.ndarray, np.ndarray]] = field(default_factory=list)
    hops: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)

    def build(
        self, n_ticks: int, tables: IdleTables | None, looks: Looks | None = None
    ) -> Schedule:
        lengths = np.array([len(c) for c in self.clips], np.int32)
        offsets = np.concatenate([[0], np.cumsum(lengths, dtype=np.int64)[:-1]]).astype(np.int64)
        frames = (
            np.concatenate(self.clips)
            if self.clips
            else np.zeros((0, self.n_landmarks, 2), np.float32)
        )
        st, sr, sc, sx = _flatten(self.starts, (np.int32, np.float32))
        it, ir, iw = _flatten(self.idle, (np.float32,))
        ht, hr, hp, hc = _flatten(self.hops, (np.int32, np.int32), width=self.n_regions)
        return Schedule(
            n_ticks, self.n_chars, self.n_landmarks, self.n_regions, self.step,
            self.keyframe_every, frames, offsets[: len(lengths)], lengths,
            st, sr, sc, sx, it, ir, iw, ht, hr, hp, hc, tables, looks,
        )  # fmt: skip


def _flatten(chunks: list[tuple], dtypes: tuple, width: int = 0) -> list[np.ndarray]:
    """Per-tick (tick, rows, values...) chunks -> flat (tick, row, values...) columns."""
    ticks = [np.full(len(c[1]), c[0], np.int32) for c in chunks]
    out = [_cat(ticks, np.int32, ()), _cat([c[1] for c in chunks], np.int32, ())]
    for j, dt in enumerate(dtypes):
        shape = (width,) if width else ()
        out.append(_cat([c[2 + j] for c in chunks], dt, shape))
    return out


def _cat(parts: list[np.ndarray], dtype, shape: tuple) -> np.ndarray:
    if not parts:
        return np.zeros((0, *shape), dtype)
    return np.concatenate(parts).astype(dtype, copy=False)


def keyframe_of(
    pose: np.ndarray,
    offset: np.ndarray,
    cursor: np.ndarray,
    clip: np.ndarray,
    playing: np.ndarray,
    prev: np.ndarray | None,
    cur: np.ndarray | None,
) -> dict[str, np.ndarray]:
    """The recursive face state of N faces as keyframe columns (copies).

    pose, offset (N, L, 2) float32; cursor (N,) float32; clip (N,) int32; playing (N,)
    bool; prev, cur (R, N) idle nodes or None (no idle motion).
    """
    n = len(pose)
    nodes = np.zeros((n, 0), np.int32)
    return {
        "pose": pose.astype(np.float32, copy=True),
        "offset": offset.astype(np.float32, copy=True),
        "cursor": cursor.astype(np.float32, copy=True),
        "clip": clip.astype(np.int32, copy=True),
        "playing": playing.astype(bool, copy=True),
        "prev": nodes if prev is None else np.ascontiguousarray(prev.T, np.int32),
        "cur": nodes if cur is None else np.ascontiguousarray(cur.T, np.int32),
    }
