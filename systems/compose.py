"""ComposeSystem: every face from its identity, expression, amplitude and life."""

from __future__ import annotations

import esper
import numpy as np

from sim.actions import ActionTable
from sim.face.compose import amplitude_from_mood
from sim.face.life import LifeTable
from sim.face.table import AppearanceTable
from sim.tables import NO_ACTION, FaceState, FaceTable, MoodTable
from sim.tick import Clock

#: Seconds for the amplitude to follow a change of mood (no jumps in the face).
AMPLITUDE_TAU = 0.3
_LIFE = ("blink_rate", "blink_len", "head_amp", "head_freq", "head_phase", "gain")
_LIFE += ("latency", "rate", "blink_start", "next_saccade", "gaze", "head_expr", "blink")
_LIFE += ("head", "height", "arousal")


class ComposeSystem(esper.Processor):
    """Advance what a face is composed from: amplitude follows the mood; life (blinks,
    eyes, head) advances. The landmarks are composed by ``sim.face.compose.compose``
    (the one rule) where they are read, not here."""

    READS = frozenset(
        {"face.action", "face.state", "mood.mood", "appearance.amplitude"}
        | {f"life.{c}" for c in _LIFE}
    )
    WRITES = frozenset(
        {"appearance.amplitude"}
        | {f"life.{c}" for c in ("blink_start", "next_saccade", "gaze", "head_expr", "blink")}
        | {"life.head"}
    )

    def __init__(
        self,
        face: FaceTable,
        mood: MoodTable,
        appearance: AppearanceTable,
        life: LifeTable,
        clock: Clock,
        rng: np.random.Generator,
        actions: ActionTable,
    ) -> None:
        self.face, self.mood, self.appearance, self.life = face, mood, appearance, life
        self.clock, self.rng, self.actions = clock, rng, actions

    def process(self, dt: float) -> None:
        f, a, life = self.face, self.appearance, self.life
        mood = self.mood.mood
        if life.config.amplitude:
            target = amplitude_from_mood(mood, life.gain)
            a.amplitude += (target - a.amplitude) * np.float32(1 - np.exp(-dt / AMPLITUDE_TAU))
        labels = self.actions.labels
        shown = (f.action != NO_ACTION) & (f.state != FaceState.IDLE)
        if len(labels):
            label = np.where(shown, labels[np.maximum(f.action, 0)], -1)
        else:
            label = np.full(len(shown), -1)
        life.step(self.clock.time, dt, self.rng, mood, label, a.amplitude)
        # the landmarks themselves are composed where they are read (World.poses,
        # the recorder): sim.face.table.compose_table
