"""Recorder: append the crowd's poses and moods after every tick (for export)."""

from __future__ import annotations

import esper

from sim.pools import Clock, CrowdPools
from sim.recorder import Tracks


class Recorder(esper.Processor):
    """Every ``stride``-th tick (from tick 0), copy the pose and mood columns."""

    def __init__(self, pools: CrowdPools, clock: Clock, tracks: Tracks, stride: int = 1) -> None:
        self.pools, self.clock, self.tracks, self.stride = pools, clock, tracks, stride

    def process(self, dt: float) -> None:
        if self.clock.tick % self.stride == 0:
            self.tracks.append(self.clock.time, self.pools.pose, self.pools.mood)
