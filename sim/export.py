"""Writers for synthesised motion: OpenFace-style CSV, npz and JSON (all atomic).

The CSV has the leading columns of OpenFace 2 FeatureExtraction (``frame, face_id,
timestamp, confidence, success``) followed by ``x_0..x_{L-1}, y_0..y_{L-1}``: the
landmark columns OpenFace, py-feat and pandas users read by name. Frames are
numbered from 1 like OpenFace; timestamps start at 0 s.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from sim.atomic import atomic_open, atomic_path
from sim.errors import InputError
from sim.motion.clip import Clip

#: Version of the clip npz/JSON layout written here.
CLIP_FORMAT = 1
#: Suffixes ``write_clip`` knows.
CLIP_SUFFIXES = (".csv", ".npz", ".json")


def _check_frames(frames: np.ndarray, fps: float) -> np.ndarray:
    frames = np.asarray(frames, dtype=np.float32)
    if frames.ndim != 3 or frames.shape[2] != 2 or frames.shape[0] < 1:
        raise InputError(f"expected frames of shape (T, L, 2), got {frames.shape}", param="frames")
    if not np.isfinite(frames).all():
        raise InputError("frames hold non-finite landmarks", param="frames")
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a positive number, got {fps!r}", param="fps")
    return frames


def openface_header(n_landmarks: int) -> list[str]:
    """Column names of ``write_openface_csv`` for ``n_landmarks`` points."""
    xs = [f"x_{i}" for i in range(n_landmarks)]
    ys = [f"y_{i}" for i in range(n_landmarks)]
    return ["frame", "face_id", "timestamp", "confidence", "success", *xs, *ys]


def write_openface_csv(path: str | Path, frames: np.ndarray, fps: float = 30.0) -> Path:
    """Write landmark frames as an OpenFace-style CSV.

    Parameters
    ----------
    path : str or Path
        Destination; written through a temporary file and renamed on success.
    frames : ndarray, shape (T, L, 2)
        Landmarks in pixels, y down.
    fps : float
        Frame rate for the ``timestamp`` column.
    """
    frames = _check_frames(frames, fps)
    t, n, _ = frames.shape
    table = np.empty((t, 5 + 2 * n), dtype=np.float64)
    table[:, 0] = np.arange(1, t + 1)
    table[:, 1] = 0.0
    table[:, 2] = np.arange(t) / fps
    table[:, 3] = 1.0
    table[:, 4] = 1.0
    table[:, 5 : 5 + n] = frames[:, :, 0]
    table[:, 5 + n :] = frames[:, :, 1]
    fmt = ["%d", "%d", "%.4f", "%.2f", "%d"] + ["%.3f"] * (2 * n)
    path = Path(path)
    with atomic_open(path, "w", newline="") as fh:
        np.savetxt(
            fh, table, fmt=fmt, delimiter=",", header=",".join(openface_header(n)), comments=""
        )
    return path


def clip_to_dict(clip: Clip) -> dict[str, Any]:
    """A JSON-ready description of ``clip`` (frames as nested lists, 3 decimals)."""
    return {
        "format": CLIP_FORMAT,
        "label": clip.label,
        "kind": clip.kind,
        "fps": clip.fps,
        "n_frames": clip.n_frames,
        "n_landmarks": clip.n_landmarks,
        "paths": {r: [int(v) for v in p] for r, p in clip.paths.items()},
        "end_nodes": {r: int(v) for r, v in clip.end_nodes.items()},
        "frames": np.round(clip.frames.astype(np.float64), 3).tolist(),
    }


def write_clip_json(path: str | Path, clip: Clip) -> Path:
    """Write ``clip_to_dict(clip)`` as JSON, atomically."""
    _check_frames(clip.frames, clip.fps)
    path = Path(path)
    with atomic_open(path, "w") as fh:
        json.dump(clip_to_dict(clip), fh, separators=(",", ":"))
        fh.write("\n")
    return path


def write_clip_npz(path: str | Path, clip: Clip) -> Path:
    """Write ``clip`` as npz (no pickled objects; ``read_clip_npz`` reads it back).

    Keys: ``format``, ``frames (T, L, 2) float32``, ``label``, ``kind``, ``fps``,
    ``regions (R,) <U``, and per region ``path_<region>`` and ``end_<region>``.
    """
    frames = _check_frames(clip.frames, clip.fps)
    arrays: dict[str, np.ndarray] = {
        "format": np.array(CLIP_FORMAT),
        "frames": frames,
        "label": np.array(clip.label),
        "kind": np.array(clip.kind),
        "fps": np.array(float(clip.fps)),
        "regions": np.array(list(clip.paths), dtype=str),
    }
    for r, p in clip.paths.items():
        arrays[f"path_{r}"] = np.asarray(p, dtype=np.int64)
        arrays[f"end_{r}"] = np.array(int(clip.end_nodes[r]))
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return path


def read_clip_npz(path: str | Path) -> Clip:
    """Read a clip written by ``write_clip_npz``; a wrong file raises ``InputError``."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            if "format" not in z.files or int(z["format"]) != CLIP_FORMAT:
                raise InputError(f"not a crowdface clip file of format {CLIP_FORMAT}", path)
            regions = [str(r) for r in z["regions"]]
            return Clip(
                frames=z["frames"].astype(np.float32),
                paths={r: z[f"path_{r}"].astype(np.int64) for r in regions},
                end_nodes={r: int(z[f"end_{r}"]) for r in regions},
                label=str(z["label"]),
                fps=float(z["fps"]),
                kind=str(z["kind"]),
            )
    except InputError:
        raise
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(f"cannot read clip file: {exc}", path) from None


def write_clip(path: str | Path, clip: Clip) -> Path:
    """Write ``clip`` in the format its suffix names (``.csv``, ``.npz`` or ``.json``)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return write_openface_csv(path, clip.frames, clip.fps)
    if suffix == ".npz":
        return write_clip_npz(path, clip)
    if suffix == ".json":
        return write_clip_json(path, clip)
    raise InputError(
        f"unknown clip format {suffix or '(none)'!r} (expected one of {', '.join(CLIP_SUFFIXES)})",
        path,
    )
