"""Recorder: append the crowd's poses and moods after every tick (for export)."""

from __future__ import annotations

import esper

from sim.face.life import LifeTable
from sim.face.play import PlayingPoses
from sim.face.table import AppearanceTable, compose_table
from sim.recorder import Tracks
from sim.tables import FaceTable, MoodTable
from sim.tick import Clock


class Recorder(esper.Processor):
    """Every ``stride``-th tick (from tick 0), copy the pose and mood columns."""

    READS = frozenset(
        {"face.pose", "mood.mood", "life.head", "life.blink", "life.gaze"}
        | {f"life.{c}" for c in ("head_freq", "head_phase", "head_amp", "head_expr", "height")}
        | {f"appearance.{c}" for c in ("mean", "neutral", "retarget", "amplitude", "pose")}
        | {"face.state", "face.clip_id", "face.cursor", "face.offset", "life.rate"}  # sync
        | {f"idle.{c}" for c in ("pose_prev", "pose_cur", "pose_w", "stale")}
    )
    # composes the faces it records; writes the poses of playing and idle faces first
    # (a tick leaves them to whoever reads them: sim.face.play.PlayingPoses)
    WRITES = frozenset({"appearance.pose", "face.pose", "idle.stale", "life.head"})

    def __init__(
        self,
        face: FaceTable,
        mood: MoodTable,
        clock: Clock,
        tracks: Tracks,
        stride: int = 1,
        appearance: AppearanceTable | None = None,
        life: LifeTable | None = None,
        poses: PlayingPoses | None = None,
    ) -> None:
        self.face, self.mood, self.clock = face, mood, clock
        self.poses = poses
        self.tracks, self.stride = tracks, stride
        self.appearance, self.life = appearance, life  # composed faces, head kept apart

    def process(self, dt: float) -> None:
        if self.clock.tick % self.stride == 0:
            if self.poses is not None:
                self.poses.sync()
            pose = self.face.pose
            if self.appearance is not None:
                pose = compose_table(self.face.pose, self.appearance, self.life)
            head = None if self.life is None else self.life.head
            self.tracks.append(self.clock.time, pose, self.mood.mood, head)
