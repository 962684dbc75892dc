"""The behaviour pass of a bake: the normal world, watched by the recording systems.

An assembly-level module (like ``sim.assembly``): it adds ``systems/bake.py``'s two
recorders to a built world.
"""

from __future__ import annotations

from collections.abc import Callable

import esper
import numpy as np

from sim.assembly import CLIP_FPS
from sim.bake.schedule import LIFE_FIELDS, Looks, Schedule, ScheduleBuilder
from sim.world import World
from systems.bake import BakeSink, KeyframeRecorder, ScheduleRecorder
from systems.order import PRIORITY


class MemorySink:
    """Keeps keyframes, moods and composition inputs in memory (small bakes, tests)."""

    def __init__(self) -> None:
        self.keyframes: dict[int, dict[str, np.ndarray]] = {}
        self.moods: list[np.ndarray] = []
        self.lives: dict[str, list[np.ndarray]] = {k: [] for k in LIFE_FIELDS}

    def keyframe(self, index: int, columns: dict[str, np.ndarray]) -> None:
        self.keyframes[index] = columns

    def mood(self, tick: int, mood: np.ndarray) -> None:
        self.moods.append(mood.copy())

    def life(self, tick: int, columns: dict[str, np.ndarray]) -> None:
        for k in LIFE_FIELDS:
            self.lives[k].append(columns[k])

    def life_arrays(self) -> dict[str, np.ndarray]:
        """Composition inputs by name, (T, N, ...) float32."""
        return {k: np.stack(v) for k, v in self.lives.items() if v}


def behaviour_pass(
    world: World,
    ticks: int,
    keyframe_every: int,
    sink: BakeSink,
    on_tick: Callable[[int], None] | None = None,
) -> Schedule:
    """Run ``world`` (fresh, at tick 0) for ``ticks`` ticks; return its face schedule.

    Keyframe 0 (the state before the first tick) and every ``keyframe_every``-th one
    after it, and each tick's moods and composition inputs, go to ``sink``.
    """
    if world.tick != 0:
        raise ValueError(f"a behaviour pass starts at tick 0, the world is at {world.tick}")
    t = world.tables
    idle = t.idle
    regions = 0 if idle is None else int(idle.prev.shape[0])
    step = CLIP_FPS * world.dt  # the step PlaybackSystem advances cursors by
    builder = ScheduleBuilder(len(world.names), t.face.pose.shape[1], regions, step, keyframe_every)
    sched = ScheduleRecorder(t.face, world.store, idle, world.clock, builder)
    keys = KeyframeRecorder(
        t.face,
        t.mood,
        idle,
        world.clock,
        keyframe_every,
        sink,
        t.appearance,
        t.life,
        sched,
        world.systems["playback"].poses,
    )
    sink.keyframe(0, keys.snapshot())
    previous = esper.current_world
    esper.switch_world(world._ctx)  # the world's own esper context
    esper.add_processor(sched, priority=PRIORITY["bake_schedule"])
    esper.add_processor(keys, priority=PRIORITY["bake_keyframes"])
    esper.switch_world(previous)
    for _ in range(ticks):
        world.step()
        if on_tick is not None:
            on_tick(world.tick)
    motion = world.systems["idle"].motion if idle is not None else None
    looks = None
    if t.appearance is not None:
        a = t.appearance
        rate = world.systems["playback"].rate
        looks = Looks(a.mean, a.neutral, a.retarget, None if rate is None else rate.copy())
    return builder.build(ticks, None if motion is None else motion.tables(), looks)
