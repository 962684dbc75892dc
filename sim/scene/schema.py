"""Typed scene objects: what ``load_scene`` returns and ``World`` builds from.

Vectors over emotions are float32 arrays of shape (E,) in ``Scene.emotions`` order.
Times are seconds, positions metres (x right, y up).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim.errors import Location
from sim.face.life import LifeConfig


@dataclass(slots=True)
class DatabaseSettings:
    """Where the faces come from: a DB SPEC and the graph build settings."""

    spec: str = "builtin"
    compression: float | None = 0.9
    sample_threshold: float | None = None
    merge_threshold: float | None = None
    seed: int = 0


@dataclass(slots=True)
class Zone:
    """A background context over the whole scene (``shape='scene'``) or a zone of it."""

    weights: np.ndarray  # (E,)
    shape: str = "scene"  # scene | circle | rect
    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.0
    min: tuple[float, float] = (0.0, 0.0)
    max: tuple[float, float] = (0.0, 0.0)
    name: str = ""

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Mask (n,) of the points ``xy`` (n, 2) inside the zone."""
        if self.shape == "scene":
            return np.ones(len(xy), dtype=bool)
        if self.shape == "circle":
            d = xy - np.asarray(self.center, dtype=np.float64)
            return np.einsum("ij,ij->i", d, d) <= self.radius**2
        lo, hi = np.asarray(self.min), np.asarray(self.max)
        return np.all((xy >= lo) & (xy <= hi), axis=1)


@dataclass(slots=True)
class FaceSpec:
    """Where a named character's neutral face comes from (one of the two)."""

    subject: str | None = None  # a subject id of the scene's database
    neutral: np.ndarray | None = None  # (68, 2) landmarks from a file, pixels
    loc: Location | None = None


@dataclass(slots=True)
class CharacterSpec:
    """One named character."""

    name: str
    position: tuple[float, float]
    mindmap: str
    personality: np.ndarray  # (E,)
    mood: np.ndarray  # (E,) starting mood
    context: np.ndarray | None = None  # (E,) own background context (overrides zones)
    affection: dict[str, np.ndarray] = field(default_factory=dict)  # source -> (E,)
    perception_radius: float | None = None
    loc: Location | None = None
    face: FaceSpec | None = None  # None: drawn from the face model


@dataclass(slots=True)
class CrowdSpec:
    """A generated crowd: ``count`` members named ``NAME-0001``... laid out and drawn."""

    name: str
    count: int
    mindmap: str
    layout: str  # grid | random | ring | scatter | clusters | rows (sim.layouts)
    center: tuple[float, float]
    size: tuple[float, float]  # grid / random extents (width, height)
    radius: float  # ring radius
    personality_lo: np.ndarray  # (E,) personality drawn uniformly in [lo, hi]
    personality_hi: np.ndarray
    mood_lo: np.ndarray | None = None  # starting mood range; None = the personality
    mood_hi: np.ndarray | None = None
    context: np.ndarray | None = None
    affection: dict[str, np.ndarray] = field(default_factory=dict)
    perception_radius: float | None = None
    loc: Location | None = None
    groups: int = 6  # clusters
    jitter: float = 0.15  # rows: fraction of a seat


@dataclass(slots=True)
class Target:
    """Who an event reaches: named characters / crowds, or everyone in a circle."""

    names: tuple[str, ...] = ()
    center: tuple[float, float] | None = None
    radius: float = 0.0
    everyone: bool = False


@dataclass(slots=True)
class EventSpec:
    """A timed event: a stimulus from a character (or nobody) to a target, or a world one."""

    at: float  # seconds
    stimulus: str
    target: Target
    source: str | None = None
    world: bool = False  # a world stimulus: carries its own weights
    weights: np.ndarray | None = None  # (E,) for world stimuli
    loc: Location | None = None


@dataclass(slots=True)
class PerceptionSettings:
    """Contagion: who sees a neighbour's action, and how far a reaction wave travels."""

    enabled: bool = True
    radius: float = 3.0
    refractory: float = 2.0  # s during which a character ignores perceived actions
    max_hops: int = 3  # reactions to reactions to ... a scripted stimulus


@dataclass(slots=True)
class IdleSettings:
    enabled: bool = True
    hop_interval: float = 1.5
    hold: float = 0.6


#: How a face returns to neutral from an onset (``FaceSettings.returns``).
RETURNS = ("reversed", "synthesised")


@dataclass(slots=True)
class FaceSettings:
    """How reactions play: peak hold before returning to neutral, synthesis budget."""

    hold: float = 1.0  # s at the peak before the return to neutral
    variation: bool = True
    max_clips_per_tick: int = 64  # extra requests wait for the next tick
    variants: int = 4  # distinct clips cached per (label, start nodes)
    burst_variants: int = 64  # ... when many faces ask for it in one tick
    region_lag: float = 0.2  # s: most a region of a face starts after the others (0: off)
    lag_patterns: int = 16  # lag patterns the faces sharing a clip in one tick take in turn
    returns: str = "reversed"  # an onset's return to neutral: played backwards, or synthesised
    max_versions_per_tick: int = 64  # versions, restarts, returns made from stored frames


@dataclass(slots=True)
class Scene:
    """A whole scene, validated."""

    path: Path
    name: str
    seed: int
    tick_rate: float
    duration: float
    database: DatabaseSettings
    emotions: tuple[str, ...]
    mindmaps: dict[str, Any]  # name -> sim.behaviour.mindmap.MindMap
    characters: list[CharacterSpec]
    crowds: list[CrowdSpec]
    contexts: list[Zone]
    perception: PerceptionSettings
    idle: IdleSettings
    face: FaceSettings
    world_stimuli: dict[str, np.ndarray]  # name -> (E,) weights
    events: list[EventSpec]
    life: LifeConfig = field(default_factory=LifeConfig)
    depth: float = 0.0  # view: faces at the back row drawn this much smaller (0..0.8)

    @property
    def n_characters(self) -> int:
        return len(self.characters) + sum(c.count for c in self.crowds)
