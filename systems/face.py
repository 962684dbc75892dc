"""FaceSystem: compose every face from its identity, expression, amplitude and life."""

from __future__ import annotations

import esper
import numpy as np

from sim.face.compose import amplitude_from_mood, compose
from sim.face.table import FaceTable
from sim.pools import IDLE, ActionTable, Clock, CrowdPools

#: Seconds for the amplitude to follow a change of mood (no jumps in the face).
AMPLITUDE_TAU = 0.3


class FaceSystem(esper.Processor):
    """Reads ``pools.pose`` (expressions on the mean face), mood and action; writes the
    face table's amplitude, life and composed ``pose`` (the only writer of those)."""

    def __init__(
        self,
        pools: CrowdPools,
        table: FaceTable,
        clock: Clock,
        rng: np.random.Generator,
        actions: ActionTable,
    ) -> None:
        self.pools, self.table, self.clock, self.rng, self.actions = (
            pools,
            table,
            clock,
            rng,
            actions,
        )

    def process(self, dt: float) -> None:
        p, ft = self.pools, self.table
        life = ft.life
        if life.config.amplitude:
            target = amplitude_from_mood(p.mood, life.gain)
            ft.amplitude += (target - ft.amplitude) * np.float32(1 - np.exp(-dt / AMPLITUDE_TAU))
        shown = (p.action >= 0) & (p.state != IDLE)
        labels = self.actions.labels
        if len(labels):
            label = np.where(shown, labels[np.maximum(p.action, 0)], -1)
        else:
            label = np.full(p.n, -1)
        life.step(self.clock.time, dt, self.rng, p.mood, label, ft.amplitude)
        compose(
            ft.neutral,
            ft.retarget,
            ft.regions,
            p.pose - ft.mean,
            ft.amplitude,
            life.blink,
            life.gaze,
            life.head,
            out=ft.pose,
        )
