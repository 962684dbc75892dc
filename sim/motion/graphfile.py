"""The motion graph file: a plain npz archive, read with ``allow_pickle=False``.

Entries (``i`` numbers the regions in ``meta["regions"]`` order):

==========================  ============================================================
``kind``                    ``"crowdface-motion-graphs"`` (0-d str)
``format_version``          ``FORMAT_VERSION`` (0-d int64)
``meta``                    UTF-8 JSON bytes (uint8): ``params`` (``BuildParams``),
                            ``db_hash``, ``regions`` (names), ``labels``, ``n_landmarks``,
                            ``n_poses``, ``n_transitions``, ``extra`` (graphs' meta)
``neutral``                 (L, 2) float32 mean neutral face
``r{i}_landmarks``          (Lr,) int64
``r{i}_neutral``            (Lr, 2) float32
``r{i}_disp``, ``r{i}_vel``  (N, Lr, 2) float32
``r{i}_merge_count``        (N,) float32
``r{i}_labels``, ``r{i}_peak``  (N, K) bool
``r{i}_peak_len_mean/std``  (N, K) float32
``r{i}_indptr``             (N + 1,) int32 CSR row pointers
``r{i}_indices``            (E,) int32 CSR columns
``r{i}_weights``            (E,) float32 edge weights (> 0)
==========================  ============================================================

Any file that is missing, not an npz, truncated, of another format version, holding a
pickled object or inconsistent raises ``GraphFileError`` naming the file and what is
wrong (one line; the CLI exits 2).
"""

from __future__ import annotations

import json
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse

from sim.atomic import atomic_path
from sim.data.labels import LABELS
from sim.data.npzdb import sniff
from sim.errors import GraphFileError, InputError
from sim.motion.graph import BuildParams, MotionGraphs, RegionGraph

FORMAT_VERSION = 1
KIND = "crowdface-motion-graphs"
_NODE_FIELDS = ("disp", "vel", "merge_count", "labels", "peak", "peak_len_mean", "peak_len_std")
_DTYPES = {
    "disp": np.float32,
    "vel": np.float32,
    "merge_count": np.float32,
    "labels": np.bool_,
    "peak": np.bool_,
    "peak_len_mean": np.float32,
    "peak_len_std": np.float32,
}


def save_graphs(graphs: MotionGraphs, path: str | Path) -> Path:
    """Write ``graphs`` to ``path`` atomically (temp file + rename). Returns the path."""
    path = Path(path)
    meta = {
        "params": graphs.params.to_dict(),
        "db_hash": graphs.db_hash,
        "regions": list(graphs.regions),
        "labels": list(LABELS),
        "n_landmarks": int(graphs.n_landmarks),
        "n_poses": int(graphs.n_poses),
        "n_transitions": int(graphs.n_transitions),
        "extra": graphs.meta,
    }
    arrays: dict[str, np.ndarray] = {
        "kind": np.array(KIND),
        "format_version": np.array(FORMAT_VERSION, dtype=np.int64),
        "meta": np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8),
        "neutral": np.asarray(graphs.neutral, dtype=np.float32),
    }
    for i, g in enumerate(graphs.regions.values()):
        p = f"r{i}_"
        arrays[p + "landmarks"] = np.asarray(g.landmarks, dtype=np.int64)
        arrays[p + "neutral"] = np.asarray(g.neutral, dtype=np.float32)
        for name in _NODE_FIELDS:
            arrays[p + name] = np.asarray(getattr(g, name), dtype=_DTYPES[name])
        e = g.edges.tocsr()
        e.sort_indices()
        arrays[p + "indptr"] = e.indptr.astype(np.int32)
        arrays[p + "indices"] = e.indices.astype(np.int32)
        arrays[p + "weights"] = e.data.astype(np.float32)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    return path


def load_graphs(path: str | Path) -> MotionGraphs:
    """Read a graph file written by ``save_graphs``.

    Raises
    ------
    GraphFileError
        Missing, unreadable, truncated, pickled, wrong kind or version, inconsistent.
    """
    path = Path(path)
    if not path.exists():
        raise GraphFileError("no such graph file", path)
    if path.is_dir():
        raise GraphFileError("expected a graph file, found a directory", path)
    try:
        kind, head = sniff(path)
    except OSError as exc:
        raise GraphFileError(f"cannot read the graph file: {exc.strerror}", path) from None
    if kind == "pickle":
        raise GraphFileError(
            "not a graph file: it holds pickled data, which crowdface never loads", path
        )
    if kind == "other":
        found = "an empty file" if not head else f"starts with {head!r}"
        raise GraphFileError(f"not an npz graph archive ({found})", path)
    try:
        archive = np.load(path, allow_pickle=False)
    except ValueError as exc:
        if "pickle" in str(exc):
            raise GraphFileError(
                "not a graph file: it holds pickled data, which crowdface never loads", path
            ) from None
        raise GraphFileError(f"not a readable npz graph file ({exc})", path) from None
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise GraphFileError(f"not a readable npz graph file (truncated?): {exc}", path) from None
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise GraphFileError("expected an npz graph archive, found a single .npy array", path)
    with archive:
        return _read(archive, path)


class _Entries:
    """Reads archive members, turning every failure into a ``GraphFileError``."""

    def __init__(self, archive: Any, path: Path) -> None:
        self.archive = archive
        self.path = path
        self.names = set(archive.files)

    def get(self, name: str) -> np.ndarray:
        if name not in self.names:
            raise GraphFileError(f"damaged graph file: entry {name!r} is missing", self.path)
        try:
            return self.archive[name]
        except ValueError as exc:
            if "pickle" in str(exc) or "Object arrays" in str(exc):
                raise GraphFileError(
                    f"entry {name!r} holds a pickled object, which crowdface never loads",
                    self.path,
                ) from None
            raise GraphFileError(f"damaged entry {name!r}: {exc}", self.path) from None
        except (OSError, EOFError, zipfile.BadZipFile, zlib.error, KeyError) as exc:
            raise GraphFileError(f"damaged entry {name!r} (truncated?): {exc}", self.path) from None

    def array(self, name: str, dtype: Any, shape: tuple[int | None, ...]) -> np.ndarray:
        arr = self.get(name)
        if arr.ndim != len(shape) or any(
            s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
        ):
            want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
            raise GraphFileError(
                f"damaged graph file: entry {name!r} has shape {arr.shape}, expected {want}",
                self.path,
            )
        if dtype is np.bool_:
            if arr.dtype != np.bool_:
                raise GraphFileError(
                    f"damaged graph file: entry {name!r} is {arr.dtype}, expected bool",
                    self.path,
                )
            return arr
        if not np.can_cast(arr.dtype, dtype, casting="same_kind"):
            raise GraphFileError(
                f"damaged graph file: entry {name!r} is {arr.dtype}, expected {np.dtype(dtype)}",
                self.path,
            )
        return arr.astype(dtype, copy=False)


def _read(archive: Any, path: Path) -> MotionGraphs:
    """The graphs of an open archive: header, meta, the neutral face, then each region."""
    ent = _Entries(archive, path)
    _check_header(ent, path)
    meta = _read_meta(ent, path)
    n_landmarks = meta["n_landmarks"]
    neutral = ent.array("neutral", np.float32, (n_landmarks, 2))
    regions = {
        name: _read_region(ent, f"r{i}_", name, n_landmarks, path)
        for i, name in enumerate(meta["regions"])
    }
    return MotionGraphs(
        regions=regions,
        neutral=neutral,
        n_landmarks=n_landmarks,
        params=meta["params"],
        db_hash=meta["db_hash"],
        n_poses=meta["n_poses"],
        n_transitions=meta["n_transitions"],
        meta=meta["extra"],
    )


def _check_header(ent: _Entries, path: Path) -> None:
    """A crowdface graph file of this format version, or a ``GraphFileError``."""
    if "kind" not in ent.names:
        raise GraphFileError(
            f"not a crowdface motion graph file (no 'kind' entry; holds "
            f"{', '.join(sorted(ent.names)[:5]) or 'nothing'})",
            path,
        )
    kind = ent.get("kind")
    if kind.dtype.kind != "U" or kind.shape != () or str(kind) != KIND:
        raise GraphFileError(f"not a crowdface motion graph file (kind {kind!r})", path)
    version = ent.get("format_version")
    if version.shape != () or version.dtype.kind not in "iu":
        raise GraphFileError(f"damaged graph file: format_version is {version!r}", path)
    v = int(version)
    if v < FORMAT_VERSION:
        raise GraphFileError(
            f"graph file format version {v} is older than this crowdface reads "
            f"({FORMAT_VERSION}); rebuild it with `crowdface graph build`",
            path,
        )
    if v > FORMAT_VERSION:
        raise GraphFileError(
            f"graph file format version {v} is newer than this crowdface reads "
            f"({FORMAT_VERSION}); upgrade crowdface",
            path,
        )


def _read_meta(ent: _Entries, path: Path) -> dict[str, Any]:
    """The JSON meta entry, typed: regions, n_landmarks, params, db_hash, counts, extra."""
    raw = ent.get("meta")
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise GraphFileError(f"damaged graph file: meta is {raw.dtype}{raw.shape}", path)
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"))
        out = {
            "regions": [str(n) for n in meta["regions"]],
            "labels": [str(n) for n in meta["labels"]],
            "n_landmarks": int(meta["n_landmarks"]),
            "params": BuildParams.from_dict(dict(meta["params"])),
            "db_hash": str(meta["db_hash"]),
            "n_poses": int(meta["n_poses"]),
            "n_transitions": int(meta["n_transitions"]),
            "extra": dict(meta.get("extra") or {}),
        }
    except (ValueError, KeyError, TypeError) as exc:
        if isinstance(exc, InputError):
            raise GraphFileError(f"bad build parameters: {exc}", path) from None
        raise GraphFileError(f"damaged graph file: unreadable meta ({exc!r})", path) from None
    if out["labels"] != list(LABELS):
        raise GraphFileError(
            f"graph file labels {out['labels']} differ from this crowdface's {list(LABELS)}",
            path,
        )
    return out


def _read_region(ent: _Entries, p: str, name: str, n_landmarks: int, path: Path) -> RegionGraph:
    """Region ``name`` from the entries prefixed ``p``, every shape and edge checked."""
    k = len(LABELS)
    lm = ent.array(p + "landmarks", np.int64, (None,))
    lr = lm.size
    if lr == 0 or lm.min() < 0 or lm.max() >= n_landmarks:
        raise GraphFileError(
            f"damaged graph file: region {name!r} landmarks outside 0..{n_landmarks - 1}",
            path,
        )
    disp = ent.array(p + "disp", np.float32, (None, lr, 2))
    n = disp.shape[0]
    if n == 0:
        raise GraphFileError(f"damaged graph file: region {name!r} has no nodes", path)
    shapes = {
        "vel": (n, lr, 2),
        "merge_count": (n,),
        "labels": (n, k),
        "peak": (n, k),
        "peak_len_mean": (n, k),
        "peak_len_std": (n, k),
    }
    node = {f: ent.array(p + f, _DTYPES[f], s) for f, s in shapes.items()}
    indptr = ent.array(p + "indptr", np.int32, (n + 1,))
    indices = ent.array(p + "indices", np.int32, (None,))
    weights = ent.array(p + "weights", np.float32, (indices.size,))
    if (
        indptr[0] != 0
        or indptr[-1] != indices.size
        or np.any(np.diff(indptr) < 0)
        or (indices.size and (indices.min() < 0 or indices.max() >= n))
    ):
        raise GraphFileError(f"damaged graph file: region {name!r} edges are invalid", path)
    if not (np.all(np.isfinite(weights)) and np.all(weights > 0)):
        raise GraphFileError(
            f"damaged graph file: region {name!r} has non-positive edge weights", path
        )
    return RegionGraph(
        name=name,
        landmarks=lm,
        neutral=ent.array(p + "neutral", np.float32, (lr, 2)),
        disp=disp,
        edges=scipy.sparse.csr_matrix((weights, indices, indptr), shape=(n, n)),
        **node,
    )
