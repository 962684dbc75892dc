"""What the tick's systems hand each other: the clock, stimuli, clip requests, queues."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.eventlog import EventLog


@dataclass(slots=True)
class Clock:
    """The world's fixed-step clock: ``time`` is the time of the tick being processed."""

    dt: float
    tick: int = 0
    time: float = 0.0


@dataclass(slots=True)
class Stimulus:
    """A stimulus to deliver this tick."""

    target: int  # row
    name: str
    source: int = -1  # row of the performer, -1 = nobody (scripted or the player)
    weights: np.ndarray | None = None  # (E,) world stimulus weights
    hop: int = 0  # 0 scripted, k = perceived through k reactions
    origin: tuple[float, float] | None = None  # where a sourceless stimulus came from


@dataclass(slots=True)
class StimulusBatch:
    """Many stimuli as columns (k,), in queue order: what perception, events and world
    stimuli queue (one object per stimulus costs about a microsecond each, a blast
    reaches thousands). Same meaning per row as ``Stimulus``.
    """

    target: np.ndarray  # (k,) int64 rows
    names: list[str]  # the distinct stimulus names the rows use
    name: np.ndarray  # (k,) int64 index into ``names``
    source: np.ndarray  # (k,) int64 rows, -1 = nobody
    hop: np.ndarray  # (k,) int (int64 or the contagion column's int16)
    weights: np.ndarray | None = None  # (E,) world stimulus weights, for every row
    origin: tuple[float, float] | None = None  # for every row


@dataclass(slots=True)
class Requests:
    """Clips to synthesise, as one batch: rows (n,), a kind, label and action codes (n,).

    Label codes index ``sim.data.labels.LABELS``; action codes index the world's
    ``ActionTable`` (``World.actions``).
    """

    rows: np.ndarray
    kind: int  # a ``sim.tables.ClipKind`` (not NONE)
    labels: np.ndarray
    actions: np.ndarray


@dataclass(slots=True)
class TickQueues:
    """What systems hand each other within and across ticks (a shared resource)."""

    stimuli: list[Stimulus | StimulusBatch] = field(default_factory=list)
    performed: list[tuple[int, str]] = field(default_factory=list)  # (row, action) to perceive
    requests: list[Requests] = field(default_factory=list)
    log: EventLog = field(default_factory=EventLog)  # raw events.jsonl records
    # rows whose mood a stimulus moved this tick: their decay restarts (stimulus -> decay)
    restarted: list[np.ndarray] = field(default_factory=list)
    # rows whose clip ended on new anchor nodes (playback -> idle, next tick)
    reanchored: list[np.ndarray] = field(default_factory=list)
