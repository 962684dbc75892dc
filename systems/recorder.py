"""Recorder: append the crowd's poses and moods after every tick (for export)."""

from __future__ import annotations

import esper

from sim.recorder import Tracks
from sim.tables import FaceTable, MoodTable
from sim.tick import Clock


class Recorder(esper.Processor):
    """Every ``stride``-th tick (from tick 0), copy the pose and mood columns."""

    READS = frozenset({"face.pose", "mood.mood"})
    WRITES: frozenset[str] = frozenset()

    def __init__(
        self, face: FaceTable, mood: MoodTable, clock: Clock, tracks: Tracks, stride: int = 1
    ) -> None:
        self.face, self.mood, self.clock = face, mood, clock
        self.tracks, self.stride = tracks, stride

    def process(self, dt: float) -> None:
        if self.clock.tick % self.stride == 0:
            self.tracks.append(self.clock.time, self.face.pose, self.mood.mood)
