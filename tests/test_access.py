"""Every system touches only the table columns it declares (READS/WRITES), and a column
with several writers is declared shared (``systems.access.SHARED``).

The plaza runs its whole length with every table watched: each system's table
attributes are swapped for spies that record the columns it fetches (a method of a
table counts as touching all of its columns), and every column is compared before and
after each system's step to see what it wrote.
"""

from __future__ import annotations

from pathlib import Path

import esper
import numpy as np
import pytest

from sim.assembly import build_world
from sim.scene import load_scene
from sim.tables import columns
from systems.access import SHARED, sharing_errors
from systems.decay import DecaySystem
from systems.order import PRIORITY

PLAZA = Path(__file__).resolve().parents[1] / "scenes" / "plaza.yaml"


class Spy:
    """Stands in for a table inside one system and records the columns it touches."""

    def __init__(self, table, name: str, log: set[str]) -> None:
        object.__setattr__(self, "_spied", (table, name, log))

    def __getattr__(self, attr: str):
        table, name, log = object.__getattribute__(self, "_spied")
        value = getattr(table, attr)
        cols = columns(table)
        if attr in cols:
            log.add(f"{name}.{attr}")
        elif callable(value):
            log.update(f"{name}.{c}" for c in cols)
        return value

    def __setattr__(self, attr: str, value) -> None:
        table, name, log = object.__getattribute__(self, "_spied")
        if attr in columns(table):
            log.add(f"{name}.{attr}")
        setattr(table, attr, value)


def watch(world, seconds: float) -> dict[str, tuple[set[str], set[str]]]:
    """Run ``world`` system by system; per system, (columns touched, columns written)."""
    tables = world.tables.by_name()
    seen = {name: (set(), set()) for name in world.systems}
    for name, proc in world.systems.items():
        for attr, value in list(vars(proc).items()):
            for tname, table in tables.items():
                if value is table:
                    setattr(proc, attr, Spy(table, tname, seen[name][0]))
    order = sorted(world.systems, key=lambda s: -PRIORITY[s])
    esper.switch_world(world._ctx)
    for _ in range(world.ticks_for(seconds)):
        world.clock.time = world.clock.tick * world.dt
        for name in order:
            before = {
                f"{t}.{c}": a.copy() for t, tb in tables.items() for c, a in columns(tb).items()
            }
            world.systems[name].process(world.dt)
            after = {f"{t}.{c}": a for t, tb in tables.items() for c, a in columns(tb).items()}
            seen[name][1].update(
                k for k, a in after.items() if not np.array_equal(a, before[k], equal_nan=True)
            )
        world.clock.tick += 1
    return seen


def violations(world, seen) -> list[str]:
    out = []
    for name, (touched, written) in seen.items():
        proc = world.systems[name]
        declared = proc.READS | proc.WRITES
        out += [f"{name} touches {c}, not declared" for c in sorted(touched - declared)]
        out += [f"{name} writes {c}, not in WRITES" for c in sorted(written - proc.WRITES)]
    return out + sharing_errors({n: p.WRITES for n, p in world.systems.items()})


@pytest.fixture
def plaza(builtin_graphs):
    # every second tick recorded: in the others the poses the tick leaves unwritten
    # are still unwritten when the next tick's clips start from them (synthesis
    # settles them)
    with build_world(load_scene(PLAZA), graphs=builtin_graphs, record=True, record_stride=2) as w:
        yield w


def test_systems_touch_only_what_they_declare(plaza):
    seen = watch(plaza, plaza.scene.duration)
    assert violations(plaza, seen) == []
    # the run reached every path that writes: each declared write happened
    for name, (_, written) in seen.items():
        assert written == plaza.systems[name].WRITES, name
    assert any(e.get("hop") for e in plaza.events)  # contagion ran
    assert (plaza.actions.then >= 0).any()  # then: chains exist in the plaza's mind maps


def test_an_undeclared_write_is_caught(plaza):
    class Leaky(DecaySystem):
        def process(self, dt: float) -> None:
            super().process(dt)
            self.face.cursor[:] += 1.0  # not in DecaySystem.WRITES

    d = plaza.systems["decay"]
    plaza.systems["decay"] = Leaky(
        d.placement, d.mood, d.decay, d.face, d.clock, d.queues, d.actions
    )
    found = violations(plaza, watch(plaza, 0.2))
    assert "decay touches face.cursor, not declared" in found
    assert "decay writes face.cursor, not in WRITES" in found


def test_two_writers_need_a_shared_declaration():
    assert sharing_errors({"a": frozenset({"mood.mood"}), "b": frozenset({"mood.mood"})}) == [
        "mood.mood is written by a, b but not declared shared"
    ]
    assert sharing_errors({"x": frozenset({"face.pose"}), "y": frozenset({"face.pose"})})
    assert not sharing_errors({n: frozenset({"mood.mood"}) for n in SHARED["mood.mood"][0]})
