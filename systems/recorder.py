"""Recorder: append the crowd's poses and moods after every tick (for export)."""

from __future__ import annotations

import esper
import numpy as np

from sim.pools import Clock, CrowdPools
from sim.recorder import Tracks


class Recorder(esper.Processor):
    """Every ``stride``-th tick (from tick 0), copy the pose and mood columns."""

    def __init__(
        self,
        pools: CrowdPools,
        clock: Clock,
        tracks: Tracks,
        stride: int = 1,
        pose: np.ndarray | None = None,
        head: np.ndarray | None = None,
    ) -> None:
        self.pools, self.clock, self.tracks, self.stride = pools, clock, tracks, stride
        self.pose = pools.pose if pose is None else pose  # the composed faces when present
        self.head = head  # the face table's head motion column, kept apart for export

    def process(self, dt: float) -> None:
        if self.clock.tick % self.stride == 0:
            self.tracks.append(self.clock.time, self.pose, self.pools.mood, self.head)
