"""Loader for the CK+ folder layout.

::

    ROOT/Landmarks/S005/001/S005_001_00000001_landmarks.txt   68 lines "x y" (one frame)
    ROOT/Emotion/S005/001/S005_001_00000011_emotion.txt       one code, 0-7

Emotion codes are ``sim.data.labels.CKPLUS_CODES`` (0 neutral, 1 anger, 2 contempt,
3 disgust, 4 fear, 5 happy, 6 sadness, 7 surprise). CK+ labels only some sequences
(327 of 593); a sequence without an emotion file is skipped and counted in
``meta["skipped"]["unlabelled"]``. Frames are ordered by the frame number in the name.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from sim.data.labels import CKPLUS_CODES
from sim.data.sequence import N_LANDMARKS, MotionDB, Sequence
from sim.errors import DatabaseError, Location

LANDMARK_SUFFIX = "_landmarks.txt"
EMOTION_SUFFIX = "_emotion.txt"
_FRAME_NUMBER = re.compile(r"_(\d+)_landmarks\.txt$")


def read_landmark_file(path: str | Path, n_landmarks: int = N_LANDMARKS) -> np.ndarray:
    """Read one CK+ landmark file.

    Parameters
    ----------
    path : path of a ``*_landmarks.txt`` file: ``n_landmarks`` lines of ``x y``.

    Returns
    -------
    ndarray, shape (n_landmarks, 2), float64

    Raises
    ------
    DatabaseError
        Naming ``file:line`` for a line that is not two finite numbers, or the file for
        a wrong number of lines.
    """
    path = Path(path)
    text = _read_text(path)
    points: list[tuple[float, float]] = []
    last = 0
    for lineno, line in enumerate(text.splitlines(), start=1):
        tokens = line.split()
        if not tokens:
            continue
        last = lineno
        if len(points) == n_landmarks:
            raise DatabaseError(
                f"more than {n_landmarks} landmark lines (expected exactly {n_landmarks})",
                Location(str(path), lineno),
            )
        if len(tokens) != 2:
            raise DatabaseError(
                f"expected two numbers 'x y', found {len(tokens)} field(s): {line.strip()!r}",
                Location(str(path), lineno),
            )
        try:
            x, y = float(tokens[0]), float(tokens[1])
        except ValueError:
            raise DatabaseError(
                f"expected two numbers 'x y', found {line.strip()!r}", Location(str(path), lineno)
            ) from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise DatabaseError(
                f"landmark {len(points)} is not finite: {line.strip()!r}",
                Location(str(path), lineno),
            )
        points.append((x, y))
    if len(points) != n_landmarks:
        raise DatabaseError(
            f"expected {n_landmarks} landmark lines 'x y', the file has {len(points)}",
            Location(str(path), last),
        )
    return np.array(points, dtype=np.float64)


def read_emotion_file(path: str | Path) -> str:
    """Read one CK+ emotion file (a single code, e.g. ``3.0000000e+00``) -> label."""
    path = Path(path)
    text = _read_text(path)
    tokens = text.split()
    lineno = next((i for i, line in enumerate(text.splitlines(), 1) if line.strip()), 1)
    where = Location(str(path), lineno)
    if len(tokens) != 1:
        raise DatabaseError(f"expected one emotion code 0-7, found {len(tokens)} fields", where)
    try:
        value = float(tokens[0])
    except ValueError:
        raise DatabaseError(f"expected an emotion code 0-7, found {tokens[0]!r}", where) from None
    if not value.is_integer() or int(value) not in CKPLUS_CODES:
        known = ", ".join(f"{k} {v}" for k, v in CKPLUS_CODES.items())
        raise DatabaseError(f"unknown emotion code {tokens[0]!r} (known: {known})", where)
    return CKPLUS_CODES[int(value)]


def frame_number(path: Path) -> int:
    """Frame number in a CK+ landmark file name (``S005_001_00000011_landmarks.txt`` -> 11)."""
    m = _FRAME_NUMBER.search(path.name)
    if m is None:
        raise DatabaseError(
            "expected a landmark file name like S005_001_00000001_landmarks.txt", str(path)
        )
    return int(m.group(1))


def load_ckplus(root: str | Path) -> MotionDB:
    """Load a CK+ folder (``Landmarks/`` and ``Emotion/`` trees) as a ``MotionDB``.

    Subjects and sequences are read in sorted folder order; frames by frame number.
    ``meta``: ``spec``, ``path``, ``skipped`` (reason -> count: ``unlabelled``).
    """
    root = Path(root).expanduser()
    if not root.exists():
        raise DatabaseError("CK+ folder not found", str(root))
    if not root.is_dir():
        raise DatabaseError(
            "expected a CK+ folder (with Landmarks/ and Emotion/), got a file", str(root)
        )
    if root.name == "Landmarks" and not (root / "Landmarks").is_dir():
        root = root.parent  # pointed at ROOT/Landmarks itself
    landmarks = root / "Landmarks"
    if not landmarks.is_dir():
        raise DatabaseError(
            "not a CK+ folder: expected a Landmarks/ folder inside (Landmarks/S005/001/...)",
            str(root),
        )
    emotion = root / "Emotion"
    sequences: list[Sequence] = []
    unlabelled = 0
    for subject_dir in _subdirs(landmarks):
        for seq_dir in _subdirs(subject_dir):
            files = sorted(seq_dir.glob("*" + LANDMARK_SUFFIX))
            if not files:
                continue
            label = _sequence_label(emotion / subject_dir.name / seq_dir.name)
            if label is None:
                unlabelled += 1
                continue
            numbered = sorted((frame_number(f), f) for f in files)
            for (a, fa), (b, _) in zip(numbered, numbered[1:], strict=False):
                if a == b:
                    raise DatabaseError(f"two landmark files for frame {a}", str(fa))
            frames = np.stack([read_landmark_file(f) for _, f in numbered]).astype(np.float32)
            sequences.append(Sequence(frames, label, subject_dir.name, str(seq_dir)))
    skipped = {"unlabelled": unlabelled} if unlabelled else {}
    if not sequences:
        why = f" ({unlabelled} sequences have no emotion file)" if unlabelled else ""
        raise DatabaseError(f"no labelled sequences found{why}", str(root))
    return MotionDB(sequences, {"spec": f"ckplus:{root}", "path": str(root), "skipped": skipped})


def _sequence_label(emotion_dir: Path) -> str | None:
    files = sorted(emotion_dir.glob("*" + EMOTION_SUFFIX)) if emotion_dir.is_dir() else []
    if len(files) > 1:
        raise DatabaseError(
            f"expected one emotion file per sequence, found {len(files)}", str(emotion_dir)
        )
    return read_emotion_file(files[0]) if files else None


def _subdirs(path: Path) -> list[Path]:
    return sorted(p for p in path.iterdir() if p.is_dir() and not p.name.startswith("."))


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DatabaseError("file not found", str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DatabaseError(f"cannot read file: {exc}", str(path)) from None
