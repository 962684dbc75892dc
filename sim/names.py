"""The one rule for names that can become file names (characters, crowds, scenes, mind maps).

A character's name becomes ``csv/NAME.csv``, a scene's name ``NAME.png`` and
``NAME.mp4``; so every such name is checked where it is read (with the file:line:col of
the YAML value) and nothing later joins an unchecked name to a path. A safe name is a
portable file name: 1-64 characters, no path separators, no characters Windows or macOS
refuse (``: * ? " < > |``), no control characters, not hidden (leading ``.``, which also
rules out ``.`` and ``..``), no leading or trailing space, no trailing ``.``, and not a
reserved device name (``CON``, ``NUL``, ``COM1``, ... with or without an extension).
"""

from __future__ import annotations

import re
import unicodedata
from pathlib import Path

MAX_NAME_CHARS = 64
_FORBIDDEN = set('/\\:*?"<>|')
_RESERVED = re.compile(r"^(con|prn|aux|nul|com[0-9¹²³]|lpt[0-9¹²³])(\..*)?$", re.IGNORECASE)


def name_problem(name: object) -> str | None:
    """Why ``name`` cannot be used as a file name, or None when it can."""
    if not isinstance(name, str):
        return "expected a string"
    if not name.strip():
        return "expected a non-empty name"
    if len(name) > MAX_NAME_CHARS:
        return f"a name must be at most {MAX_NAME_CHARS} characters, got {len(name)}"
    for ch in name:
        if ch in _FORBIDDEN:
            return f"a name must not contain {ch!r} (it becomes a file name)"
        if unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp"):
            return f"a name must not contain the control character {ch!r}"
    if name.startswith("."):
        return "a name must not start with '.' (it becomes a file name)"
    if name != name.strip():
        return "a name must not start or end with a space"
    if name.endswith("."):
        return "a name must not end with '.'"
    if _RESERVED.match(name):
        return f"{name!r} is a reserved device name on Windows"
    return None


def safe_join(folder: Path, name: str, suffix: str = "") -> Path:
    """``folder / (name + suffix)``, refusing a name that fails ``name_problem``.

    The loaders already refused such names with file:line:col; this is the last guard
    where a name meets a path, so a programming error cannot write outside ``folder``.
    """
    problem = name_problem(name)
    if problem is not None:
        raise ValueError(f"unsafe file name {shorten(name)!r}: {problem}")
    return folder / f"{name}{suffix}"


def crowd_member_name(crowd: str, index: int, count: int) -> str:
    """The name of member ``index`` (0-based) of a crowd of ``count``: ``mob-001``.

    The same rule as ``sim.world`` (tested against it): numbers are zero-padded to the
    width of ``count``, at least 3 digits.
    """
    return f"{crowd}-{index + 1:0{max(len(str(count)), 3)}d}"


def member_of(name: str, crowds: dict[str, int]) -> str | None:
    """The crowd (of ``crowds``: name -> count) one of whose members is called ``name``."""
    prefix, sep, digits = name.rpartition("-")
    if not sep or not digits.isascii() or not digits.isdigit() or prefix not in crowds:
        return None
    count = crowds[prefix]
    index = int(digits) - 1
    if 0 <= index < count and crowd_member_name(prefix, index, count) == name:
        return prefix
    return None


def shorten(value: object, limit: int = 80) -> str:
    """``str(value)`` cut to about ``limit`` characters (error messages never echo more)."""
    text = str(value)
    if len(text) <= limit:
        return text
    return f"{text[: limit - 20]}...({len(text)} characters)"


def quoted(value: object, limit: int = 80) -> str:
    """``repr(value)`` cut to about ``limit`` characters, for error messages."""
    return shorten(repr(value), limit)
