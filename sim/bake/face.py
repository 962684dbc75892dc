"""The face pass of a bake: one chunk of (ticks, characters) from its schedule, pure numpy.

A chunk starts from the keyframe at or before its first tick and replays, tick by
tick and in the world's order, the events the behaviour pass recorded: clip starts
(the blend offset from the pose of the tick before), idle hops and idle writes
(``IdleTables.hop`` and ``blend``), then clip playback (``play_clips``, with each face's
rate), and composes each tick's faces (``sim.face.compose.compose``: identity, retarget,
amplitude, blink, gaze, head) from the recorded inputs. These are the functions the
world itself runs, so the poses are the world's, bit for bit, whatever the chunk's
shape. No state is shared between chunks.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from sim.bake.schedule import Looks
from sim.face.compose import compose
from sim.face.table import region_slices
from sim.motion.idle import IdleTables, blend
from sim.motion.playback import play_clips

#: Event tables of a schedule: name -> the columns they hold (tick and row first).
EVENTS = {
    "start": ("start_tick", "start_row", "start_clip", "start_cursor"),
    "idle": ("idle_tick", "idle_row", "idle_w"),
    "hop": ("hop_tick", "hop_row", "hop_prev", "hop_cur"),
}


@dataclass(slots=True)
class ChunkInput:
    """What one face-pass chunk reads: rows ``c0:c1`` (n faces), ticks ``t0:t1``.

    ``tk`` is the keyframe's tick (<= t0) the replay starts from; ``keyframe`` its
    columns for the n faces (``sim.bake.schedule.KEYFRAME_FIELDS``); ``events`` maps
    each ``EVENTS`` kind to its columns for ticks ``tk:t1`` and these rows (rows local).
    ``looks`` holds the composition constants of these rows (None: poses as played);
    ``life`` the per-tick composition inputs (``LIFE_FIELDS``) of ticks ``t0:t1``, these rows.
    """

    c0: int
    c1: int
    tk: int
    t0: int
    t1: int
    keyframe: Mapping[str, np.ndarray]
    events: Mapping[str, tuple[np.ndarray, ...]]
    clip_frames: np.ndarray
    clip_offsets: np.ndarray
    clip_lengths: np.ndarray
    tables: IdleTables | None
    step: float
    looks: Looks | None = None
    life: Mapping[str, np.ndarray] | None = None


def rows_of(looks: Looks | None, c0: int, c1: int) -> Looks | None:
    """The composition constants of rows ``c0:c1``."""
    if looks is None:
        return None
    rate = None if looks.rate is None else looks.rate[c0:c1]
    return Looks(looks.mean, looks.neutral[c0:c1], looks.retarget[c0:c1], rate)


def select_events(
    columns: Mapping[str, np.ndarray], kind: str, c0: int, c1: int
) -> tuple[np.ndarray, ...]:
    """One event kind's columns (already cut to a tick range) for rows ``c0:c1``, rows local."""
    names = EVENTS[kind]
    row = columns[names[1]]
    keep = (row >= c0) & (row < c1)
    out = [columns[nm][keep] for nm in names]
    out[1] = out[1] - c0
    return tuple(out)


def face_chunk(inp: ChunkInput) -> np.ndarray:
    """Poses (t1 - t0, n, L, 2) float32 of the chunk's faces at its ticks."""
    kf = inp.keyframe
    pose = np.array(kf["pose"], np.float32)
    offset = np.array(kf["offset"], np.float32)
    cursor = np.array(kf["cursor"], np.float32)
    clip = np.array(kf["clip"], np.int32)
    playing = np.array(kf["playing"], bool)
    prev = np.ascontiguousarray(np.asarray(kf["prev"]).T.astype(np.int64))  # (R, n)
    cur = np.ascontiguousarray(np.asarray(kf["cur"]).T.astype(np.int64))
    n = len(pose)
    flat = pose.reshape(n, -1)
    out = np.empty((inp.t1 - inp.t0, *pose.shape), np.float32)
    ticks = np.arange(inp.tk, inp.t1 + 1)
    bounds = {k: np.searchsorted(inp.events[k][0], ticks) for k in EVENTS}
    _, st_row, st_clip, st_cursor = inp.events["start"]
    _, id_row, id_w = inp.events["idle"]
    _, hop_row, hop_prev, hop_cur = inp.events["hop"]
    frames, offs, lens = inp.clip_frames, inp.clip_offsets, inp.clip_lengths
    looks, life = inp.looks, inp.life
    rate = None if looks is None else looks.rate
    regions = None if looks is None else region_slices(pose.shape[1])
    for i, t in enumerate(range(inp.tk, inp.t1)):
        # synthesis: clips start from the pose of the tick before
        a, b = bounds["start"][i : i + 2]
        if b > a:
            rows, cid = st_row[a:b], st_clip[a:b]
            offset[rows] = pose[rows] - frames[offs[cid]]
            cursor[rows], clip[rows], playing[rows] = st_cursor[a:b], cid, True
        # idle: hops (re-anchoring included), then the faces it rewrote
        a, b = bounds["hop"][i : i + 2]
        if b > a:
            rows = hop_row[a:b]
            prev[:, rows], cur[:, rows] = hop_prev[a:b].T, hop_cur[a:b].T
        a, b = bounds["idle"][i : i + 2]
        if b > a:
            rows = id_row[a:b]
            base, delta = inp.tables.hop(prev[:, rows], cur[:, rows])
            flat[rows] = blend(base, delta, id_w[a:b])
        # playback
        rows = np.flatnonzero(playing)
        if rows.size:
            shown, done = play_clips(frames, offs, lens, clip, cursor, offset, rows, inp.step, rate)
            pose[rows] = shown
            playing[rows[done]] = False
        if t >= inp.t0:
            j = t - inp.t0
            if looks is None:
                out[j] = pose
            else:  # the world's compose_table, on the recorded inputs
                compose(
                    looks.neutral, looks.retarget, regions, pose - looks.mean,
                    life["amplitude"][j], life["blink"][j], life["gaze"][j], life["head"][j],
                    out=out[j],
                )  # fmt: skip
    return out
