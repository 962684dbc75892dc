"""Components of the crowd's esper world: plain data, no behaviour.

Hot per-character values (mood, personality, context, decay state, clip cursor,
current pose, current graph node per region) live in the world's columnar pools
(``sim.pools.CrowdPools``); a component that refers to them holds its ``row``.
Components never change set after the world is built (no per-tick add/remove).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(slots=True)
class Character:
    """Who an entity is: its name, its mind map's name and its row in the pools."""

    name: str
    mindmap: str
    row: int
    crowd: str | None = None  # the generated crowd it belongs to, if any


@dataclass(slots=True)
class Position:
    """Where it stands (metres, x right, y up); the values live in ``pools.position``."""

    row: int


@dataclass(slots=True)
class Perception:
    """How far it sees and hears others' actions (metres); ``pools.radius`` holds it."""

    row: int


@dataclass(slots=True)
class Mood:
    """Its mood over the scene's emotions: ``pools.mood[row]`` (E,)."""

    row: int


@dataclass(slots=True)
class Personality:
    """Where its mood decays to: ``pools.personality[row]``; context in ``pools.context``."""

    row: int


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
    """Its face. Clip, cursor, state, shown action and graph nodes are ``pools`` columns.

    ``chain`` holds the actions queued after the one playing (``then:`` chains), in
    order; it changes only on events.
    """

    row: int
    chain: list[str] = field(default_factory=list)
