"""The Zarr store of a bake: its layout, the schedule inside it, and one face-pass task.

Layout of ``DIR.zarr`` (a Zarr v3 group; arrays carry dimension names for xarray)::

    landmarks       (tick, character, landmark, xy)  float32 | float16, chunks (ct, cn, L, 2)
    moods           (tick, character, emotion)       float32, chunks (ct, cn, E)
    head            (tick, character, pose) roll rad, log scale, tx, ty px (tracks.npz's)
    amplitude, blink (tick, character); gaze (tick, character, xy) IOD: composition inputs
    head_center     (character, xy) each face's centre (``sim.face.compose.remove_head``)
    times           (tick,)  seconds                 positions (character, xy) metres
    names, crowd    (character,) strings             emotions (emotion,) strings
    events          (event,) one JSON record per stimulus received (events.jsonl's lines)
    au_r, au_c      (tick, character, au) OpenFace AU intensities 0-5 float32, presence uint8
    arkit           (tick, character, blendshape) ARKit-52 weights 0-1 float32
                    (``--no-aus`` / ``--no-arkit`` leave them out; ``*_names`` name the columns)
    chunk_checksum  (tick chunk, character chunk) uint64: 0 = not written yet
    schedule/       what the face pass reads: clip bank, event tables, keyframes, idle
                    poses, face constants (face_mean, face_neutral, face_retarget, face_rate)
    attrs           scene, seed, crowdface version, tick_rate, chunk, dtype, digest, complete

A chunk (landmarks and curves) counts as written once its checksum (CRC of its bytes) is in
``chunk_checksum``; the checksum is stored after the chunk, and every chunk file is
written to a temporary name and renamed (Zarr's local store), so a reader can trust
any chunk whose checksum is set and matches, during a bake, after a crash and after
it. ``attrs["complete"]`` is true once every chunk is written and verified.
"""

from __future__ import annotations

import functools
import hashlib
import json
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim.bake.aus import AU_FIELDS, chunk_curves, column_names
from sim.bake.face import EVENTS, ChunkInput, face_chunk, rows_of, select_events
from sim.bake.schedule import KEYFRAME_FIELDS, LIFE_FIELDS, Looks, Schedule
from sim.errors import BakeError
from sim.motion.idle import IdleTables, column_index

FORMAT = 3  # 2: composition inputs and face constants (issue 11); 3: AU and ARKit curves
#: Elements per chunk of the event tables and their pointers (what one task reads).
EVENT_CHUNK = 16384
DTYPES = ("float32", "float16")


@dataclass(frozen=True, slots=True)
class Layout:
    """Sizes and chunking of a bake: T ticks, N characters, L landmarks, E emotions."""

    ticks: int
    chars: int
    landmarks: int
    emotions: int
    regions: int
    chunk_ticks: int
    chunk_chars: int
    dtype: str = "float32"
    aus: bool = False
    arkit: bool = False

    @property
    def curves(self) -> tuple[str, ...]:
        """The rig curve arrays of this bake (``sim.bake.aus.AU_FIELDS``)."""
        return (("au_r", "au_c") if self.aus else ()) + (("arkit",) if self.arkit else ())

    @property
    def grid(self) -> tuple[int, int]:
        """Number of (tick, character) chunks."""
        return -(-self.ticks // self.chunk_ticks), -(-self.chars // self.chunk_chars)

    def bounds(self, ti: int, ci: int) -> tuple[int, int, int, int]:
        """t0, t1, c0, c1 of chunk (ti, ci)."""
        t0, c0 = ti * self.chunk_ticks, ci * self.chunk_chars
        return (
            t0,
            min(self.ticks, t0 + self.chunk_ticks),
            c0,
            min(self.chars, c0 + self.chunk_chars),
        )

    @property
    def keyframes(self) -> int:
        return self.grid[0]


def checksum(*arrays: np.ndarray) -> int:
    """A nonzero 64-bit checksum of arrays' bytes (C order, in turn): size << 32 | CRC-32.

    CRC-32 catches torn and damaged chunks (it is what zarr's crc32c codec and zip use)
    at about three times the speed of a cryptographic hash; the size can never be 0.
    """
    crc, size = 0, 0
    for data in arrays:
        raw = np.ascontiguousarray(data).view(np.uint8).reshape(-1)
        crc, size = zlib.crc32(raw, crc), size + raw.size
    return ((size & 0xFFFFFFFF or 1) << 32) | crc


def _fast():
    """Blosc LZ4 with byte shuffle: a third of the bytes of float32 faces (held poses
    repeat) at about the cost of writing them raw; zstd takes 2.5x longer to write."""
    from zarr.codecs import BloscCodec

    return (BloscCodec(cname="lz4", clevel=5, shuffle="shuffle"),)


def create(path: Path, layout: Layout, attrs: dict[str, Any], static: dict[str, np.ndarray]):
    """Create a fresh store (overwriting ``path``) with empty output arrays."""
    import zarr

    g = zarr.open_group(str(path), mode="w", zarr_format=3)
    lo = layout
    ct, cn = lo.chunk_ticks, lo.chunk_chars
    g.create_array(
        "landmarks", shape=(lo.ticks, lo.chars, lo.landmarks, 2), chunks=(ct, cn, lo.landmarks, 2),
        dtype=lo.dtype, fill_value=np.nan, dimension_names=["tick", "character", "landmark", "xy"],
        compressors=_fast(),
    )  # fmt: skip
    g.create_array(
        "moods", shape=(lo.ticks, lo.chars, lo.emotions), chunks=(ct, cn, lo.emotions),
        dtype="float32", fill_value=np.nan, dimension_names=["tick", "character", "emotion"],
        compressors=_fast(),
    )  # fmt: skip
    inner = {(): [], (2,): ["xy"], (4,): ["pose"]}
    for name, shape in LIFE_FIELDS.items():
        g.create_array(
            name, shape=(lo.ticks, lo.chars, *shape), chunks=(ct, cn, *shape), dtype="float32",
            fill_value=np.nan, dimension_names=["tick", "character", *inner[shape]],
            compressors=_fast(),
        )  # fmt: skip
    for name in lo.curves:
        width, dt = AU_FIELDS[name]
        g.create_array(
            name, shape=(lo.ticks, lo.chars, width), chunks=(ct, cn, width), dtype=dt,
            fill_value=0, dimension_names=["tick", "character", name], compressors=_fast(),
        )  # fmt: skip
        _put(g, f"{name}_names", column_names()[name], [name])
    g.create_array(
        "chunk_checksum", shape=lo.grid, chunks=(1, 1), dtype="uint64", fill_value=0,
        dimension_names=["tick_chunk", "character_chunk"],
    )  # fmt: skip
    dims = {
        "times": ["tick"], "positions": ["character", "xy"], "names": ["character"],
        "crowd": ["character"], "emotions": ["emotion"], "head_center": ["character", "xy"],
    }  # fmt: skip
    for name, arr in static.items():
        _put(g, name, arr, dims[name])
    sg = g.create_group("schedule")
    n = lo.chars
    kf = {
        "pose": ((n, lo.landmarks, 2), "float32"), "offset": ((n, lo.landmarks, 2), "float32"),
        "cursor": ((n,), "float32"), "clip": ((n,), "int32"), "playing": ((n,), "bool"),
        "prev": ((n, lo.regions), "int32"), "cur": ((n, lo.regions), "int32"),
    }  # fmt: skip
    for name, (shape, dt) in kf.items():
        sg.create_array(
            f"kf_{name}", shape=(lo.keyframes, *shape), chunks=(1, cn, *shape[1:]), dtype=dt,
            compressors=_fast(),
        )  # fmt: skip
    g.attrs.update({**attrs, "complete": False, "digest": None})
    return g


def _put(
    g, name: str, arr: np.ndarray, dims: list[str] | None = None, chunks: tuple | None = None
) -> None:
    arr = np.asarray(arr)
    if arr.dtype.kind in "US":
        a = g.create_array(name, shape=arr.shape, dtype=str, dimension_names=dims, overwrite=True)
        if arr.size:
            a[...] = arr.astype(object)
        return
    chunks = _chunks_1m(arr) if chunks is None else chunks
    g.create_array(name, data=arr, chunks=chunks, dimension_names=dims, overwrite=True)


def _chunks_1m(arr: np.ndarray) -> tuple[int, ...]:
    """Chunks of about 1M elements along the first axis (event tables, clip bank)."""
    if arr.ndim == 0:
        return ()
    inner = int(np.prod(arr.shape[1:])) or 1
    return (max(1, min(len(arr), (1 << 20) // inner)), *arr.shape[1:])


class StoreSink:
    """Behaviour-pass sink: writes moods, composition inputs and keyframes into the store
    (when ``write``) and hashes everything the face pass depends on into ``digest``."""

    def __init__(self, group, layout: Layout, write: bool) -> None:
        self.g, self.layout, self.write = group, layout, write
        self.hash = hashlib.blake2b(digest_size=16)
        self.buffers: dict[str, list[np.ndarray]] = {}
        self.starts: dict[str, int] = {}

    def keyframe(self, index: int, columns: dict[str, np.ndarray]) -> None:
        if index >= self.layout.keyframes:
            return  # the state after the last tick: no chunk starts there
        for name in KEYFRAME_FIELDS:
            self.hash.update(np.ascontiguousarray(columns[name]).view(np.uint8).reshape(-1))
            if self.write:
                self.g["schedule"][f"kf_{name}"][index] = columns[name]

    def mood(self, tick: int, mood: np.ndarray) -> None:
        self._append("moods", tick, mood)

    def life(self, tick: int, columns: dict[str, np.ndarray]) -> None:
        for name in LIFE_FIELDS:
            self._append(name, tick, columns[name])

    def _append(self, name: str, tick: int, values: np.ndarray) -> None:
        """Buffer one tick of a (tick, character, ...) array; write a chunk of ticks at once."""
        buf = self.buffers.setdefault(name, [])
        buf.append(np.array(values, np.float32))
        if len(buf) == self.layout.chunk_ticks or tick == self.layout.ticks - 1:
            block = np.stack(buf)
            self.hash.update(name.encode())
            self.hash.update(block.view(np.uint8).reshape(-1))
            start = self.starts.get(name, 0)
            if self.write:
                self.g[name][start : start + len(block)] = block
            self.starts[name] = start + len(block)
            self.buffers[name] = []

    def finish(self, schedule: Schedule, events: list[str]) -> str:
        """Hash the schedule's tables and the event log; return the bake's digest."""
        for name, arr in schedule.tables_dict().items():
            self.hash.update(name.encode())
            self.hash.update(np.ascontiguousarray(arr).view(np.uint8).reshape(-1))
        for line in events:
            self.hash.update(line.encode())
        return self.hash.hexdigest()


def write_schedule(group, schedule: Schedule, events: list[str]) -> None:
    """Save the schedule (event tables indexed by block and row) and the event log.

    Each event table is stored sorted by (tick block, row, tick), blocks being the
    keyframe intervals that are also the chunks' tick ranges, with pointers
    ``{kind}_ptr`` (blocks, N + 1): a chunk reads exactly its rows' events of its block
    (one contiguous slice), whatever the crowd's size.
    """
    sg = group["schedule"]
    k, n = schedule.keyframe_every, schedule.n_chars
    blocks = -(-schedule.n_ticks // k)
    for kind, names in EVENTS.items():
        tick, row = getattr(schedule, names[0]), getattr(schedule, names[1])
        key = (tick // k).astype(np.int64) * n + row
        order = np.lexsort((tick, key))
        for nm in names:
            col = getattr(schedule, nm)[order]
            _put(sg, nm, col, chunks=(EVENT_CHUNK, *col.shape[1:]))  # small: tasks read slices
        bounds = np.arange(blocks * n + 1, dtype=np.int64)
        ptr = np.searchsorted(key[order], bounds).astype(np.int64)
        # row r of block b starts at ptr[b, r]; ptr[b, n] == ptr[b + 1, 0]
        full = np.concatenate([ptr[:-1].reshape(blocks, n), ptr[n::n, None]], axis=1)
        _put(sg, f"{kind}_ptr", full, chunks=(1, min(n + 1, EVENT_CHUNK)))
    for name in ("clip_frames", "clip_offsets", "clip_lengths"):
        _put(sg, name, getattr(schedule, name))
    if schedule.looks is not None:
        for name, arr in schedule.looks.tables_dict().items():
            _put(sg, name, arr)
    if schedule.tables is not None:
        t = schedule.tables
        _put(sg, "idle_neutral", t.neutral)
        for r, (cols, poses) in enumerate(zip(t.cols, t.poses, strict=True)):
            idx = np.arange(cols.start, cols.stop) if isinstance(cols, slice) else cols
            _put(sg, f"idle_cols_{r}", np.asarray(idx, np.int64))
            _put(sg, f"idle_poses_{r}", poses)
    ev = np.array(events, dtype=object) if events else np.zeros(0, dtype="U1")
    a = group.create_array(
        "events", shape=(len(events),), dtype=str, dimension_names=["event"], overwrite=True
    )
    if events:
        a[...] = ev


@functools.lru_cache(maxsize=4)
def _opened(path: str, digest: str) -> dict[str, Any]:
    """A store's arrays, clip bank and idle tables, opened once per worker process and bake.

    ``digest`` names the bake: a task of another bake (or a store rebuilt under the same
    path) never reuses what was opened for this one.
    """
    import zarr

    g = zarr.open_group(path, mode="r+")
    if g.attrs.get("digest") != digest:
        raise BakeError(f"the store was replaced during the bake (digest {digest})", path)
    sg = g["schedule"]
    arrays = {name: arr for name, arr in sg.arrays()}
    tables = None
    if "idle_neutral" in arrays:
        r, cols, poses = 0, [], []
        while f"idle_cols_{r}" in arrays:
            cols.append(column_index(arrays[f"idle_cols_{r}"][:]))
            poses.append(arrays[f"idle_poses_{r}"][:])
            r += 1
        tables = IdleTables(arrays["idle_neutral"][:], tuple(cols), tuple(poses))
    looks = None
    if "face_mean" in arrays:
        rate = arrays["face_rate"][:] if "face_rate" in arrays else None
        looks = Looks(
            arrays["face_mean"][:], arrays["face_neutral"][:], arrays["face_retarget"][:], rate
        )
    return {
        "layout": layout_of(g.attrs),
        "step": float(g.attrs["step"]),
        "landmarks": g["landmarks"],
        "checksum": g["chunk_checksum"],
        "schedule": arrays,
        "bank": (arrays["clip_frames"][:], arrays["clip_offsets"][:], arrays["clip_lengths"][:]),
        "tables": tables,
        "looks": looks,
        "life": {name: g[name] for name in LIFE_FIELDS},
        "center": g["head_center"][:] if "head_center" in g else None,
        "curves": {name: g[name] for name in layout_of(g.attrs).curves},
    }


def read_chunk(opened: dict[str, Any], c0: int, c1: int, t0: int, t1: int) -> ChunkInput:
    """Everything the face pass needs for rows ``c0:c1`` and ticks ``t0:t1`` (one block)."""
    every = opened["layout"].chunk_ticks  # keyframes come every chunk of ticks
    k = t0 // every
    tk = k * every
    sg = opened["schedule"]
    kf = {name: sg[f"kf_{name}"][k, c0:c1] for name in KEYFRAME_FIELDS}
    events = {}
    for kind, names in EVENTS.items():
        # the rows' events of every keyframe block the ticks span (a chunk spans one);
        # each block's are one contiguous slice
        parts = []
        for b in range(k, (t1 - 1) // every + 1):
            ptr = sg[f"{kind}_ptr"][b, [c0, c1]]
            lo, hi = int(ptr[0]), int(ptr[1])
            parts.append({nm: sg[nm][lo:hi] for nm in names})
        cols = {nm: np.concatenate([p[nm] for p in parts]) for nm in names}
        by_tick = np.argsort(cols[names[0]], kind="stable")  # (row, tick) -> (tick, row)
        cols = {nm: v[by_tick] for nm, v in cols.items()}
        cut = cols[names[0]] < t1
        events[kind] = select_events({nm: v[cut] for nm, v in cols.items()}, kind, c0, c1)
    frames, offsets, lengths = opened["bank"]
    looks = rows_of(opened["looks"], c0, c1)
    life = None
    if looks is not None:
        life = {name: arr[t0:t1, c0:c1] for name, arr in opened["life"].items()}
    return ChunkInput(
        c0, c1, tk, t0, t1, kf, events, frames, offsets, lengths, opened["tables"],
        opened["step"], looks, life,
    )  # fmt: skip


def bake_chunk(path: str, digest: str, ti: int, ci: int) -> dict[str, Any]:
    """Face-pass task: compute, write and checksum chunk (ti, ci) of the store.

    The chunk's landmarks and, when baked, its AU and ARKit curves. A chunk already
    written with a matching checksum is kept (resume). Idempotent: a rerun (Dask
    retrying after a lost worker) writes the same bytes. The result says what each step
    cost (seconds: ``read`` the inputs, ``poses``, ``curves``, ``write``; ``cpu``: this
    process's CPU seconds, below the wall time when other work shares the core).
    """
    clock, cpu = time.perf_counter(), time.process_time()
    opened = _opened(path, digest)
    layout = opened["layout"]
    t0, t1, c0, c1 = layout.bounds(ti, ci)
    sums = opened["checksum"]
    old = int(sums[ti, ci])
    frames = (t1 - t0) * (c1 - c0)
    res: dict[str, Any] = {"chunk": (ti, ci), "frames": frames, "skipped": True}
    if old and checksum(*stored_chunk(opened, t0, t1, c0, c1)) == old:
        return res | {"checksum": old, "seconds": 0.0}
    cost: dict[str, float] = {}

    def lap(step: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        cost[step] = cost.get(step, 0.0) + now - clock
        clock = now

    inp = read_chunk(opened, c0, c1, t0, t1)
    lap("read")
    poses = face_chunk(inp)
    lap("poses")
    data = [poses.astype(layout.dtype, copy=False)]
    if layout.curves:
        center, neutral = opened["center"][c0:c1], opened["looks"].neutral[c0:c1]
        curves = chunk_curves(poses, inp.life["head"], center, neutral)
        data += [curves[name] for name in layout.curves]
        lap("curves")
    opened["landmarks"][t0:t1, c0:c1] = data[0]
    for name, values in zip(layout.curves, data[1:], strict=True):
        opened["curves"][name][t0:t1, c0:c1] = values
    total = checksum(*data)
    sums[ti, ci] = total  # last: the chunk counts as written from here
    lap("write")
    cost["seconds"] = sum(cost.values())
    cost["cpu"] = time.process_time() - cpu
    return res | {"skipped": False, "checksum": total, **cost}


def stored_chunk(opened: dict[str, Any], t0: int, t1: int, c0: int, c1: int) -> list[np.ndarray]:
    """A chunk's arrays as stored, in checksum order (landmarks, then the curves)."""
    out = [opened["landmarks"][t0:t1, c0:c1]]
    return out + [opened["curves"][name][t0:t1, c0:c1] for name in opened["layout"].curves]


def layout_of(attrs) -> Layout:
    lo = attrs["layout"]
    return Layout(**lo)


def verified(group) -> np.ndarray:
    """(tick chunks, character chunks) bool: chunks whose checksum is set and matches."""
    layout = layout_of(group.attrs)
    sums = group["chunk_checksum"][:]
    arrays = {"landmarks": group["landmarks"], "curves": {n: group[n] for n in layout.curves}}
    arrays["layout"] = layout
    ok = np.zeros(layout.grid, bool)
    for ti, ci in zip(*np.nonzero(sums), strict=True):
        t0, t1, c0, c1 = layout.bounds(int(ti), int(ci))
        ok[ti, ci] = checksum(*stored_chunk(arrays, t0, t1, c0, c1)) == int(sums[ti, ci])
    return ok


def event_lines(records: list[dict]) -> list[str]:
    """events.jsonl's lines (the same JSON ``crowdface run`` writes)."""
    return [json.dumps(rec, separators=(",", ":")) for rec in records]
