"""Columns made the first time they are read (identities, their head scale)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


class MadeOnRead:
    """A column ``make(table)`` makes at its first read, then a plain attribute.

    The value lives in the instance's ``__dict__`` under the column's own name, so
    ``sim.tables.columns`` (and ``Tables.nbytes``) see the column only once it exists:
    a world nobody reads holds none of it. Assigning sets it, as for any column.
    """

    def __init__(self, make: Callable[[Any], Any]) -> None:
        self.make = make
        self.name = ""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, table: Any, owner: type | None = None) -> Any:
        if table is None:
            return self
        d = table.__dict__
        value = d.get(self.name)
        if value is None:
            value = d[self.name] = self.make(table)
        return value

    def __set__(self, table: Any, value: Any) -> None:
        table.__dict__[self.name] = value

    def made(self, table: Any) -> bool:
        """Whether ``table``'s column exists yet."""
        return table.__dict__.get(self.name) is not None
