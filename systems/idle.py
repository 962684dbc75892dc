"""IdleSystem: faces with no clip playing hop between same-label graph nodes."""

from __future__ import annotations

import esper
import numpy as np

from sim.pools import PLAYING, CrowdPools


class IdleLink:
    """The crowd's ``IdleMotion`` and its columnar state, as one resource.

    Playback hands a finished clip's end nodes over with ``set_nodes``.
    """

    def __init__(self, motion, nodes: dict[str, np.ndarray], rng: np.random.Generator) -> None:
        self.motion = motion
        self.state = motion.start({r: v.copy() for r, v in nodes.items()}, rng)

    def set_nodes(self, rows: np.ndarray, nodes: dict[str, np.ndarray]) -> None:
        """Re-anchor ``rows`` (k,) at ``nodes`` (region -> (k,) node ids)."""
        self.motion.set_nodes(self.state, np.asarray(rows, np.int64), nodes)


class IdleSystem(esper.Processor):
    """Advance idle motion of every face not playing a clip; write their poses."""

    def __init__(self, pools: CrowdPools, link: IdleLink, rng: np.random.Generator) -> None:
        self.pools, self.link, self.rng = pools, link, rng

    def process(self, dt: float) -> None:
        mask = self.pools.state != PLAYING
        if not mask.any():
            return
        self.link.motion.advance(self.link.state, mask, dt, self.rng)
        self.link.motion.write_poses(self.link.state, self.pools.pose, mask)
