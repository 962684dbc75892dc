"""``Clip``: one synthesised facial motion, absolute landmarks plus the node paths walked."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(slots=True)
class Clip:
    """A synthesised facial motion.

    Parameters
    ----------
    frames : ndarray, shape (T, L, 2), float32
        Absolute landmarks in face pixels (y down): the mean neutral face plus the
        region displacements; landmarks outside every region stay at the neutral.
    paths : dict of str to ndarray, shape (P_r,), int64
        Region -> graph nodes walked, in order (after variation).
    end_nodes : dict of str to int
        Region -> node at the last frame: the source of the next clip.
    label : str
        The expression the clip goes to (``neutral`` for a return to neutral).
    fps : float
        Frames per second the clip is timed for.
    kind : str
        ``"neutral-to-peak"``, ``"peak-to-peak"``, ``"to-neutral"`` or ``"hint"``.
    """

    frames: np.ndarray
    paths: dict[str, np.ndarray]
    end_nodes: dict[str, int]
    label: str
    fps: float = 30.0
    kind: str = field(default="neutral-to-peak")

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.n_frames - 1) / self.fps

    @property
    def n_landmarks(self) -> int:
        return int(self.frames.shape[1])
