"""Components of the crowd's esper world: plain data, no behaviour.

esper is the registry of characters: one entity per named character (``Character``,
``Mood``, ``Personality``, ``Affection``, ``Knowledge``, ``FaceTrack``) and one per
generated crowd (``Crowd``, ``Mood``, ``Personality``, ``Affection``, ``FaceTrack``),
whose members are the crowd's block of rows: a million members are one entity, not a
million (an entity with its components is about 1.5 KB of Python objects). The hot
values live in the world's columnar tables (``sim.tables``); ``Mood``,
``Personality`` and ``FaceTrack`` are handles on the entity's row (a named
character: ``row`` an int) or rows (a crowd: ``row`` a slice) of them (their fields
read and write the table, never a copy), so ``esper.component_for_entity(e,
Mood).values`` is ``world.moods[row]``. Sparse, event-time data (who a character
is, whom it likes, what it learned) is held by the component itself; what a crowd
member learns is kept per member, made when it first learns (``World.knowledge``).
Components never change set after the world is built (no per-tick add/remove).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from sim.tables import FaceTable, MoodTable


@dataclass(slots=True)
class Character:
    """Who an entity is: its name, its mind map's name and its row in the tables."""

    name: str
    mindmap: str
    row: int
    crowd: str | None = None  # the generated crowd it belongs to, if any


@dataclass(slots=True)
class Crowd:
    """A generated crowd: its name, its members' mind map and their rows ``start:stop``
    (member ``k`` is row ``rows.start + k``, named ``sim.names.crowd_member_name``)."""

    name: str
    mindmap: str
    rows: slice


@dataclass(slots=True)
class Mood:
    """Its mood over the scene's emotions: a handle on ``MoodTable.mood[row]``."""

    table: MoodTable
    row: int | slice  # a slice: a crowd's rows

    @property
    def values(self) -> np.ndarray:
        """(E,) float32 view of the row ((k, E) of a crowd's): writes go to the table."""
        return self.table.mood[self.row]

    @values.setter
    def values(self, v: np.ndarray) -> None:
        self.table.mood[self.row] = v


@dataclass(slots=True)
class Personality:
    """Where its mood decays to, and its background context (eq. 3): ``MoodTable`` rows."""

    table: MoodTable
    row: int | slice  # a slice: a crowd's rows

    @property
    def values(self) -> np.ndarray:
        """(E,) float32 view of ``MoodTable.personality[row]``."""
        return self.table.personality[self.row]

    @values.setter
    def values(self, v: np.ndarray) -> None:
        self.table.personality[self.row] = v

    @property
    def context(self) -> np.ndarray:
        """(E,) float32 view of ``MoodTable.context[row]``."""
        return self.table.context[self.row]

    @context.setter
    def context(self, v: np.ndarray) -> None:
        self.table.context[self.row] = v


@dataclass(slots=True)
class Affection:
    """How it feels about named others: source name -> weights over the emotions.

    Sparse: most crowd members hold an empty mapping. Values are tuples in the scene's
    emotion order (eq. 2's ``Affect[target, source]``).
    """

    towards: dict[str, tuple[float, ...]] = field(default_factory=dict)


@dataclass(slots=True)
class Knowledge:
    """Stimuli it learned by copying from others (name -> (E,) weights); persists."""

    learned: dict[str, object] = field(default_factory=dict)


@dataclass(slots=True)
class FaceTrack:
    """Its face: a handle on ``FaceTable`` row ``row`` (read the fields; systems write).

    For a crowd (``row`` a slice) each field is the (k,) view of the members' column.
    """

    table: FaceTable
    row: int | slice

    def _read(self, column: np.ndarray, kind: type):
        v = column[self.row]
        return v if isinstance(self.row, slice) else kind(v)

    @property
    def state(self) -> int:
        """A ``sim.tables.FaceState`` code."""
        return self._read(self.table.state, int)

    @property
    def clip_id(self) -> int:
        return self._read(self.table.clip_id, int)

    @property
    def cursor(self) -> float:
        """Frames into the clip."""
        return self._read(self.table.cursor, float)

    @property
    def action(self) -> int:
        """Code of the action shown (``sim.tables.NO_ACTION`` when none)."""
        return self._read(self.table.action, int)

    @property
    def anchor(self) -> dict[str, int]:
        """Region -> the graph node the face rests on."""
        t = self.table
        return {r: self._read(t.anchor[j], int) for j, r in enumerate(t.regions)}

    @property
    def pose(self) -> np.ndarray:
        """(L, 2) float32 view of ``FaceTable.pose[row]`` (a playing face's row, and a
        row nobody has read yet, is written when the poses are read: ``World.poses``,
        the recorder)."""
        return self.table.pose[self.row]
