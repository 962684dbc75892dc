"""The native database file: one ``.npz`` holding every sequence, loaded without pickle.

Keys (format version 1):

=============  ==================  ==============================================
``format``     () <U               ``"crowdface-motiondb"``
``version``    () int64            ``FORMAT_VERSION``
``frames``     (sum T, L, 2) f4    every sequence's frames, concatenated in order
``lengths``    (N,) int64          frames per sequence
``labels``     (N,) <U             ``sim.data.labels.LABELS``
``subjects``   (N,) <U
``sources``    (N,) <U
``reversed``   (N,) bool
``meta``       () <U               JSON of the other ``MotionDB.meta`` entries
``meta.NAME``  any numeric array   array-valued meta entries (``mean_neutral``, ...)
=============  ==================  ==============================================
"""

from __future__ import annotations

import json
import zipfile
import zlib
from pathlib import Path
from typing import IO, Any

import numpy as np

from sim.data.sequence import MotionDB, Sequence
from sim.errors import DatabaseError
from sim.limits import MAX_NPZ_BYTES
from sim.yamlio import one_line

FORMAT = "crowdface-motiondb"
FORMAT_VERSION = 1
_KEYS = ("format", "version", "frames", "lengths", "labels", "subjects", "sources", "reversed")
_ARRAY_META = "meta."
_PICKLED = "it holds pickled objects, which are never loaded (not a crowdface database?)"
#: File magic numbers -> kind (``sniff``).
_MAGIC = (
    (b"PK\x03\x04", "zip"),
    (b"PK\x05\x06", "zip"),  # an empty zip archive
    (b"\x93NUMPY", "npy"),
    (b"\x80", "pickle"),  # pickle protocol 2 and later
)


def sniff(path: str | Path) -> tuple[str, bytes]:
    """What a file is by its first bytes: ``zip``, ``npy``, ``pickle`` or ``other``.

    ``np.load(allow_pickle=False)`` reports any file that is neither zip nor npy as
    pickled data; this tells a text file or an empty file apart first. Returns the kind
    and the first six bytes; raises ``OSError`` when the file cannot be read.
    """
    with open(path, "rb") as fh:
        head = fh.read(6)
    kind = next((k for magic, k in _MAGIC if head.startswith(magic)), "other")
    return kind, head


def save_npz(db: MotionDB, file: str | Path | IO[bytes]) -> None:
    """Write ``db`` to ``file`` (a path or a binary file object); not atomic by itself.

    ``meta`` entries must be JSON-able (tuples become lists) or numeric ndarrays.
    """
    json_meta: dict[str, Any] = {}
    arrays: dict[str, np.ndarray] = {}
    for key, value in db.meta.items():
        if isinstance(value, np.ndarray):
            arrays[_ARRAY_META + key] = value
        else:
            json_meta[key] = value
    try:
        meta_text = json.dumps(json_meta, default=_json_default)
    except (TypeError, ValueError) as exc:
        raise DatabaseError(f"database metadata cannot be saved: {exc}", param="npz") from None
    seqs = db.sequences
    np.savez(
        file,
        format=np.array(FORMAT),
        version=np.array(FORMAT_VERSION, dtype=np.int64),
        frames=np.concatenate([s.frames for s in seqs]).astype(np.float32, copy=False),
        lengths=np.array([s.n_frames for s in seqs], dtype=np.int64),
        labels=np.array([s.label for s in seqs], dtype=str),
        subjects=np.array([s.subject for s in seqs], dtype=str),
        sources=np.array([s.source for s in seqs], dtype=str),
        reversed=np.array([s.reversed for s in seqs], dtype=bool),
        meta=np.array(meta_text),
        **arrays,
    )


def load_npz(path: str | Path) -> MotionDB:
    """Read a database written by ``save_npz``.

    A folder is read as ``FOLDER/motiondb.npz`` (what ``crowdface db export`` writes).
    Anything else (not a zip, pickled objects, missing keys, another format or version,
    inconsistent lengths) is a ``DatabaseError`` naming the file.
    """
    path = Path(path).expanduser()
    if path.is_dir():
        path = path / "motiondb.npz"
    where = str(path)
    if not path.is_file():
        raise DatabaseError("npz database not found", where)
    try:
        kind, head = sniff(path)
    except OSError as exc:
        raise DatabaseError(f"cannot read the npz database: {exc.strerror}", where) from None
    if kind == "pickle":
        raise DatabaseError(f"unreadable npz database: {_PICKLED}", where)
    if kind == "other":
        found = "an empty file" if not head else f"starts with {head!r}"
        raise DatabaseError(f"not an npz archive ({found})", where)
    try:
        npz = np.load(path, allow_pickle=False)
        if not isinstance(npz, np.lib.npyio.NpzFile):
            raise DatabaseError("not an npz archive (a single .npy array?)", where)
        with npz:
            missing = [k for k in _KEYS if k not in npz.files]
            if missing:
                raise DatabaseError(
                    f"not a crowdface database: missing key(s) {', '.join(missing)}", where
                )
            _check_sizes(npz.zip, where)
            data = {k: npz[k] for k in npz.files}
    except DatabaseError:
        raise
    except ValueError as exc:  # allow_pickle=False refusing object arrays, bad headers
        why = _PICKLED if "pickle" in str(exc) else one_line(exc)
        raise DatabaseError(f"unreadable npz database: {why}", where) from None
    except (OSError, EOFError, zipfile.BadZipFile, KeyError, zlib.error) as exc:
        raise DatabaseError(f"damaged or unreadable npz database: {one_line(exc)}", where) from None
    except MemoryError:
        raise DatabaseError("an array of the npz database does not fit in memory", where) from None
    try:
        return _from_arrays(data, where)
    except DatabaseError:
        raise
    except (TypeError, ValueError, IndexError, OverflowError) as exc:  # odd dtypes, shapes
        raise DatabaseError(f"damaged npz database: {one_line(exc)}", where) from None


def _check_sizes(zf: zipfile.ZipFile, where: str) -> None:
    """Refuse members whose npy header claims more data than the member holds (a forged
    header would make numpy allocate it) or more than ``MAX_NPZ_BYTES`` in all."""
    total = 0
    for info in zf.infolist():
        with zf.open(info) as fh:
            fmt = np.lib.format
            read = (
                fmt.read_array_header_1_0
                if fmt.read_magic(fh)[0] == 1
                else (fmt.read_array_header_2_0)
            )
            shape, _, dtype = read(fh)
        claimed = int(np.prod(shape, dtype=object)) * dtype.itemsize
        if claimed > info.file_size:
            raise DatabaseError(
                f"damaged npz database: {info.filename} claims {claimed:,} bytes of data "
                f"but holds {info.file_size:,}",
                where,
            )
        total += claimed
    if total > MAX_NPZ_BYTES:
        raise DatabaseError(
            f"npz database holds {total / 2**30:.1f} GiB (limit {MAX_NPZ_BYTES / 2**30:g} GiB)",
            where,
        )


def _from_arrays(data: dict[str, np.ndarray], where: str) -> MotionDB:
    if str(data["format"]) != FORMAT:
        raise DatabaseError(f"expected format {FORMAT!r}, found {str(data['format'])!r}", where)
    raw_version = data["version"]
    if raw_version.shape != () or raw_version.dtype.kind not in "iu":
        raise DatabaseError(
            f"version must be one integer, found a {raw_version.dtype} array of shape "
            f"{raw_version.shape}",
            where,
        )
    version = int(raw_version)
    if version != FORMAT_VERSION:
        raise DatabaseError(
            f"database format version {version} is not supported (expected {FORMAT_VERSION})",
            where,
        )
    lengths = data["lengths"]
    n = lengths.shape[0] if lengths.ndim == 1 else -1
    if n < 1 or any(data[k].shape != (n,) for k in ("labels", "subjects", "sources", "reversed")):
        raise DatabaseError(
            "inconsistent sequence tables: lengths, labels, subjects, sources and reversed "
            f"must all be 1-D of one size, found {[data[k].shape for k in _KEYS[3:]]}",
            where,
        )
    frames = data["frames"]
    if frames.dtype.kind not in "fiu":
        raise DatabaseError(f"frames must be numeric, found dtype {frames.dtype}", where)
    if frames.ndim != 3 or (lengths < 0).any() or int(lengths.sum()) != frames.shape[0]:
        raise DatabaseError(
            f"frames {frames.shape} do not match the sequence lengths (sum {int(lengths.sum())})",
            where,
        )
    try:
        meta = json.loads(str(data["meta"])) if "meta" in data else {}
    except json.JSONDecodeError as exc:
        raise DatabaseError(f"damaged metadata: {exc}", where) from None
    if not isinstance(meta, dict):
        raise DatabaseError("damaged metadata: expected a JSON object", where)
    # JSON has no tuples; top-level sequences (image_size, ...) come back as tuples.
    meta = {k: tuple(v) if isinstance(v, list) else v for k, v in meta.items()}
    for key, value in data.items():
        if key.startswith(_ARRAY_META):
            meta[key[len(_ARRAY_META) :]] = value
    starts = np.concatenate([[0], np.cumsum(lengths)])
    sequences = []
    for i in range(n):
        try:
            seq = Sequence(
                frames[starts[i] : starts[i + 1]],
                str(data["labels"][i]),
                str(data["subjects"][i]),
                str(data["sources"][i]),
                bool(data["reversed"][i]),
            )
        except DatabaseError as exc:
            raise DatabaseError(f"sequence {i} ({exc})", where) from None
        sequences.append(seq)
    # The spec that made the saved database is kept as "origin"; "spec" is this file.
    if "spec" in meta:
        meta.setdefault("origin", meta["spec"])
    meta["spec"] = f"npz:{where}"
    return MotionDB(sequences, meta)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON-able")
