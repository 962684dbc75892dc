"""Out-of-plane head rotation: estimated from landmarks, read from OpenFace pose
columns, and frames turned too far dropped from learning (counted)."""

from __future__ import annotations

import numpy as np
import pytest

from sim.data.faceframe import iod
from sim.data.headpose import NOSE_DEPTH, head_rotation, rotation_from_landmarks


@pytest.fixture(scope="module")
def neutral():
    from sim.data.builtin import generate

    return generate("builtin", 0).sequences[0].frames[0].astype(np.float64)


def turned(neutral: np.ndarray, yaw_deg: np.ndarray, pitch_deg: np.ndarray) -> np.ndarray:
    """(T, 68, 2) orthographic views of a face with depth (nose forward) turned in 3D."""
    centre = neutral.mean(axis=0)
    p = neutral - centre
    z = np.zeros(68)
    z[27:36] = np.linspace(0.2, 1.0, 9) * NOSE_DEPTH * iod(neutral)  # the nose sticks out
    z[30] = NOSE_DEPTH * iod(neutral)
    out = []
    for yaw, pitch in zip(np.radians(yaw_deg), np.radians(pitch_deg), strict=True):
        x = p[:, 0] * np.cos(yaw) + z * np.sin(yaw)
        zz = -p[:, 0] * np.sin(yaw) + z * np.cos(yaw)
        y = p[:, 1] * np.cos(pitch) + zz * np.sin(pitch)
        out.append(np.stack([x, y], axis=-1) + centre)
    return np.array(out)


def test_landmark_estimate_follows_a_head_turn_and_a_nod(neutral):
    angles = np.array([0, 0, 5, 10, 20, 30])  # rough beyond 30 degrees (orthographic)
    est = rotation_from_landmarks(turned(neutral, angles, 0 * angles), calm=angles == 0)
    assert np.abs(est - angles).max() <= 3.0, est
    est = rotation_from_landmarks(turned(neutral, 0 * angles, angles), calm=angles == 0)
    assert np.abs(est - angles).max() <= 3.0, est


def test_openface_pose_columns_win_over_the_estimate(neutral):
    frames = np.repeat(neutral[None], 5, axis=0)
    ry = np.radians([0.0, 0.0, 10.0, 25.0, 0.0]) + 0.1  # the camera looks slightly aside
    rot, source = head_rotation(frames, {"pose_Rx": np.zeros(5), "pose_Ry": ry})
    assert source == "pose_Rx/pose_Ry"
    np.testing.assert_allclose(rot, [0, 0, 10, 25, 0], atol=1e-9)
    assert head_rotation(frames, {"AU12_r": np.zeros(5)})[1] == "landmarks"


def test_frames_turned_out_of_plane_are_dropped_and_counted(neutral, tmp_path):
    """An OpenFace 2 recording: two smiles; during the second the head turns 35 degrees
    for 6 frames. Those frames are not learned; db info counts them."""
    import csv

    from sim.data.builtin import generate
    from sim.data.spec import load_db

    db = generate("builtin", 0)
    smile = next(s.frames.astype(np.float64) for s in db.sequences if s.label == "happiness")
    t = 200
    x = np.arange(t, dtype=np.float64)
    curve = np.clip(1 - np.abs(x - 50) / 15, 0, 1) + np.clip(1 - np.abs(x - 140) / 15, 0, 1)
    frames = smile[0] + curve[:, None, None] * (smile[-1] - smile[0])
    yaw = np.where((x >= 131) & (x < 137), 35.0, 0.0)
    au = 0.1 + 4.0 * curve  # OpenFace AUxx_r, 0-5
    path = tmp_path / "take.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "frame",
                " face_id",
                " timestamp",
                " confidence",
                " success",
                " pose_Rx",
                " pose_Ry",
                " AU06_r",
                " AU12_r",
            ]
            + [f" x_{i}" for i in range(68)]
            + [f" y_{i}" for i in range(68)]
        )
        for k in range(t):
            w.writerow(
                [k + 1, 0, k / 30, 0.98, 1, 0.0, np.radians(yaw[k]), au[k], au[k]]
                + [f"{v:.3f}" for v in frames[k, :, 0]]
                + [f"{v:.3f}" for v in frames[k, :, 1]]
            )
    out = load_db(f"openface:{path}")
    assert [s.label for s in out.sequences] == ["happiness", "happiness"]
    assert out.meta["dropped_rows"]["out-of-plane head rotation"] == 6
    first, second = (s.n_frames for s in out.sequences)
    assert second == first - 6  # same shape of episode, 6 frames fewer
    strict = load_db(f"openface:{path},segment.max_rotation=40")
    assert "out-of-plane head rotation" not in strict.meta["dropped_rows"]
