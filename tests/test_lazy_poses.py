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
import pytest

from sim.assembly import build_world
from sim.face.life import LifeTable
from sim.motion.idle import IdleMotion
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

    def step(self, *args) -> None:
        super().step(*args)
        self.settle()


def _eager(world) -> None:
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
        pose, head = w.tables.face.pose.copy(), w.life.head.copy()
        idle = w.tables.face.state != FaceState.PLAYING  #: idle motion moves them
        w.step()
        assert w.idle.stale.any()  # idle decided to rewrite some faces ...
        assert np.array_equal(w.tables.face.pose[idle], pose[idle])  # ... and wrote none
        assert np.array_equal(w.life.head, head)
        moved = w.idle.stale.copy()
        _ = w.poses  # a reader writes them
        assert not w.idle.stale.any()
        assert not np.array_equal(w.tables.face.pose[moved], pose[moved])
        assert not np.array_equal(w.life.head, head)


@pytest.mark.parametrize("precision", [0.0, 0.1, 0.5])
def test_the_write_time_bound_skips_only_faces_the_test_would_not_write(precision):
    """``next_t`` is a lower bound: with it forced to 0 (every moving face tested each
    tick) the faces written and their weights are the same, tick for tick."""
    from test_idle import toy_graphs

    graphs = toy_graphs()
    motion = IdleMotion(graphs, hop_interval_s=0.5, hold_s=0.1, fps=60, precision_px=precision)
    n = 400
    ra, rb = np.random.default_rng(5), np.random.default_rng(5)
    sa = motion.start({"mouth": np.zeros(n, np.int64)}, ra)
    sb = motion.start({"mouth": np.zeros(n, np.int64)}, rb)
    mask, anchor = np.ones(n, bool), np.zeros((1, n), np.int64)
    skipped = 0
    for k in range(300):
        mask[:] = True
        mask[(np.arange(n) + k) % 7 == 0] = False  # some faces play clips now and then
        for s, r in ((sa, ra), (sb, rb)):
            motion.advance(s, mask, 1 / 60, r, anchor=anchor)
        skipped += int(((sb.t < sb.next_t) & mask).sum())
        sb.next_t[:] = 0.0  # b tests every moving face
        motion.mark_poses(sa, mask)
        motion.mark_poses(sb, mask)
        assert np.array_equal(sa.last_rows, sb.last_rows), k
        assert sa.last_w.tobytes() == sb.last_w.tobytes(), k
    assert precision == 0.0 or skipped > 0  # the bound did skip faces
