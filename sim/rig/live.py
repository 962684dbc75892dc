"""A World that publishes its faces after every tick (``view --stream``).

``StreamingWorld`` wraps a World: ``step()`` runs the tick, then hands the poses to a
``stream.Publisher`` (which never blocks); everything else is the World's. The viewer
and commands use it where they would use the World, so they need not know streams.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.rig.stream import Publisher


def world_neutral(world: Any) -> np.ndarray:
    """The faces at rest the AU solver measures from: the graphs' mean neutral."""
    neutral = getattr(getattr(world, "graphs", None), "neutral", None)
    return np.asarray(world.poses[0] if neutral is None else neutral, dtype=np.float64)


class StreamingWorld:
    """``world`` whose every ``step()`` is published on ``publisher``."""

    def __init__(self, world: Any, publisher: Publisher) -> None:
        self._world = world
        self._publisher = publisher

    def step(self) -> None:
        self._world.step()
        w = self._world
        self._publisher.publish(w.time, w.tick, list(w.names), w.poses)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._world, name)
