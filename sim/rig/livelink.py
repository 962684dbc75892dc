"""Live Link Face CSV (Epic's iPhone app), as Unreal's and Blender's importers read it.

``Timecode, BlendShapeCount, <52 curves>, HeadYaw, HeadPitch, HeadRoll, LeftEyeYaw,
LeftEyePitch, LeftEyeRoll, RightEyeYaw, RightEyePitch, RightEyeRoll``: the curves in
PascalCase and in Live Link Face's order (Apple's, except that it lists JawRight
before JawLeft and MouthRight before MouthLeft); ``BlendShapeCount`` is 61 (the 52
curves plus the 9 head and eye angles). The timecode is ``HH:MM:SS:FF.mmm`` from the
take's clock at ``fps`` frames per second (``FF`` the frame in the second, ``.mmm`` its
fraction). Angles are radians: head roll from the head motion (2D tracks have no yaw
or pitch), eyes straight ahead.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.atomic import atomic_open
from sim.errors import InputError
from sim.rig.arkit import ARKIT_52, ARKIT_INDEX
from sim.rig.take import FaceTake

ANGLES = (
    "HeadYaw", "HeadPitch", "HeadRoll",
    "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
    "RightEyeYaw", "RightEyePitch", "RightEyeRoll",
)  # fmt: skip


def _livelink_order() -> tuple[str, ...]:
    names = list(ARKIT_52)
    for a, b in (("jawLeft", "jawRight"), ("mouthLeft", "mouthRight")):
        i, j = names.index(a), names.index(b)
        names[i], names[j] = names[j], names[i]
    return tuple(names)


#: ARKit names in Live Link Face's column order.
LIVELINK_ORDER: tuple[str, ...] = _livelink_order()
CURVES: tuple[str, ...] = tuple(n[0].upper() + n[1:] for n in LIVELINK_ORDER)
HEADER: tuple[str, ...] = ("Timecode", "BlendShapeCount", *CURVES, *ANGLES)
BLENDSHAPE_COUNT = len(CURVES) + len(ANGLES)


def timecode(seconds: np.ndarray, fps: float) -> list[str]:
    """``HH:MM:SS:FF.mmm`` of each time (seconds from 0), at ``fps``."""
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a positive number, got {fps!r}", "fps")
    out = []
    for s in np.asarray(seconds, dtype=np.float64):
        whole = int(np.floor(s + 1e-9))
        ff = round((float(s) - whole) * fps * 1000) / 1000  # to the thousandth of a frame
        h, rem = divmod(whole, 3600)
        m, sec = divmod(rem, 60)
        out.append(f"{h:02d}:{m:02d}:{sec:02d}:{int(ff):02d}.{round((ff - int(ff)) * 1000):03d}")
    return out


def livelink_table(take: FaceTake) -> np.ndarray:
    """The curves and angles, (T, 61), in ``HEADER[2:]`` order."""
    w = take.arkit()[:, [ARKIT_INDEX[n] for n in LIVELINK_ORDER]].astype(np.float64)
    angles = np.zeros((take.n_frames, len(ANGLES)))
    angles[:, 2] = take.head[:, 0]
    return np.concatenate([w, angles], axis=1)


def write_livelink_csv(path: str | Path, take: FaceTake, fps: float = 60.0) -> Path:
    """Write ``take`` as a Live Link Face CSV, atomically."""
    table = livelink_table(take)
    codes = timecode(take.times, fps)
    path = Path(path)
    with atomic_open(path, "w", newline="") as fh:
        fh.write(",".join(HEADER) + "\n")
        for code, row in zip(codes, table, strict=True):
            fh.write(f"{code},{BLENDSHAPE_COUNT}," + ",".join(f"{v:.8f}" for v in row) + "\n")
    return path
