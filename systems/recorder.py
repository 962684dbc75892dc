"""Recorder: append the crowd's poses and moods after every tick (for export)."""

from __future__ import annotations

import esper

from sim.pools import Clock, CrowdPools
from sim.recorder import Tracks


class Recorder(esper.Processor):
    def __init__(self, pools: CrowdPools, clock: Clock, tracks: Tracks) -> None:
        self.pools, self.clock, self.tracks = pools, clock, tracks

    def process(self, dt: float) -> None:
        self.tracks.append(self.clock.time, self.pools.pose, self.pools.mood)
