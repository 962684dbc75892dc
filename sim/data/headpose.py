"""Head rotation out of the image plane, per frame, relative to the actor's neutral.

A 2D similarity (what preparation removes) cannot undo a head turn or nod: the face
foreshortens and the nose slides over it, which a motion graph would learn as
expression. Frames turned further than a threshold are dropped from learning
(``sim.data.recording``).

Sources, best first: OpenFace's ``pose_Rx`` (pitch) and ``pose_Ry`` (yaw), radians;
else an estimate from where the nose tip (30) lies against the eye axis
(``rotation_from_landmarks``). py-feat's
``Pitch/Yaw`` columns are not used: their unit is not documented with the files.
"""

from __future__ import annotations

import numpy as np

from sim.data.faceframe import LEFT_EYE, NOSE_TIP, RIGHT_EYE

#: How far the nose tip lies in front of the eye centres, in IOD (about 35 mm of 62).
NOSE_DEPTH = 0.55


def nose_in_eye_frame(frames: np.ndarray) -> np.ndarray:
    """(T,) complex position of the nose tip from the eye midpoint, in eye-axis units.

    Dividing by the eye axis (complex) removes in-plane rotation and scale.
    """
    r = frames[:, RIGHT_EYE].mean(1)
    left = frames[:, LEFT_EYE].mean(1)
    axis = (left[:, 0] - r[:, 0]) + 1j * (left[:, 1] - r[:, 1])
    mid = (left + r) / 2
    nose = (frames[:, NOSE_TIP, 0] - mid[:, 0]) + 1j * (frames[:, NOSE_TIP, 1] - mid[:, 1])
    return nose / np.where(np.abs(axis) > 1e-9, axis, 1.0)


def rotation_from_landmarks(frames: np.ndarray, calm: np.ndarray | None = None) -> np.ndarray:
    """(T,) estimated out-of-plane rotation in degrees against the calm frames' median.

    In eye-axis units the nose tip sits at ``x0 + i y0`` on the calm face and at a depth
    ``NOSE_DEPTH`` in front of the eyes. Turning by ``yaw`` moves it sideways by
    ``NOSE_DEPTH * tan(yaw)`` (the eye axis foreshortens with it); nodding by ``pitch``
    puts it at ``y0 cos(pitch) + NOSE_DEPTH sin(pitch)``. Both are solved per frame and
    combined as ``hypot(yaw, pitch)``. Orthographic, so rough beyond ~30 degrees.
    """
    z = nose_in_eye_frame(np.asarray(frames, dtype=np.float64))
    ref = z[calm] if calm is not None and calm.any() else z
    x0, y0 = np.median(ref.real), np.median(ref.imag)
    yaw = np.arctan(np.abs(z.real - x0) / NOSE_DEPTH)
    radius, alpha = np.hypot(y0, NOSE_DEPTH), np.arctan2(NOSE_DEPTH, y0)
    pitch = np.abs(alpha - np.arccos(np.clip(z.imag / radius, -1.0, 1.0)))
    return np.degrees(np.hypot(yaw, pitch))


def head_rotation(
    frames: np.ndarray, columns: dict[str, np.ndarray], calm: np.ndarray | None = None
) -> tuple[np.ndarray, str]:
    """(T,) out-of-plane rotation in degrees and where it came from.

    Parameters
    ----------
    frames : ndarray, shape (T, 68, 2)
    columns : the track's extra columns (``Track.columns``)
    calm : ndarray of bool, shape (T,), optional
        Near-neutral frames: the rotation is measured from their median pose.
    """
    if "pose_Rx" in columns and "pose_Ry" in columns:
        rx, ry = columns["pose_Rx"], columns["pose_Ry"]
        pick = calm if calm is not None and calm.any() else slice(None)
        d = np.hypot(rx - np.nanmedian(rx[pick]), ry - np.nanmedian(ry[pick]))
        return np.nan_to_num(np.degrees(d)), "pose_Rx/pose_Ry"
    return rotation_from_landmarks(frames, calm), "landmarks"
