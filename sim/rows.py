"""Who each row is, without a Python object per character: rows come in blocks.

A scene's rows are its named characters (a block of one row each, in scene order),
then each generated crowd (one block of ``count`` rows). Everything a crowd member
is apart from its table columns (its name, crowd, mind map name, affection) follows
from its block and its place in it, so a million-member crowd costs one block, and
names are made when asked for (the same strings as ``sim.names.crowd_member_name``).
"""

from __future__ import annotations

import bisect
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, overload

import numpy as np

from sim.names import crowd_member_name, member_of


@dataclass(frozen=True, slots=True)
class RowBlock:
    """Rows ``start:stop``: one named character (``crowd`` None) or a whole crowd.

    Attributes
    ----------
    name : the character's name, or the crowd's.
    mindmap : its mind map's name.
    affection : source name -> (E,) weights, shared by every row of the block.
    """

    start: int
    stop: int
    name: str
    crowd: str | None
    mindmap: str
    affection: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def count(self) -> int:
        return self.stop - self.start

    @property
    def rows(self) -> slice | int:
        """The block's row (a named character) or rows (a crowd), as table indices."""
        return self.start if self.crowd is None else slice(self.start, self.stop)

    def name_of(self, row: int) -> str:
        if self.crowd is None:
            return self.name
        return crowd_member_name(self.crowd, row - self.start, self.count)


class Rows:
    """The blocks of a world's rows, and lookups by row and by name."""

    def __init__(self, blocks: Sequence[RowBlock]) -> None:
        self.blocks = tuple(blocks)
        self._starts = [b.start for b in self.blocks]
        self.n = self.blocks[-1].stop if self.blocks else 0
        self._named = {b.name: b.start for b in self.blocks if b.crowd is None}
        self._crowds: dict[str, RowBlock] = {b.crowd: b for b in self.blocks if b.crowd}
        self.names = RowNames(self)

    def block_of(self, row: int) -> RowBlock:
        """The block holding ``row`` (0 <= row < n)."""
        if not 0 <= row < self.n:
            raise IndexError(f"row {row} out of range (0..{self.n - 1})")
        return self.blocks[bisect.bisect_right(self._starts, row) - 1]

    def row_of(self, name: str) -> int:
        """The row of the character called ``name``; KeyError if none is."""
        row = self._named.get(name)
        if row is not None:
            return row
        crowd = member_of(name, {k: b.count for k, b in self._crowds.items()})
        if crowd is None:
            raise KeyError(name)
        block = self._crowds[crowd]
        return block.start + int(name.rpartition("-")[2]) - 1

    def crowd_rows(self, crowd: str) -> np.ndarray:
        """Rows (sorted, int64) of the members of the generated crowd ``crowd``."""
        block = self._crowds.get(crowd)
        return np.zeros(0, np.int64) if block is None else np.arange(block.start, block.stop)

    def crowd_of(self) -> list[str]:
        """Each row's crowd name, "" for named characters."""
        out: list[str] = []
        for b in self.blocks:
            out.extend([b.crowd or ""] * b.count)
        return out

    def crowd_names(self) -> np.ndarray:
        """(N,) str array of ``crowd_of`` (the dtype ``np.array(crowd_of())`` has)."""
        if not self.blocks:
            return np.array([], str)
        labels = np.array([b.crowd or "" for b in self.blocks])
        return np.repeat(labels, [b.count for b in self.blocks])

    def per_row(self, values: Sequence[Any], dtype: Any) -> np.ndarray:
        """(N,) array of one value per block, repeated over the block's rows."""
        return np.repeat(np.asarray(values, dtype), [b.count for b in self.blocks])


class RowNames(Sequence[str]):
    """Every row's name, made when asked for (a list of a million names is 70 MB)."""

    def __init__(self, rows: Rows) -> None:
        self._rows = rows

    def __len__(self) -> int:
        return self._rows.n

    @overload
    def __getitem__(self, i: int) -> str: ...
    @overload
    def __getitem__(self, i: slice) -> list[str]: ...
    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        i = int(i)
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(f"name index {i} out of range")
        return self._rows.block_of(i).name_of(i)

    def __iter__(self) -> Iterator[str]:
        for b in self._rows.blocks:
            if b.crowd is None:
                yield b.name
            else:
                width = max(len(str(b.count)), 3)  # crowd_member_name's rule, unrolled
                yield from (f"{b.crowd}-{k:0{width}d}" for k in range(1, b.count + 1))

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and self.index(name) >= 0

    def index(self, name: str, *_: Any) -> int:  # type: ignore[override]
        """The row called ``name``, -1 when none is (a lookup, not a scan)."""
        try:
            return self._rows.row_of(name)
        except KeyError:
            return -1

    def __eq__(self, other: object) -> bool:
        if isinstance(other, RowNames | list | tuple):
            return len(other) == len(self) and all(a == b for a, b in zip(self, other, strict=True))
        return NotImplemented

    def __repr__(self) -> str:
        return f"RowNames({len(self)} names)"


class Sparse(Sequence[Any]):
    """Row -> an object made on first use by ``make(row)`` and kept (sparse state)."""

    def __init__(self, n: int, make) -> None:
        self._n, self._make = n, make
        self.made: dict[int, Any] = {}

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, row):  # type: ignore[override]
        row = int(row)
        got = self.made.get(row)
        if got is None:
            if not 0 <= row < self._n:
                raise IndexError(f"row {row} out of range")
            got = self.made[row] = self._make(row)
        return got


class PerBlock(Sequence[Any]):
    """Row -> the object its block holds (``objects[k]`` for block ``k``)."""

    def __init__(self, rows: Rows, objects: Sequence[Any]) -> None:
        self._rows, self._objects = rows, list(objects)
        self._index = {id(b): k for k, b in enumerate(rows.blocks)}

    def __len__(self) -> int:
        return self._rows.n

    def __getitem__(self, row):  # type: ignore[override]
        return self._objects[self._index[id(self._rows.block_of(int(row)))]]

    def __iter__(self) -> Iterator[Any]:
        for b, obj in zip(self._rows.blocks, self._objects, strict=True):
            yield from [obj] * b.count


class ByRow(Sequence[Any]):
    """Row -> ``get(row)``, made each time it is asked for (nothing kept per row)."""

    def __init__(self, n: int, get) -> None:
        self._n, self._get = n, get

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, row):  # type: ignore[override]
        row = int(row)
        if not 0 <= row < self._n:
            raise IndexError(f"row {row} out of range")
        return self._get(row)
