"""One error hierarchy for the whole project.

Everything a user can cause (a bad file, flag or YAML key) raises an ``InputError``
subclass, which the CLI prints as one line and turns into exit code 2. Messages say
where (``file:line:col`` when known), what was expected and what was found.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True, slots=True)
class Location:
    """A place in an input file; ``line`` and ``column`` are 1-based (0 = unknown)."""

    file: str
    line: int = 0
    column: int = 0

    def __str__(self) -> str:
        if self.line and self.column:
            return f"{self.file}:{self.line}:{self.column}"
        if self.line:
            return f"{self.file}:{self.line}"
        return self.file


class CrowdfaceError(Exception):
    """Base of every error crowdface raises on purpose."""

    exit_code = 1


class InputError(CrowdfaceError, ValueError):
    """Bad input from the user: a file, flag or key. CLI exit code 2.

    ``where`` is where the bad input sits for a user: a file (``Location`` with
    line and column when known) or a command-line flag. ``param`` is the name of the
    library parameter it came through (``label``, ``start``, ``hold_s``): commands map
    it to their flag (``at_flag``); without a ``where`` the message starts with it.
    """

    exit_code = 2

    def __init__(
        self,
        message: str,
        where: Location | str | Path | None = None,
        *,
        param: str | None = None,
    ) -> None:
        self.message = message
        self.where = where
        self.param = param
        prefix = where if where is not None else param
        super().__init__(f"{prefix}: {message}" if prefix is not None else message)

    def at_flag(self, flag: str) -> InputError:
        """The same error (same class, same parameter) located at command-line ``flag``."""
        return type(self)(self.message, flag, param=self.param)


class DatabaseError(InputError):
    """A motion database (files, SPEC string or contents) is unusable."""


class GraphFileError(InputError):
    """A motion graph file is missing, damaged, of another format version, or unsafe."""


class SynthesisError(InputError):
    """A synthesis request cannot be met (unknown label, unknown node, ...)."""


class SceneError(InputError):
    """A scene file (YAML) is invalid."""


class MindMapError(SceneError):
    """A mind map (inline in a scene or in its own YAML file) is invalid."""


class BakeError(InputError):
    """A bake cannot go on: extra missing, scheduler unreachable, store full or foreign."""


class ViewerError(CrowdfaceError):
    """No display or no EGL: the viewer cannot start. CLI exit code 2."""

    exit_code = 2


class DataWarning(UserWarning):
    """Suspect but usable input (a clip that never leaves neutral, an apex that disagrees
    with its label): the CLI prints one ``crowdface: warning:`` line on stderr."""
