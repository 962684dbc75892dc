"""What the crowd needs from a face synthesiser and from idle motion (typed seams).

``sim.motion.synth.Synthesizer`` is the ``ClipSource`` and ``sim.motion.idle.IdleMotion``
the ``IdleSource`` of a real world; tests plug in the small exact fakes of
``tests/fakes.py``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

from sim.motion.clip import Clip


@runtime_checkable
class ClipSource(Protocol):
    """Makes the clips the ``SynthesisSystem`` plays.

    Attributes
    ----------
    n_landmarks : L, landmarks per face.
    neutral : ndarray, shape (L, 2), float32, the face every character starts with.
    """

    n_landmarks: int
    neutral: np.ndarray

    def source_nodes(self) -> dict[str, int]:
        """Region -> the neutral source node, in region order (every face starts there)."""
        ...

    def clip(
        self,
        to_label: str,
        rng: np.random.Generator,
        *,
        start: Mapping[str, int] | None = None,
        variation: bool = True,
    ) -> Clip:
        """From ``start`` (region -> node) to a peak of ``to_label``."""
        ...

    def hint(
        self,
        to_label: str,
        rng: np.random.Generator,
        *,
        start: Mapping[str, int] | None = None,
        fraction: float = 0.35,
        variation: bool = True,
    ) -> Clip:
        """The first ``fraction`` of the way to ``to_label`` (a decay hint)."""
        ...

    def to_neutral(
        self, start: Mapping[str, int], rng: np.random.Generator, *, variation: bool = True
    ) -> Clip:
        """From ``start`` back to the neutral source."""
        ...


@runtime_checkable
class IdleSource(Protocol):
    """Moves the faces that play no clip (``IdleSystem``); its state is a columnar table."""

    def start(self, nodes: dict[str, np.ndarray], rng: np.random.Generator) -> Any:
        """State of n faces at rest on ``nodes`` (region -> (n,) nodes)."""
        ...

    def set_nodes(self, state: Any, rows: np.ndarray, nodes: dict[str, np.ndarray]) -> None:
        """Put ``rows`` at rest on ``nodes`` (their new anchors)."""
        ...

    def advance(
        self,
        state: Any,
        mask: np.ndarray,
        dt: float,
        rng: np.random.Generator,
        *,
        anchor: np.ndarray,
    ) -> None:
        """Move the faces of ``mask`` (n,) on by ``dt`` s around ``anchor`` (R, n)."""
        ...

    def write_poses(self, state: Any, out: np.ndarray, mask: np.ndarray) -> None:
        """Write the poses of ``mask`` (n,) faces into ``out`` (n, L, 2)."""
        ...
