"""A tick leaves idle poses and head motion unwritten; readers write them (issue 15).

``IdleMotion.mark_poses`` records each idle write's hop and weight and
``PlayingPoses.settle``/``sync`` blend them where they are read; ``LifeTable.settle``
writes the head. Read at any ticks, a world shows the bytes of the base's eager
tick, which wrote both every tick.
"""

from __future__ import annotations

from pathlib import Path

import esper
import numpy as np

from sim.assembly import build_world
from sim.face.life import LifeTable
from sim.scene import load_scene
from sim.tables import FaceState
from systems.idle import IdleSystem
from systems.order import PRIORITY

PLAZA = Path(__file__).resolve().parents[1] / "scenes" / "plaza.yaml"


class _EagerIdle(IdleSystem):
    """The base's idle step: every write blended into ``face.pose`` at once."""

    def process(self, dt: float) -> None:
        super().process(dt)
        self.motion.flush(self.idle, self.face.pose)


class _EagerLife(LifeTable):
    """The base's life step: the head written every tick."""

    def step(self, *args, **kwargs) -> None:
        super().step(*args, **kwargs)
        self.settle()


def _eager(world) -> None:
    world.systems["playback"].poses.settle()  # the base filled every pose at the build
    idle = world.systems["idle"]
    eager = _EagerIdle(idle.face, idle.idle, idle.motion, idle.queues, idle.rng)
    esper.switch_world(world._ctx)
    esper.remove_processor(IdleSystem)
    esper.add_processor(eager, priority=PRIORITY["idle"])
    world.systems["idle"] = eager
    world.tables.life.__class__ = _EagerLife


def test_poses_and_heads_read_at_any_tick_are_the_eager_tick_s(builtin_graphs):
    reads = {0, 1, 2, 9, 10, 31, 32, 33, 90, 151, 152, 299}  # runs, gaps, single ticks
    seen = []
    for eager in (False, True):
        with build_world(load_scene(PLAZA), graphs=builtin_graphs) as w:
            if eager:
                _eager(w)
            got = []
            for k in range(300):
                w.step()
                if eager or k in reads:  # the eager world is read every tick
                    poses, head = w.poses.copy(), w.life.head.copy()
                    if k in reads:
                        got.append(poses.tobytes() + head.tobytes())
            seen.append(got)
            stale = w.idle.stale
    assert len(seen[0]) == len(reads) and seen[0] == seen[1]
    assert not stale.any()  # the eager world left nothing unwritten


def test_a_tick_nobody_reads_writes_no_idle_pose_and_no_head(builtin_graphs):
    with build_world(load_scene(PLAZA), graphs=builtin_graphs) as w:
        w.run(2.0)
        _ = w.poses  # everything written
        pose, head = w.tables.face.pose.copy(), w.tables.life.head.copy()
        idle = w.tables.face.state != FaceState.PLAYING  # idle motion moves these
        w.step()
        assert w.idle.stale.any()  # idle decided to rewrite some faces ...
        assert np.array_equal(w.tables.face.pose[idle], pose[idle])  # ... and wrote none
        assert np.array_equal(w.tables.life.head, head)  # the column as the tick left it
        moved = w.idle.stale.copy()
        _ = w.poses  # a reader writes them
        assert not w.idle.stale.any()
        assert not np.array_equal(w.tables.face.pose[moved], pose[moved])
        assert not np.array_equal(w.life.head, head)
