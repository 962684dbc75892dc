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
import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim.data.labels import LABELS, normalise_label
from sim.data.sequence import N_LANDMARKS
from sim.errors import DatabaseError, Location
from sim.yamlio import Fields, YMap, load_yaml

#: Rows at the end of a py-feat clip whose emotion scores decide its fallback label.
EMOTION_TAIL = 3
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

    Raises ``DatabaseError`` naming ``file:line`` (and the column) for a bad value, a
    row of the wrong width, missing landmark columns, or fewer than 2 usable frames.
    """
    path = Path(path).expanduser()
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            header = [c.strip() for c in next(reader, [])]
            cols = _columns(path, header)
            rows = []
            for row in reader:
                if not any(v.strip() for v in row):
                    continue
                if len(row) != len(header):
                    raise DatabaseError(
                        f"expected {len(header)} fields (as in the header), found {len(row)}",
                        Location(str(path), reader.line_num),
                    )
                rows.append((reader.line_num, row))
    except FileNotFoundError:
        raise DatabaseError("file not found", str(path)) from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DatabaseError(f"cannot read CSV file: {exc}", str(path)) from None
    return _tracks(path, header, cols, rows)


def _columns(path: Path, header: list[str]) -> dict[str, list[int] | int | None]:
    if not header:
        raise DatabaseError("empty CSV file (no header line)", Location(str(path), 1))
    if not is_track_header(header):
        shown = ", ".join(header[:6]) + (", ..." if len(header) > 6 else "")
        raise DatabaseError(
            "no landmark columns: expected x_0..x_67 and y_0..y_67 (OpenFace or py-feat "
            f"CSV), found columns {shown}",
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


def _tracks(path: Path, header: list[str], cols: dict, rows: list) -> list[Track]:
    xy_idx: list[int] = cols["xy"]
    emotions: dict[str, int] = cols["emotions"]
    tool = _tool(header, emotions)
    extra: dict[str, int] = cols["extra"]
    dropped: Counter[str] = Counter()
    # face -> list of (frame number, row order, score, (136,) landmarks, emotion scores,
    # file line, extra column values)
    faces: dict[str, list] = {}
    for order, (lineno, row) in enumerate(rows):
        if cols["success"] is not None:
            ok = _number(path, lineno, "success", row[cols["success"]])
            if ok == 0:
                dropped["success=0"] += 1
                continue
        values = [row[i] for i in xy_idx]
        try:
            xy = np.array([v if v.strip() else "nan" for v in values], dtype=np.float64)
        except ValueError:  # slow path: find the bad field (or parse what numpy refused)
            xy = np.array(
                [_number(path, lineno, header[i], v) for i, v in zip(xy_idx, values, strict=True)]
            )
        if np.isnan(xy).any():
            dropped["no face"] += 1
            continue
        if not np.isfinite(xy).all():
            bad = xy_idx[int(np.argmax(~np.isfinite(xy)))]
            raise DatabaseError(
                f"column {header[bad]}: landmark is not finite ({row[bad].strip()!r})",
                Location(str(path), lineno),
            )
        face = row[cols["face_id"]].strip() if cols["face_id"] is not None else ""
        frame = (
            _number(path, lineno, "frame", row[cols["frame"]])
            if cols["frame"] is not None
            else float(order)
        )
        score = (
            _number(path, lineno, "FaceScore", row[cols["score"]])
            if cols["score"] is not None
            else 0.0
        )
        emo = [_number(path, lineno, header[i], row[i]) for i in emotions.values()]
        more = [_number(path, lineno, header[i], row[i]) for i in extra.values()]
        faces.setdefault(face, []).append((frame, order, score, xy, emo, lineno, more))
    tracks = []
    for face, items in faces.items():
        if tool == "py-feat" and cols["frame"] is not None:
            items = _best_face_per_frame(items, dropped)
        items.sort(key=lambda it: (it[0], it[1]))
        if len(items) < 2:
            dropped["short face tracks"] += len(items)
            continue
        xy = np.stack([it[3] for it in items])  # (T, 136): x_0..x_67, y_0..y_67
        frames = np.stack([xy[:, :N_LANDMARKS], xy[:, N_LANDMARKS:]], axis=-1)
        scores = np.array([it[4] for it in items], dtype=np.float64).reshape(len(items), -1)
        more = np.array([it[6] for it in items], dtype=np.float64).reshape(len(items), -1)
        tracks.append(
            Track(
                frames=frames.astype(np.float32),
                path=path,
                face=face if len(faces) > 1 else None,
                tool=tool,
                emotion_label=_strongest(list(emotions), scores),
                dropped={},
                columns={name: more[:, k] for k, name in enumerate(extra)},
                lines=np.array([it[5] for it in items], dtype=np.int64),
            )
        )
    if not tracks:
        what = ", ".join(f"{n} {why}" for why, n in sorted(dropped.items())) or "none dropped"
        raise DatabaseError(f"fewer than 2 usable frames in {len(rows)} row(s) ({what})", str(path))
    tracks[0].dropped = dict(sorted(dropped.items()))  # counted once per file
    return tracks


def _best_face_per_frame(items: list, dropped: Counter) -> list:
    best: dict[float, tuple] = {}
    for it in items:
        if it[0] in best:
            dropped["extra faces"] += 1
            if it[2] <= best[it[0]][2]:
                continue
        best[it[0]] = it
    return list(best.values())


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
    doc = load_yaml(path, DatabaseError)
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
