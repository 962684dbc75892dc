"""OpenFace 2 FeatureExtraction CSV, every column in OpenFace's order.

Columns as OpenFace 2.2's ``RecorderCSV`` writes them for a sequence (714 with 68
landmarks, 56 eye landmarks and 34 shape modes), separated by ``", "`` as OpenFace
writes them. What crowdface fills in, since it has 2D landmarks only:

- ``confidence`` 1 (0.98 for tracker input is not claimed: the frames are given),
  ``success`` 1;
- gaze: straight ahead, ``gaze_0 = gaze_1 = (0, 0, -1)``, angles 0; ``eye_lmk_x/y``:
  each eye's lid outline (6 points) resampled to OpenFace's 28 points per eye;
  ``eye_lmk_X/Y/Z`` 0 (no depth);
- ``pose_Tx, pose_Ty``: the head's shift (px), ``pose_Tz`` 0, ``pose_Rx, pose_Ry`` 0,
  ``pose_Rz``: head roll (rad); zeros where the source has no head motion;
- ``x_i, y_i``: the landmarks; ``X_i, Y_i`` the same in pixels, ``Z_i`` 0;
- ``p_scale, p_rz, p_tx, p_ty``: head scale, roll and face centre, other ``p_*`` 0;
- ``AUxx_r`` (0-5) and ``AUxx_c`` (0/1) from the AU solver (``sim.rig.aus``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.atomic import atomic_open
from sim.rig.aus import OPENFACE_AU_C, OPENFACE_AU_R, au_name
from sim.rig.take import FaceTake

N_EYE_LANDMARKS = 56  # 28 per eye
N_SHAPE_MODES = 34
SEPARATOR = ", "


def openface2_header(n_landmarks: int = 68) -> list[str]:
    """OpenFace 2's column names for a sequence, in its order."""
    cols = ["frame", "face_id", "timestamp", "confidence", "success"]
    cols += ["gaze_0_x", "gaze_0_y", "gaze_0_z", "gaze_1_x", "gaze_1_y", "gaze_1_z"]
    cols += ["gaze_angle_x", "gaze_angle_y"]
    for axis in ("x", "y", "X", "Y", "Z"):
        cols += [f"eye_lmk_{axis}_{i}" for i in range(N_EYE_LANDMARKS)]
    cols += ["pose_Tx", "pose_Ty", "pose_Tz", "pose_Rx", "pose_Ry", "pose_Rz"]
    for axis in ("x", "y", "X", "Y", "Z"):
        cols += [f"{axis}_{i}" for i in range(n_landmarks)]
    cols += ["p_scale", "p_rx", "p_ry", "p_rz", "p_tx", "p_ty"]
    cols += [f"p_{i}" for i in range(N_SHAPE_MODES)]
    cols += [f"{au_name(a)}_r" for a in OPENFACE_AU_R]
    cols += [f"{au_name(a)}_c" for a in OPENFACE_AU_C]
    return cols


def _eye_outline(frames: np.ndarray, first: int) -> np.ndarray:
    """One eye's 6-point lid outline resampled to 28 points, (T, 28, 2)."""
    ring = frames[:, first : first + 6]
    closed = np.concatenate([ring, ring[:, :1]], axis=1)  # (T, 7, 2)
    u = np.linspace(0.0, 6.0, 28, endpoint=False)
    k = np.floor(u).astype(int)
    f = (u - k)[None, :, None]
    return closed[:, k] * (1 - f) + closed[:, k + 1] * f


def openface2_table(take: FaceTake, face_id: int = 0) -> np.ndarray:
    """The take's rows, (T, 714) float64, in ``openface2_header`` order."""
    fr = np.asarray(take.frames, dtype=np.float64)
    t, n = fr.shape[:2]
    r, c = take.openface()
    eyes = np.concatenate([_eye_outline(fr, 36), _eye_outline(fr, 42)], axis=1)  # (T, 56, 2)
    zeros = np.zeros
    centre = fr.mean(axis=1)
    parts = [
        np.arange(1, t + 1)[:, None],
        np.full((t, 1), face_id),
        take.times[:, None],
        np.ones((t, 2)),  # confidence, success
        np.tile([0.0, 0.0, -1.0, 0.0, 0.0, -1.0, 0.0, 0.0], (t, 1)),  # gaze ahead
        eyes[..., 0],
        eyes[..., 1],
        zeros((t, 3 * N_EYE_LANDMARKS)),
        take.head[:, 2:4],
        zeros((t, 3)),
        take.head[:, :1],  # Tx Ty, Tz Rx Ry, Rz
        fr[..., 0],
        fr[..., 1],
        fr[..., 0],
        fr[..., 1],
        zeros((t, n)),
        take.head[:, 1:2],
        zeros((t, 2)),
        take.head[:, :1],
        centre,
        zeros((t, N_SHAPE_MODES)),
        r,
        c,
    ]
    return np.concatenate(parts, axis=1)


def write_openface2_csv(path: str | Path, take: FaceTake, face_id: int = 0) -> Path:
    """Write ``take`` as a complete OpenFace 2 CSV, atomically (the old file stays on error)."""
    header = openface2_header(take.frames.shape[1])
    table = openface2_table(take, face_id)
    fmt = ["%d", "%d", "%.3f", "%.2f", "%d"] + ["%.6f"] * 6 + ["%.3f"] * 2
    fmt += ["%.1f"] * (5 * N_EYE_LANDMARKS) + ["%.1f"] * 3 + ["%.3f"] * 3
    fmt += ["%.1f"] * (5 * take.frames.shape[1]) + ["%.3f"] * (6 + N_SHAPE_MODES)
    fmt += ["%.2f"] * len(OPENFACE_AU_R) + ["%.1f"] * len(OPENFACE_AU_C)
    path = Path(path)
    with atomic_open(path, "w", newline="") as fh:
        np.savetxt(
            fh, table, fmt=fmt, delimiter=SEPARATOR, header=SEPARATOR.join(header), comments=""
        )
    return path
