"""The data model of a motion database: ``Sequence`` and ``MotionDB``."""

from __future__ import annotations

import hashlib
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim.data.labels import LABELS
from sim.errors import DatabaseError

N_LANDMARKS = 68


@dataclass(slots=True)
class Sequence:
    """One labelled landmark sequence, neutral (frame 0) to peak (last frame).

    Parameters
    ----------
    frames : ndarray, shape (T, L, 2), float32
        Landmarks in image pixels, y down, iBUG layout (L = 68 unless reduced).
    label : str
        One of ``sim.data.labels.LABELS``.
    subject : str
        Subject id (e.g. ``S005``).
    source : str
        Where it came from (file path, ``builtin:...``).
    reversed : bool
        True for the peak-to-neutral copies that preparation appends.
    """

    frames: np.ndarray
    label: str
    subject: str
    source: str
    reversed: bool = False

    def __post_init__(self) -> None:
        self.frames = np.asarray(self.frames, dtype=np.float32)
        validate_frames(self.frames, self.source)
        if self.label not in LABELS:
            raise DatabaseError(
                f"unknown label {self.label!r} (expected one of {', '.join(LABELS)})",
                self.source,
            )

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])


def validate_frames(frames: np.ndarray, where: str, n_landmarks: int | None = None) -> None:
    """Raise ``DatabaseError`` unless ``frames`` is a finite (T >= 2, L, 2) array."""
    if frames.ndim != 3 or frames.shape[2] != 2:
        raise DatabaseError(
            f"expected landmark frames of shape (T, L, 2), got {frames.shape}", where
        )
    if n_landmarks is not None and frames.shape[1] != n_landmarks:
        raise DatabaseError(
            f"expected {n_landmarks} landmarks per frame, got {frames.shape[1]}", where
        )
    if frames.shape[0] < 2:
        raise DatabaseError(f"expected at least 2 frames, got {frames.shape[0]}", where)
    if not np.isfinite(frames).all():
        t, l, _ = np.argwhere(~np.isfinite(frames))[0]
        raise DatabaseError(f"non-finite landmark {l} in frame {t}", where)


@dataclass(slots=True)
class MotionDB:
    """A list of sequences sharing one landmark count, plus free-form metadata."""

    sequences: list[Sequence]
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.sequences:
            raise DatabaseError("the database holds no sequences", self.meta.get("spec", "db"))
        counts = {s.frames.shape[1] for s in self.sequences}
        if len(counts) != 1:
            raise DatabaseError(
                f"sequences disagree on the landmark count: {sorted(counts)}",
                self.meta.get("spec", "db"),
            )

    def __len__(self) -> int:
        return len(self.sequences)

    def __iter__(self):
        return iter(self.sequences)

    @property
    def n_landmarks(self) -> int:
        return int(self.sequences[0].frames.shape[1])

    @property
    def n_frames(self) -> int:
        return sum(s.n_frames for s in self.sequences)

    @property
    def subjects(self) -> list[str]:
        return sorted({s.subject for s in self.sequences})

    def label_counts(self) -> dict[str, int]:
        counts = Counter(s.label for s in self.sequences if not s.reversed)
        return {k: counts[k] for k in LABELS if counts[k]}

    def nbytes(self) -> int:
        """Bytes of landmark data held (the baseline for graph compression ratios)."""
        return sum(s.frames.nbytes for s in self.sequences)

    def content_hash(self) -> str:
        """SHA-256 over labels, subjects, flags and frame bytes, in order."""
        h = hashlib.sha256()
        for s in self.sequences:
            h.update(f"{s.label}|{s.subject}|{int(s.reversed)}|{s.frames.shape}".encode())
            h.update(np.ascontiguousarray(s.frames, dtype=np.float32).tobytes())
        return h.hexdigest()

    def info(self) -> dict[str, Any]:
        """Summary for ``crowdface db info`` (the JSON contract of issue 2)."""
        lengths = np.array([s.n_frames for s in self.sequences if not s.reversed])
        return {
            "sequences": int(lengths.size),
            "subjects": len(self.subjects),
            "frames": int(lengths.sum()),
            "landmarks": self.n_landmarks,
            "labels": self.label_counts(),
            "length": {
                "min": int(lengths.min()),
                "mean": round(float(lengths.mean()), 3),
                "max": int(lengths.max()),
            },
        }
