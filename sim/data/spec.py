"""Database SPEC strings -> ``MotionDB``.

=================================  ===================================================
``builtin``                        the generated database, paper size (~70 sequences)
``builtin:ckplus``                 the generated database, CK+ size (593 sequences)
``ckplus:PATH``                    a CK+ folder (``Landmarks/``, ``Emotion/``)
``openface:ITEM[,ITEM..]``         OpenFace 2 / 1.x or py-feat CSV tracks
``py-feat:...``, ``pyfeat:...``    aliases of ``openface:``
``npz:PATH``                       the native file (``crowdface db export --format npz``)
=================================  ===================================================

A bare existing path is read by what it is (a CK+ folder, an ``.npz``, CSV files).

Labels of CSV tracks. Each ITEM is one of

- ``clip.csv=happiness``: a track file and its label (aliases such as ``Happy`` work);
- ``clip.csv``: a track without a label: a py-feat file is labelled by its emotion
  columns (the strongest at the last frames), any other is an error;
- ``labels.csv`` / ``labels.yaml``: a mapping file listing track files (relative to
  it) with their label and optionally their subject (CSV columns ``file,label[,subject]``;
  YAML ``clip.csv: happiness`` or ``clip.csv: {label: happiness, subject: S01}``);
- ``DIR`` (optionally ``DIR=label``): every ``*.csv`` track in the folder, labelled by
  the folder's mapping files (``*.yaml``, ``*.yml``, mapping CSVs), the given label or
  the emotion columns; files found this way that are not tracks, or stay unlabelled,
  are skipped and counted in ``meta["skipped"]``.

A label written in the SPEC beats a mapping file, which beats the emotion columns.
Subjects default to the file's stem (plus ``#face<id>`` for multi-face OpenFace files).

Recordings (``sim.data.recording``): a track without a given label that has AU
columns and at least ``RECORDING_FRAMES`` frames is a recording and is segmented into
expression episodes (shorter ones are cut clips, labelled as above); labelled clips are
cut at their apex when they return to neutral. Items ``segment.KEY=VALUE`` set the
thresholds (``sim.data.segment.SegmentOptions``: on, neutral, min_frames,
max_rotation, mode, labels as ``a/b/c``); ``segment=on``, or any ``segment.KEY``,
segments every unlabelled track (with AU columns or by landmarks); ``segment=off``
segments nothing and cuts no clip.
"""

from __future__ import annotations

import warnings
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from sim.data.ckplus import load_ckplus
from sim.data.labels import LABELS, normalise_label
from sim.data.npzdb import load_npz
from sim.data.sequence import MotionDB, Sequence
from sim.data.tracks_csv import (
    is_mapping_header,
    is_track_header,
    read_header,
    read_label_map,
    read_tracks,
)
from sim.errors import DatabaseError, DataWarning, Location

if TYPE_CHECKING:
    from sim.data.recording import Learned
    from sim.data.segment import SegmentOptions

#: SPEC kinds -> what they read (for error messages and ``--help``).
KINDS: dict[str, str] = {
    "builtin": "builtin or builtin:ckplus (generated)",
    "ckplus": "ckplus:PATH (CK+ folder)",
    "openface": "openface:PATH[,PATH..] (OpenFace / py-feat CSV; alias py-feat:)",
    "npz": "npz:PATH (native file)",
}
ALIASES: dict[str, str] = {"py-feat": "openface", "pyfeat": "openface"}
BUILTIN_SIZES: dict[str, str] = {"": "builtin", "builtin": "builtin", "ckplus": "ckplus"}
#: An unlabelled AU track this long (5 s at 30 fps) is a recording, not a cut clip.
RECORDING_FRAMES = 150
SPEC_HELP = "builtin, builtin:ckplus, ckplus:PATH, openface:PATH[,PATH..] (or py-feat:), npz:PATH"


def split_spec(spec: str) -> tuple[str, str]:
    """``"ckplus:/data/ck"`` -> ``("ckplus", "/data/ck")``; aliases resolved.

    A bare existing path gets the kind its contents show. Raises ``DatabaseError``
    listing the known kinds for anything else.
    """
    text = spec.strip()
    kind, sep, rest = text.partition(":")
    key = kind.strip().lower()
    key = ALIASES.get(key, key)
    if key in KINDS and (sep or key == "builtin"):
        return key, rest.strip()
    guessed = _guess_kind(Path(text).expanduser()) if text else None
    if guessed is not None:
        return guessed, text
    if key in KINDS:
        raise DatabaseError(f"SPEC {spec!r} names no path: write {KINDS[key].split()[0]}", None)
    raise DatabaseError(f"unknown database SPEC {spec!r}: expected one of {SPEC_HELP}", None)


def load_db(spec: str, seed: int = 0) -> MotionDB:
    """Load the motion database named by ``spec`` (see the module docstring).

    ``seed`` only matters for the generated databases (``builtin``, ``builtin:ckplus``).
    """
    kind, rest = split_spec(spec)
    if kind == "builtin":
        if rest.lower() not in BUILTIN_SIZES:
            raise DatabaseError(
                f"unknown built-in database {spec!r} (known: builtin, builtin:ckplus)", None
            )
        from sim.data.builtin import generate  # lazy: only generated databases need it

        return generate(BUILTIN_SIZES[rest.lower()], seed)
    if not rest:
        raise DatabaseError(f"SPEC {spec!r} names no path: write {KINDS[kind].split()[0]}", None)
    if kind == "ckplus":
        return load_ckplus(rest)
    if kind == "npz":
        return load_npz(rest)
    return load_tracks(rest, spec=spec)


@dataclass(slots=True)
class _Item:
    path: Path
    label: str | None = None
    label_from: str = ""  # "spec" | "mapping" (empty: none yet)
    subject: str | None = None
    where: Location | None = None  # mapping line, for conflicts
    found: bool = False  # found by scanning a folder: skip instead of failing


def load_tracks(items: str, spec: str | None = None) -> MotionDB:
    """Load CSV tracks from the comma-separated ITEMs of an ``openface:`` SPEC."""
    collected: dict[Path, _Item] = {}
    skipped: Counter[str] = Counter()
    seg_pairs: dict[str, str] = {}
    for raw in items.split(","):
        part = raw.strip()
        if not part:
            raise DatabaseError(f"empty item in SPEC {spec or items!r}", None)
        key, eq, value = part.partition("=")
        if eq and (key.strip().lower() == "segment" or key.lower().startswith("segment.")):
            seg_pairs[key.strip().lower().removeprefix("segment").lstrip(".") or "="] = value
            continue
        name, label = part, None
        if "=" in part:  # the last "=": folder names may hold one
            name, _, label_text = part.rpartition("=")
            label = normalise_label(label_text)
            if label is None:
                raise DatabaseError(
                    f"unknown label {label_text.strip()!r} in {part!r} "
                    f"(expected one of {', '.join(LABELS)})",
                    None,
                )
        _collect(Path(name.strip()).expanduser(), label, collected, skipped)
    where = f"SPEC {spec or items!r}"
    switch = seg_pairs.pop("=", "auto").strip().lower()
    if switch not in ("auto", "on", "off"):
        raise DatabaseError(f"segment: expected auto, on or off, got {switch!r}", where)
    from sim.data.segment import SegmentOptions

    segment = None if switch == "off" else SegmentOptions.parse(seg_pairs, where)
    forced = switch == "on" or bool(seg_pairs)
    return _read_items(
        list(collected.values()), skipped, spec or f"openface:{items}", segment, forced
    )


def _collect(path: Path, label: str | None, out: dict[Path, _Item], skipped: Counter) -> None:
    if not path.exists():
        raise DatabaseError("file or folder not found", str(path))
    if path.is_dir():
        for child in sorted(path.iterdir()):
            if child.name.startswith(".") or not child.is_file():
                continue
            suffix = child.suffix.lower()
            if suffix in (".yaml", ".yml"):
                _add_mapping(child, out)
            elif suffix == ".csv":
                header = read_header(child)
                if is_mapping_header(header):
                    _add_mapping(child, out)
                elif is_track_header(header):
                    _add(out, child, label, found=True)
                else:
                    skipped["CSV files without landmark columns"] += 1
        return
    if path.suffix.lower() in (".yaml", ".yml") or is_mapping_header(read_header(path)):
        if label is not None:
            raise DatabaseError("a mapping file gives its own labels: drop '=label'", str(path))
        _add_mapping(path, out)
    else:
        _add(out, path, label)  # a non-track CSV fails on reading, naming the file


def _add(out: dict[Path, _Item], path: Path, label: str | None, found: bool = False) -> None:
    key = path.resolve()
    item = out.setdefault(key, _Item(key, found=found))
    item.found = item.found and found
    if label is not None:
        item.label, item.label_from = label, "spec"


def _add_mapping(path: Path, out: dict[Path, _Item]) -> None:
    for entry in read_label_map(path):
        item = out.setdefault(entry.path, _Item(entry.path))
        item.found = False  # listed by name: problems are errors
        if item.label_from == "mapping" and item.label != entry.label:
            raise DatabaseError(
                f"conflicting labels for {entry.path.name}: {item.label} (at {item.where}) "
                f"and {entry.label}",
                entry.where,
            )
        if item.label_from != "spec":
            item.label, item.label_from, item.where = entry.label, "mapping", entry.where
        item.subject = entry.subject or item.subject


def _read_items(
    items: list[_Item],
    skipped: Counter,
    spec: str,
    segment: SegmentOptions | None = None,
    forced: bool = False,
) -> MotionDB:
    from sim.data.recording import from_clip, from_recording

    sequences: list[Sequence] = []
    dropped: Counter[str] = Counter()
    label_sources: Counter[str] = Counter()
    warned: Counter[str] = Counter()
    notes: dict[str, dict] = {}
    for item in items:
        tracks = read_tracks(item.path)
        for track in tracks:
            dropped.update(track.dropped)
            label, source = item.label, item.label_from
            face = f"#face{track.face}" if track.face is not None else ""
            subject = (item.subject or item.path.stem) + face
            where = f"{item.path}{face}"
            has_aus = any(name.startswith("AU") for name in track.columns)
            recording = has_aus and len(track.frames) >= RECORDING_FRAMES
            if segment is not None and label is None and (recording or forced):
                got = from_recording(track, segment, where)
                _note(got, dropped, skipped, warned)
                for (frames, lab, suffix), note in zip(got.pieces, got.notes, strict=True):
                    sequences.append(Sequence(frames, lab, subject, where + suffix))
                    notes[where + suffix] = note
                    label_sources["segmentation"] += 1
                continue
            if label is None and track.emotion_label is not None:
                label, source = track.emotion_label, "emotion columns"
            if label is None:
                if item.found:
                    skipped["unlabelled tracks"] += 1
                    continue
                raise DatabaseError(
                    f"no label for this {track.tool} track: write {item.path.name}=LABEL in "
                    "the SPEC, list it in a mapping file (labels.csv / labels.yaml), or "
                    "segment it by landmarks with segment.labels=A/B/..",
                    str(item.path),
                )
            frames = track.frames
            if segment is not None:
                got = from_clip(track, label, segment, where)
                _note(got, dropped, skipped, warned)
                if not got.pieces:
                    continue
                frames = got.pieces[0][0]
                notes[where] = got.notes[0]
            sequences.append(Sequence(frames, label, subject, where))
            label_sources[source] += 1
    if not sequences:
        why = ", ".join(f"{n} {k}" for k, n in sorted(skipped.items())) or "no CSV files"
        raise DatabaseError(f"no labelled tracks found ({why})", spec)
    meta = {
        "spec": spec,
        "skipped": dict(sorted(skipped.items())),
        "dropped_rows": dict(sorted(dropped.items())),
        "label_sources": dict(sorted(label_sources.items())),
        "warnings": dict(sorted(warned.items())),
        "recording": notes,
    }
    return MotionDB(sequences, meta)


def _note(got: Learned, dropped: Counter, skipped: Counter, warned: Counter) -> None:
    """Count what a recording or clip left out; warn once per doubt (``DataWarning``)."""
    dropped.update({k: v for k, v in got.dropped.items() if v})
    skipped.update(got.skipped)
    for kind, message in got.warnings:
        warned[kind] += 1
        warnings.warn(message, DataWarning, stacklevel=2)


def _guess_kind(path: Path) -> str | None:
    if path.is_dir():
        if (path / "Landmarks").is_dir():
            return "ckplus"
        if (path / "motiondb.npz").is_file():
            return "npz"
        if any(p.suffix.lower() == ".csv" for p in path.iterdir()):
            return "openface"
        return None
    if path.is_file():
        suffix = path.suffix.lower()
        if suffix == ".npz":
            return "npz"
        if suffix in (".csv", ".yaml", ".yml"):
            return "openface"
    return None
