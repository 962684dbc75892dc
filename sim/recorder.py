"""Recorded tracks of a run and their byte-stable npz file.

``np.savez`` stamps each zip entry with the current time, so two identical runs
give different bytes; ``write_npz`` fixes the entry dates and the key order.
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from sim.world import World

#: Order of the keys in tracks.npz (the briefing's contract).
TRACK_KEYS = ("poses", "moods", "positions", "names", "emotions", "tick_rate", "times")
#: Written after them, optional for readers: each character's crowd ("" = named); the
#: rigid head motion per tick, (T, N, 4) roll rad, log scale, tx, ty px, about each
#: face's ``head_center`` (N, 2) (``sim.face.compose.remove_head`` takes it off).
EXTRA_KEYS = ("crowd", "head", "head_center", "depth")
_EPOCH = (1980, 1, 1, 0, 0, 0)  # the earliest date a zip entry can carry


class Tracks:
    """Poses (T, N, L, 2) and moods (T, N, E) appended tick by tick."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.poses: list[np.ndarray] = []
        self.moods: list[np.ndarray] = []
        self.heads: list[np.ndarray] = []

    def append(
        self, time: float, pose: np.ndarray, mood: np.ndarray, head: np.ndarray | None = None
    ) -> None:
        self.times.append(time)
        self.poses.append(pose.copy())
        self.moods.append(mood.copy())
        if head is not None:
            self.heads.append(head.copy())

    def __len__(self) -> int:
        return len(self.times)

    def arrays(self, world: World) -> dict[str, np.ndarray]:
        """The tracks.npz arrays, keyed and ordered as ``TRACK_KEYS`` then ``EXTRA_KEYS``."""
        n, e = len(world.names), len(world.emotions)
        shape = world.poses.shape[1:]
        return (
            {
                "poses": np.stack(self.poses)
                if self.poses
                else np.zeros((0, n, *shape), np.float32),
                "moods": np.stack(self.moods) if self.moods else np.zeros((0, n, e), np.float32),
                "positions": world.positions.astype(np.float32),
                "names": np.array(world.names, dtype=str),
                "emotions": np.array(world.emotions, dtype=str),
                "tick_rate": np.array(world.tick_rate, dtype=np.float64),
                "times": np.array(self.times, dtype=np.float64),
                "crowd": np.array(world.crowd_of, dtype=str),
            }
            | self._head(world)
            | {"depth": np.array(world.scene.depth, dtype=np.float64)}
        )

    def _head(self, world: World) -> dict[str, np.ndarray]:
        if world.face is None or len(self.heads) != len(self.times):
            return {}
        return {
            "head": np.stack(self.heads) if self.heads else np.zeros((0, len(world.names), 4)),
            "head_center": world.face.neutral.mean(axis=1),
        }


def write_npz(path: str | Path, arrays: Mapping[str, np.ndarray], compress: bool = True) -> None:
    """Write ``arrays`` as an npz ``np.load`` reads, byte-identical for equal input.

    Keys keep the mapping's order; entries carry a fixed date and no extra fields.
    """
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(
        path, "w", compression=method, compresslevel=1 if compress else None
    ) as zf:
        for key, value in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asarray(value), allow_pickle=False)
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_EPOCH)
            info.compress_type = method
            info.external_attr = 0o644 << 16
            zf.writestr(info, buf.getvalue())
