"""Landmark tracks from face-tracker CSV files: OpenFace 2, OpenFace 1.x and py-feat.

All three write one row per frame (per face) with columns ``x_0..x_67`` and
``y_0..y_67`` in image pixels. What differs, and what is done about it:

- OpenFace pads its header with spaces (``frame, face_id, ...``): names are stripped.
  A UTF-8 byte-order mark (CSV files saved by spreadsheet programs) is skipped.
- OpenFace marks failed frames with ``success`` = 0 (landmarks then are zeros): those
  rows are dropped. OpenFace 2 has a ``face_id`` column (several faces per file with
  FaceLandmarkVidMulti): each face becomes its own track. OpenFace 1.x has no face_id.
- py-feat leaves the landmarks empty (NaN) when it finds no face: those rows are
  dropped and counted. Several faces in one frame: the highest ``FaceScore`` is kept.
  Its emotion columns (``Happy``, ``Sad``, ``Surprise``, ...) give a fallback label:
  the emotion with the highest mean over the last ``EMOTION_TAIL`` rows.

Rows are ordered by the ``frame`` column when there is one. Label assignment (per
file, mapping files, folders) lives in ``sim.data.spec``; mapping files are read here.
"""

from __future__ import annotations

import csv
import itertools
import math
import re
import sys
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim.data.labels import LABELS, normalise_label
from sim.data.sequence import N_LANDMARKS
from sim.errors import DatabaseError, Location
from sim.limits import MAX_CSV_BYTES, MAX_CSV_ROWS, MAX_LABEL_MAP_BYTES
from sim.yamlio import Fields, YMap, load_yaml, one_line

#: Rows at the end of a py-feat clip whose emotion scores decide its fallback label.
EMOTION_TAIL = 3
#: Rows parsed together (bounded memory: only their landmarks are kept).
BLOCK_ROWS = 4096
#: Files from this size up show a progress bar on a terminal.
PROGRESS_BYTES = 64 * 2**20
X_COLUMNS = tuple(f"x_{i}" for i in range(N_LANDMARKS))
Y_COLUMNS = tuple(f"y_{i}" for i in range(N_LANDMARKS))
#: Numeric columns kept beside the landmarks (``Track.columns``): AU intensities
#: (OpenFace ``AU12_r``, py-feat ``AU12``) and head rotation (OpenFace ``pose_R*``,
#: py-feat ``Pitch/Yaw/Roll``), for segmentation and quality checks.
EXTRA_COLUMNS = re.compile(r"AU\d\d(_r)?|pose_R[xyz]|Pitch|Yaw|Roll")


@dataclass(slots=True)
class Track:
    """One face's landmark track read from a CSV file.

    Attributes
    ----------
    frames : ndarray, shape (T, 68, 2), float32
    path : the CSV file.
    face : the OpenFace ``face_id`` when the file holds several faces, else None.
    tool : ``openface2``, ``openface1``, ``py-feat`` or ``csv``.
    emotion_label : label of the strongest emotion column at the end, or None.
    dropped : rows dropped, by reason (``success=0``, ``no face``, ``extra faces``).
    columns : ``EXTRA_COLUMNS`` present in the file -> (T,) float64 values per frame.
    lines : ndarray, shape (T,), int: the 1-based file line of each frame's row.
    """

    frames: np.ndarray
    path: Path
    face: str | None
    tool: str
    emotion_label: str | None
    dropped: dict[str, int] = field(default_factory=dict)
    columns: dict[str, np.ndarray] = field(default_factory=dict)
    lines: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


@dataclass(slots=True)
class LabelEntry:
    """One line of a mapping file: a track file, its label and optional subject."""

    path: Path
    label: str
    subject: str | None
    where: Location


def read_header(path: Path) -> list[str]:
    """The stripped column names of a CSV file (``[]`` for an empty file)."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            return [c.strip() for c in next(csv.reader(fh), [])]
    except FileNotFoundError:
        raise DatabaseError("file not found", str(path)) from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DatabaseError(f"cannot read CSV file: {exc}", str(path)) from None


def is_track_header(header: list[str]) -> bool:
    return "x_0" in header and "y_0" in header


def is_mapping_header(header: list[str]) -> bool:
    lower = [c.lower() for c in header]
    return "file" in lower and "label" in lower and not is_track_header(header)


def read_tracks(path: str | Path) -> list[Track]:
    """Read an OpenFace / py-feat CSV file into one ``Track`` per face.

    The file is streamed in blocks of ``BLOCK_ROWS`` lines; only the landmarks
    (float32) and a few numbers per usable row are kept, so memory stays near 0.6 kB
    per row (a 1M-row OpenFace file reads in well under 2 GB). A block of plain numbers
    is parsed by ``np.loadtxt``; a block with empty, quoted or bad fields by the ``csv``
    module row by row (which names the line and column of a bad value). A terminal
    shows a progress bar for files over ``PROGRESS_BYTES``. At most ``MAX_CSV_BYTES``
    and ``MAX_CSV_ROWS``.

    Raises ``DatabaseError`` naming ``file:line`` (and the column) for a bad value, a
    row of the wrong width, missing landmark columns, or fewer than 2 usable frames.
    """
    path = Path(path).expanduser()
    try:
        size = path.stat().st_size
        if size > MAX_CSV_BYTES:
            raise DatabaseError(
                f"CSV file of {size / 2**30:.1f} GiB is over the limit of "
                f"{MAX_CSV_BYTES / 2**30:g} GiB",
                str(path),
            )
        with open(path, newline="", encoding="utf-8-sig") as fh, _ByteBar(size) as bar:
            lines = bar.lines(fh)
            first = next(lines, "")
            header = [c.strip() for c in next(csv.reader([first]), [])]
            cols = _columns(path, header)
            acc = _Accumulator(path, header, cols)
            lineno = 1
            while True:
                block = list(itertools.islice(lines, BLOCK_ROWS))
                if not block:
                    break
                acc.add(lineno + 1, block)
                lineno += len(block)
    except FileNotFoundError:
        raise DatabaseError("file not found", str(path)) from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DatabaseError(f"cannot read CSV file: {one_line(exc)}", str(path)) from None
    return acc.tracks(_tool(header, cols["emotions"]))


class _ByteBar:
    """A tqdm bar over the characters read, on a terminal and for big files only."""

    def __init__(self, size: int) -> None:
        self.bar = None
        if size >= PROGRESS_BYTES and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(
                total=size, unit="B", unit_scale=True, desc="csv", leave=False, file=sys.stderr
            )

    def lines(self, fh: Any) -> Iterator[str]:
        if self.bar is None:
            yield from fh
            return
        done = 0
        for i, line in enumerate(fh):
            done += len(line)
            if i % 20_000 == 0:
                self.bar.update(done)
                done = 0
            yield line

    def __enter__(self) -> _ByteBar:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.close()


class _Accumulator:
    """Usable rows of one CSV file, block by block, as compact arrays per face."""

    def __init__(self, path: Path, header: list[str], cols: dict) -> None:
        self.path, self.header, self.cols = path, header, cols
        self.rows = 0
        self.dropped: Counter[str] = Counter()
        # face -> per-block parts: xy (n, 68, 2) f4, frame (n,), order (n,), score (n,),
        # emotion scores (n, K), file lines (n,), extra column values (n, X)
        self.faces: dict[str, list[tuple[np.ndarray, ...]]] = {}
        c = cols
        self.numeric = [
            c["success"],
            c["frame"],
            c["score"],
            *c["emotions"].values(),
            *c["extra"].values(),
            *c["xy"],
        ]
        self.numeric = [i for i in self.numeric if i is not None]

    def add(self, first_line: int, lines: list[str]) -> None:
        """Rows of ``lines`` (text lines; the first is line ``first_line`` of the file)."""
        width = len(self.header) - 1
        plain = all(ln.count(",") == width for ln in lines) and not any('"' in ln for ln in lines)
        data = None
        if plain:
            try:
                data = np.loadtxt(
                    lines, delimiter=",", usecols=self.numeric, dtype=np.float64, ndmin=2
                )
            except ValueError:  # empty (py-feat no-face) or bad fields
                data = None
        if data is not None and data.shape[0] == len(lines):
            face_col = self.cols["face_id"]
            faces = (
                [ln.split(",", face_col + 1)[face_col].strip() for ln in lines]
                if face_col is not None
                else None
            )
            rows = [(first_line + k, ln) for k, ln in enumerate(lines)]
            self._ingest(rows, dict(zip(self.numeric, data.T, strict=True)), faces)
            return
        self._add_rows(first_line, lines)

    def _add_rows(self, first_line: int, lines: list[str]) -> None:
        """The careful path: ``csv`` parsing, width checks, per-field errors."""
        rows: list[tuple[int, list[str]]] = []
        for k, row in enumerate(csv.reader(lines)):
            if not any(v.strip() for v in row):
                continue
            if len(row) != len(self.header):
                raise DatabaseError(
                    f"expected {len(self.header)} fields (as in the header), found {len(row)}",
                    Location(str(self.path), first_line + k),
                )
            rows.append((first_line + k, row))
        if not rows:
            return
        data = _numbers(self.path, self.header, rows, self.numeric)
        face_col = self.cols["face_id"]
        faces = [r[face_col].strip() for _, r in rows] if face_col is not None else None
        self._ingest(rows, dict(zip(self.numeric, data.T, strict=True)), faces)

    def _ingest(self, rows: list, col: dict[int, np.ndarray], faces: list[str] | None) -> None:
        """Keep the usable rows of a parsed block (``col``: column index -> values)."""
        cols, n = self.cols, len(rows)
        first = self.rows
        self.rows += n
        if self.rows > MAX_CSV_ROWS:
            raise DatabaseError(
                f"more than {MAX_CSV_ROWS:,} data rows (the limit for one CSV file)",
                Location(str(self.path), rows[-1][0]),
            )
        keep = np.ones(n, dtype=bool)
        if cols["success"] is not None:
            failed = col[cols["success"]] == 0
            self.dropped["success=0"] += int(failed.sum())
            keep &= ~failed
        xy = np.stack([col[i] for i in cols["xy"]], axis=1)  # (n, 136)
        nan = np.isnan(xy).any(axis=1) & keep
        self.dropped["no face"] += int(nan.sum())
        keep &= ~nan
        bad = keep & ~np.isfinite(xy).all(axis=1)
        if bad.any():
            r = int(np.argmax(bad))
            c = cols["xy"][int(np.argmax(~np.isfinite(xy[r])))]
            line, row = rows[r]
            text = row if isinstance(row, list) else next(csv.reader([row]))
            raise DatabaseError(
                f"column {self.header[c]}: landmark is not finite ({text[c].strip()!r})",
                Location(str(self.path), line),
            )
        good = np.flatnonzero(keep)
        if not len(good):
            return
        order = first + good.astype(np.int64)
        frame = col[cols["frame"]][good] if cols["frame"] is not None else order.astype(float)
        score = col[cols["score"]][good] if cols["score"] is not None else np.zeros(len(good))
        emo = np.zeros((len(good), len(cols["emotions"])))
        for k, i in enumerate(cols["emotions"].values()):
            emo[:, k] = col[i][good]
        extra = np.zeros((len(good), len(cols["extra"])))
        for k, i in enumerate(cols["extra"].values()):
            extra[:, k] = col[i][good]
        lines = np.array([rows[i][0] for i in good], dtype=np.int64)
        xy = xy[good].astype(np.float32)  # x_0..x_67, y_0..y_67 -> (n, 68, 2)
        xy = np.ascontiguousarray(xy.reshape(-1, 2, N_LANDMARKS).transpose(0, 2, 1))
        if faces is None:
            self.faces.setdefault("", []).append((xy, frame, order, score, emo, lines, extra))
            return
        face_ids = np.array([faces[i] for i in good])
        for face in np.unique(face_ids):
            sel = np.flatnonzero(face_ids == face)
            part = (xy[sel], frame[sel], order[sel], score[sel], emo[sel], lines[sel], extra[sel])
            self.faces.setdefault(str(face), []).append(part)

    def tracks(self, tool: str) -> list[Track]:
        dropped = self.dropped
        tracks = []
        n_faces = len(self.faces)
        for face in sorted(self.faces, key=lambda f: int(self.faces[f][0][2][0])):  # file order
            parts = self.faces[face]
            frame, order, score, emo, lines, extra = (
                np.concatenate([p[k] for p in parts]) for k in range(1, 7)
            )
            if tool == "py-feat" and self.cols["frame"] is not None:
                # one face per frame: the highest FaceScore, the first on ties
                best = np.lexsort((order, -score, frame))
                first = np.ones(len(best), dtype=bool)
                first[1:] = frame[best][1:] != frame[best][:-1]
                dropped["extra faces"] += int((~first).sum())
                chosen = best[first]
            else:
                chosen = np.arange(len(order))
            chosen = chosen[np.lexsort((order[chosen], frame[chosen]))]
            if len(chosen) < 2:
                dropped["short face tracks"] += len(chosen)
                continue
            frames = _gather(parts, chosen)
            self.faces[face] = parts = []
            tracks.append(
                Track(
                    frames=frames,
                    path=self.path,
                    face=face if n_faces > 1 else None,
                    tool=tool,
                    emotion_label=_strongest(list(self.cols["emotions"]), emo[chosen]),
                    dropped={},
                    columns={n: extra[chosen, k] for k, n in enumerate(self.cols["extra"])},
                    lines=lines[chosen],
                )
            )
        dropped = Counter({k: v for k, v in dropped.items() if v})
        if not tracks:
            what = ", ".join(f"{n} {why}" for why, n in sorted(dropped.items())) or "none dropped"
            raise DatabaseError(
                f"fewer than 2 usable frames in {self.rows} row(s) ({what})", str(self.path)
            )
        tracks[0].dropped = dict(sorted(dropped.items()))  # counted once per file
        return tracks


def _gather(parts: list[tuple[np.ndarray, ...]], chosen: np.ndarray) -> np.ndarray:
    """Frames ``chosen`` (rows in read order) of the blocks ``parts`` as (T, 68, 2) f4.

    Rows already in read order (the usual case) are copied block by block and each block
    is freed as it is copied, so the landmarks are held about once, not twice.
    """
    if len(chosen) == sum(len(p[0]) for p in parts) and not (np.diff(chosen) < 0).any():
        frames = np.empty((len(chosen), N_LANDMARKS, 2), dtype=np.float32)
        at = 0
        while parts:
            block = parts.pop(0)[0]
            frames[at : at + len(block)] = block
            at += len(block)
        return frames
    return np.concatenate([p[0] for p in parts])[chosen]


def _numbers(
    path: Path, header: list[str], rows: list[tuple[int, list[str]]], idx: list[int]
) -> np.ndarray:
    """Columns ``idx`` of ``rows`` as float64 (n, len(idx)); empty fields are NaN."""
    if not idx:
        return np.zeros((len(rows), 0))
    try:
        text = np.array([[row[i] for i in idx] for _, row in rows])
        text = np.where(np.char.str_len(np.char.strip(text)) == 0, "nan", text)
        return text.astype(np.float64)
    except ValueError:  # slow path: find the bad field and name its line and column
        return np.array(
            [[_number(path, ln, header[i], row[i]) for i in idx] for ln, row in rows],
            dtype=np.float64,
        ).reshape(len(rows), len(idx))


def _columns(path: Path, header: list[str]) -> dict[str, list[int] | int | None]:
    if not header:
        raise DatabaseError("empty CSV file (no header line)", Location(str(path), 1))
    if not is_track_header(header):
        # column names only where they look like column names: the first line of a file
        # that is not a CSV (a key, a password file) is never echoed
        names = [c for c in header[:6] if re.fullmatch(r"[\w .-]{1,32}", c)]
        if len(names) < min(len(header), 6):
            shown = f"{len(header)} field(s) that are not column names"
        else:
            shown = "columns " + ", ".join(names) + (", ..." if len(header) > 6 else "")
        raise DatabaseError(
            "no landmark columns: expected x_0..x_67 and y_0..y_67 (OpenFace or py-feat "
            f"CSV), found {shown}",
            Location(str(path), 1),
        )
    index = {name: i for i, name in enumerate(header)}
    missing = [c for c in (*X_COLUMNS, *Y_COLUMNS) if c not in index]
    if missing:
        shown = ", ".join(missing[:6]) + (", ..." if len(missing) > 6 else "")
        raise DatabaseError(
            f"missing {len(missing)} landmark column(s): {shown} "
            f"(expected x_0..x_{N_LANDMARKS - 1} and y_0..y_{N_LANDMARKS - 1})",
            Location(str(path), 1),
        )
    emotions: dict[str, int] = {}
    for i, name in enumerate(header):  # py-feat: Anger, Disgust, ..., Happy, Sad, Neutral
        label = normalise_label(name)
        if label is not None and label not in emotions:
            emotions[label] = i
    return {
        "xy": [index[c] for c in X_COLUMNS] + [index[c] for c in Y_COLUMNS],
        "success": index.get("success"),
        "face_id": index.get("face_id"),
        "frame": index.get("frame"),
        "score": index.get("FaceScore"),
        "emotions": emotions,
        "extra": {n: i for i, n in enumerate(header) if EXTRA_COLUMNS.fullmatch(n)},
    }


def _tool(header: list[str], emotions: dict) -> str:
    if "face_id" in header:
        return "openface2"
    if "success" in header and "confidence" in header:
        return "openface1"
    if "FaceScore" in header or emotions:
        return "py-feat"
    return "csv"


def _number(path: Path, lineno: int, name: str, text: str) -> float:
    try:
        return float(text) if text.strip() else math.nan
    except ValueError:
        raise DatabaseError(
            f"column {name}: expected a number, found {text.strip()!r}",
            Location(str(path), lineno),
        ) from None


def _strongest(labels: list[str], scores: np.ndarray) -> str | None:
    """Label whose score column has the highest mean over the last EMOTION_TAIL rows."""
    if not labels:
        return None
    tail = scores[-EMOTION_TAIL:]
    counts = (~np.isnan(tail)).sum(axis=0)
    if not counts.any():
        return None
    means = np.where(counts > 0, np.nansum(tail, axis=0) / np.maximum(counts, 1), -np.inf)
    return labels[int(np.argmax(means))]


def read_label_map(path: str | Path) -> list[LabelEntry]:
    """Read a mapping file listing track files and their labels.

    CSV: a header with ``file`` and ``label`` (and optionally ``subject``) columns.
    YAML: ``clip.csv: happiness`` or ``clip.csv: {label: happiness, subject: S01}``.
    File paths are relative to the mapping file. Labels accept aliases (``Happy``).
    """
    path = Path(path).expanduser()
    if path.suffix.lower() in (".yaml", ".yml"):
        return _read_yaml_map(path)
    return _read_csv_map(path)


def _label(text: str, where: Location) -> str:
    label = normalise_label(text) if isinstance(text, str) else None
    if label is None:
        raise DatabaseError(f"unknown label {text!r} (expected one of {', '.join(LABELS)})", where)
    return label


def _entry_path(base: Path, name: str, where: Location) -> Path:
    target = (base / Path(name).expanduser()).resolve()
    if not target.is_file():
        raise DatabaseError(f"listed file not found: {name} (relative to the mapping file)", where)
    return target


def _read_csv_map(path: Path) -> list[LabelEntry]:
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            header = [c.strip().lower() for c in next(reader, [])]
            if "file" not in header or "label" not in header:
                raise DatabaseError(
                    f"a mapping CSV needs 'file' and 'label' columns, found {', '.join(header)}",
                    Location(str(path), 1),
                )
            fi, li = header.index("file"), header.index("label")
            si = header.index("subject") if "subject" in header else None
            out = []
            for row in reader:
                if not any(v.strip() for v in row):
                    continue
                where = Location(str(path), reader.line_num)
                if len(row) != len(header):
                    raise DatabaseError(
                        f"expected {len(header)} fields (as in the header), found {len(row)}",
                        where,
                    )
                subject = row[si].strip() if si is not None and row[si].strip() else None
                out.append(
                    LabelEntry(
                        _entry_path(path.parent, row[fi].strip(), where),
                        _label(row[li], where),
                        subject,
                        where,
                    )
                )
    except FileNotFoundError:
        raise DatabaseError("file not found", str(path)) from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DatabaseError(f"cannot read CSV file: {exc}", str(path)) from None
    if not out:
        raise DatabaseError("the mapping file lists no files", str(path))
    return out


def _read_yaml_map(path: Path) -> list[LabelEntry]:
    doc = load_yaml(path, DatabaseError, MAX_LABEL_MAP_BYTES)
    if not isinstance(doc, YMap) or not doc:
        raise DatabaseError(
            "expected a mapping of track files to labels (clip.csv: happiness)", str(path)
        )
    out = []
    for name, value in doc.items():
        where = doc.value_loc[name]
        if isinstance(value, dict):
            f = Fields(value, f"entry {name!r}", DatabaseError, where)
            label = _label(f.str("label"), f.value_loc("label"))
            subject = f.str("subject", None)
            f.done()
        elif isinstance(value, str):
            label, subject = _label(value, where), None
        else:
            raise DatabaseError(
                f"entry {name!r}: expected a label or {{label: ..., subject: ...}}, "
                f"got {type(value).__name__}",
                where,
            )
        target = _entry_path(path.parent, str(name), doc.key_loc[name])
        out.append(LabelEntry(target, label, subject, where))
    return out
