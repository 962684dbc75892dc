"""PerceptionSystem: actions performed last tick -> stimuli for the performers' neighbours."""

from __future__ import annotations

from operator import itemgetter

import esper
import numpy as np
from scipy.spatial import cKDTree

from sim.behaviour.neighbours import Neighbours
from sim.scene.schema import PerceptionSettings
from sim.tables import ContagionTable, PlacementTable
from sim.tick import Clock, StimulusBatch, TickQueues

_row = itemgetter(0)  # of a (row, action) performance


class PerceptionSystem(esper.Processor):
    """Everyone within the performer's perception radius perceives its action.

    The performer is the source, so affection applies and a receiver that does not
    know the action copies it from the performer's mind map. A receiver perceives at
    most one action per tick and none for ``refractory`` seconds after one; a wave of
    reactions travels at most ``max_hops`` reactions from a scripted stimulus.

    Parameters
    ----------
    tree : the world's spatial index over ``placement.position`` (None for no characters).
    """

    READS = frozenset(
        {"placement.position", "placement.radius", "contagion.hop", "contagion.last_perceived"}
    )
    WRITES = frozenset({"contagion.last_perceived"})

    def __init__(
        self,
        placement: PlacementTable,
        contagion: ContagionTable,
        clock: Clock,
        queues: TickQueues,
        settings: PerceptionSettings,
        tree: cKDTree | None,
    ) -> None:
        self.placement, self.contagion = placement, contagion
        self.clock, self.queues, self.settings = clock, queues, settings
        self.tree = tree
        self.neighbours: Neighbours | None = None  # made at the first performance
        self._first: np.ndarray | None = None  # (N,) int32 scratch: a receiver's first pair

    def process(self, dt: float) -> None:
        performed, self.queues.performed = self.queues.performed, []
        if not performed or not self.settings.enabled or self.tree is None:
            return
        pl, c, s = self.placement, self.contagion, self.settings
        rows = np.fromiter(map(_row, performed), np.int64, len(performed))
        by_row = rows.argsort(kind="stable")  # never rely on arrival order
        rows = rows.take(by_row)
        hops = c.hop.take(rows) + 1  # int16, as the column
        keep = hops <= s.max_hops
        if keep.all():
            kept = by_row.tolist()
        elif keep.any():
            kept = by_row[keep].tolist()
            rows, hops = rows[keep], hops[keep]
        else:
            return
        distinct: dict[str, int] = {}  # action name -> index, in first-use order
        name = np.fromiter(
            (distinct.setdefault(performed[k][1], len(distinct)) for k in kept),
            np.int64,
            len(kept),
        )
        if self.neighbours is None:
            self.neighbours = Neighbours(self.tree, pl.position, pl.radius)
        now = self.clock.time
        # Every (performer, neighbour) pair at once, performers in row order and each
        # one's neighbours ascending: a free neighbour is claimed by the first
        # performer that reaches it, as a loop over performers would.
        lens, recv = self.neighbours.of(rows)
        src = np.arange(len(rows)).repeat(lens)
        # (a performer is not its own neighbour)
        ok = ((now - c.last_perceived.take(recv)) >= s.refractory).nonzero()[0]
        if not len(ok):
            return
        claim = recv.take(ok)
        if len(claim) > 1024:  # a blast's thousands: no sort
            win = ok[self.first_claims(claim)]
        else:  # a tick's few: sorting them costs less than the scatters
            order = claim.argsort(kind="stable")  # each receiver's first claim
            sorted_claim = claim[order]
            first = np.empty(len(order), bool)
            first[0] = True
            np.not_equal(sorted_claim[1:], sorted_claim[:-1], out=first[1:])
            win = ok[order[first]]
            win.sort()
        targets, who = recv[win], src[win]
        c.last_perceived[targets] = now
        self.queues.stimuli.append(
            StimulusBatch(targets, list(distinct), name[who], rows[who], hops[who])
        )

    def first_claims(self, claim: np.ndarray) -> np.ndarray:
        """Mask (k,) of the claims ``claim`` (k,) (receiver rows, in pair order) that
        are their receiver's first: the least pair index that names it."""
        pair = np.arange(len(claim), dtype=np.int32)
        first = self._first
        if first is None or len(first) != len(self.placement.radius):
            first = self._first = np.zeros(len(self.placement.radius), np.int32)
        first[claim] = len(claim)  # more than any pair index
        np.minimum.at(first, claim, pair)
        return first.take(claim) == pair
