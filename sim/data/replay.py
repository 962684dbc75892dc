"""Big normal draws replayed block by block instead of kept.

A million faces draw about 160 million normals: kept, they are 1.3 GB of float64
touched once. ``ReplayedNormals`` draws them in the generator's order (so the
generator ends where one-shot draws leave it), keeping only the generator's state at
the start of each block of each array; ``block(k)`` draws block ``k`` again, bit for
bit the rows ``k * size .. (k + 1) * size`` of the one-shot arrays.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class ReplayedNormals:
    """``rng.normal(0, sd, (n, *shape))`` for each ``(name, sd, shape)`` of ``draws``, in order.

    Parameters
    ----------
    rng : advanced past every draw, as the one-shot draws would.
    n : rows (faces).
    draws : (name, sd, per-row shape), in draw order.
    size : rows per block.
    """

    def __init__(
        self,
        rng: np.random.Generator,
        n: int,
        draws: Sequence[tuple[str, float, tuple[int, ...]]],
        size: int,
    ) -> None:
        self.n, self.size = int(n), max(1, int(size))
        self.draws = tuple(draws)
        self.blocks = -(-self.n // self.size)
        self._states: list[list[dict]] = []  # per draw, per block
        widest = max((int(np.prod(s)) for _, _, s in self.draws), default=0)
        scratch = np.empty(self.size * widest)
        for _, _, shape in self.draws:
            states = []
            for a in range(0, self.n, self.size):
                states.append(rng.bit_generator.state)
                k = min(self.size, self.n - a)
                rng.standard_normal(out=scratch[: k * int(np.prod(shape))])
            self._states.append(states)
        self._replay = np.random.Generator(type(rng.bit_generator)())

    def rows(self, k: int) -> slice:
        """The rows block ``k`` covers."""
        return slice(k * self.size, min(self.n, (k + 1) * self.size))

    def block(self, k: int) -> dict[str, np.ndarray]:
        """Name -> float64 ``(rows, *shape)`` of block ``k`` (fresh arrays)."""
        rows = self.rows(k)
        m = rows.stop - rows.start
        out = {}
        for (name, sd, shape), states in zip(self.draws, self._states, strict=True):
            self._replay.bit_generator.state = states[k]
            z = self._replay.standard_normal((m, *shape))
            z *= sd  # rng.normal(0, sd) is sd * standard normal: the same bits
            out[name] = z
        return out
