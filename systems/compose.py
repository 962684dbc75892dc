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
_LIFE += ("head", "height", "arousal", "wobble_omega", "wobble_phase")


_IDLE = FaceState.IDLE  # (an enum's class attribute costs a lookup through its metaclass)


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
    )  # life.head is written where it is read (LifeTable.settle)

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
        self._target = np.empty(0, np.float32)  # reused: amplitude targets
        self._wobble = np.empty(0, np.float32)  # reused: their wobble
        self._code = np.empty(0, np.int32)  # reused: action codes - NO_ACTION

    def process(self, dt: float) -> None:
        f, a, life = self.face, self.appearance, self.life
        mood = self.mood.mood
        n = len(f.action)
        if self._target.shape != (n,):
            self._target = np.empty(n, np.float32)
        if life.config.amplitude:  # eases towards the mood's amplitude, in place
            # (whole-crowd passes: measured faster than a 16k-face block at a time)
            target = amplitude_from_mood(mood, life.gain, out=self._target)
            if life.config.wobble > 0:
                if self._wobble.shape != (n,):
                    self._wobble = np.empty(n, np.float32)
                target *= life.wobble(self.clock.time, self._wobble)
            target -= a.amplitude
            target *= np.float32(1 - np.exp(-dt / AMPLITUDE_TAU))
            a.amplitude += target
        # the row of the head table each face shows: 0 for no action (code NO_ACTION,
        # row 0) and idle faces (the table is read each tick: a live mind-map edit
        # replaces its codes), else its label + 1; taken (intp, mode="clip": numpy's
        # fast path) and zeroed for idle faces by a product (a masked store of half the
        # crowd mispredicts: 3x slower); made a block at a time, as the life step eases
        # that block's heads (no (n,) intp column through memory and back)
        if self._code.shape != (n,):
            self._code = np.empty(n, np.int32)
        label_of = np.concatenate([[0], np.asarray(self.actions.labels, np.intp) + 1])
        action, state, codes = f.action, f.state, self._code

        def head_row(part: slice, out: np.ndarray) -> np.ndarray:
            code = np.subtract(action[part], NO_ACTION, out=codes[: len(out)])
            row = np.take(label_of, code, out=out, mode="clip")
            return np.multiply(row, state[part] != _IDLE, out=row)

        life.step(self.clock.time, dt, self.rng, mood, None, a.amplitude, head_row=head_row)
        # the landmarks themselves are composed where they are read (World.poses,
        # the recorder): sim.face.table.compose_table
