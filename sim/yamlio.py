"""Line-aware YAML: a SafeLoader that remembers where every node came from.

``load_yaml`` returns plain containers subclassed to carry positions: ``YMap`` (a dict
with ``.loc``, ``.key_loc[key]`` and ``.value_loc[key]``) and ``YList`` (a list with
``.loc`` and ``.item_loc[i]``). Scalars are plain Python values; their position is
found through the container that holds them. Duplicate keys are an error. Every
position is a ``sim.errors.Location`` (1-based line and column).

``Fields`` reads one mapping with typed accessors that raise ``SceneError`` (or a
caller-chosen subclass) naming ``file:line:col``, what was expected and what came.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import yaml

from sim.errors import InputError, Location, SceneError
from sim.limits import MAX_YAML_BYTES, MAX_YAML_DEPTH
from sim.names import quoted, shorten


class YMap(dict):
    """A YAML mapping with source positions."""

    loc: Location
    key_loc: dict[Any, Location]
    value_loc: dict[Any, Location]


class YList(list):
    """A YAML sequence with source positions."""

    loc: Location
    item_loc: list[Location]


def _loc(file: str, mark: yaml.Mark) -> Location:
    return Location(file, mark.line + 1, mark.column + 1)


def _make_loader(file: str, error: type[InputError]) -> type[yaml.SafeLoader]:
    class LineLoader(yaml.SafeLoader):
        depth = 0

        def compose_node(self, parent: Any, index: Any) -> Any:
            # PyYAML composes and constructs recursively: stop deep nesting before
            # Python's recursion limit does (with a traceback)
            self.depth += 1
            try:
                if self.depth > MAX_YAML_DEPTH:
                    raise error(
                        f"nesting deeper than {MAX_YAML_DEPTH} levels",
                        _loc(file, self.peek_event().start_mark),
                    )
                return super().compose_node(parent, index)
            finally:
                self.depth -= 1

    def construct_map(loader: yaml.SafeLoader, node: yaml.MappingNode) -> YMap:
        loader.flatten_mapping(node)
        out = YMap()
        out.loc = _loc(file, node.start_mark)
        out.key_loc, out.value_loc = {}, {}
        for key_node, value_node in node.value:
            key = loader.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                raise error(
                    "mapping keys must be scalars", _loc(file, key_node.start_mark)
                ) from None
            if key in out:
                raise error(
                    f"duplicate key {quoted(key)} (first at line {out.key_loc[key].line})",
                    _loc(file, key_node.start_mark),
                )
            out[key] = loader.construct_object(value_node, deep=True)
            out.key_loc[key] = _loc(file, key_node.start_mark)
            out.value_loc[key] = _loc(file, value_node.start_mark)
        return out

    def construct_list(loader: yaml.SafeLoader, node: yaml.SequenceNode) -> YList:
        out = YList(loader.construct_object(child, deep=True) for child in node.value)
        out.loc = _loc(file, node.start_mark)
        out.item_loc = [_loc(file, child.start_mark) for child in node.value]
        return out

    LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, construct_map)
    LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, construct_list)
    return LineLoader


def loads_yaml(text: str, file: str = "<string>", error: type[InputError] = SceneError) -> Any:
    """Parse YAML text with positions; syntax errors become ``error`` with file:line:col."""
    try:
        return yaml.load(text, Loader=_make_loader(file, error))  # noqa: S506 (SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = _loc(file, mark) if mark is not None else Location(file)
        raise error(f"invalid YAML: {exc.problem or exc.context}", where) from None
    except yaml.reader.ReaderError as exc:  # a NUL or other unprintable character
        where = Location(file, _line_of(text, exc.position), 0)
        raise error(f"invalid YAML: unprintable character {quoted(exc.character)}", where) from None
    except yaml.YAMLError as exc:
        raise error(f"invalid YAML: {one_line(exc)}", Location(file)) from None


def _line_of(text: str, position: int) -> int:
    return text.count("\n", 0, position) + 1


def load_yaml(
    path: str | Path, error: type[InputError] = SceneError, max_bytes: int = MAX_YAML_BYTES
) -> Any:
    """Read and parse a YAML file of at most ``max_bytes`` with positions (``loads_yaml``)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise error("file not found", str(path)) from None
    except OSError as exc:
        raise error(f"cannot read file: {one_line(exc)}", str(path)) from None
    if len(data) > max_bytes:
        raise error(
            f"file is larger than the limit of {max_bytes / 2**20:g} MiB for a YAML file",
            str(path),
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"cannot read file: not UTF-8 text (byte {exc.start})", str(path)) from None
    return loads_yaml(text, str(path), error)


def one_line(exc: BaseException) -> str:
    """An exception's message on one line, cut to a readable length."""
    return shorten(" ".join(str(exc).split()), 200)


_TIME = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(ms|s|ticks?)?\s*$")


def parse_time(value: Any, tick_rate: float | None) -> float:
    """Seconds from ``2s``, ``500ms``, ``12 ticks`` / a bare integer (ticks), or a float (s).

    Raises ``ValueError`` with a reason (callers attach the position). A bare integer
    means ticks and needs ``tick_rate``; negative times are refused.
    """
    if isinstance(value, bool):
        raise ValueError(f"expected a time like 2s, 500ms or 12 ticks, got {quoted(value)}")
    if isinstance(value, int):
        if tick_rate is None:
            raise ValueError(f"a bare number means ticks; write {value}s for seconds")
        unit, number = "ticks", float(value)
    elif isinstance(value, float):
        unit, number = "s", value
    elif isinstance(value, str) and (m := _TIME.match(value)):
        number, unit = float(m.group(1)), m.group(2) or "s"
    else:
        raise ValueError(f"expected a time like 2s, 500ms or 12 ticks, got {quoted(value)}")
    if not math.isfinite(number):
        raise ValueError(f"expected a finite time, got {quoted(value)}")
    if number < 0:
        raise ValueError(f"time must not be negative, got {quoted(value)}")
    if unit == "ms":
        return number / 1000.0
    if unit.startswith("tick"):
        if tick_rate is None:
            raise ValueError("a time in ticks needs the scene's tick rate")
        return number / tick_rate
    return number


class Fields:
    """Typed, position-aware reading of one YAML mapping.

    >>> f = Fields(node, "character")        # node is a YMap
    >>> name = f.str("name")
    >>> radius = f.float("radius", default=2.0, min=0.0)
    >>> f.done()                              # unknown keys are an error
    """

    def __init__(
        self,
        node: Any,
        what: str,
        error: type[InputError] = SceneError,
        where: Location | None = None,
    ) -> None:
        self.error = error
        self.what = what
        if not isinstance(node, dict):
            raise error(f"{what}: expected a mapping, got {type_name(node)}", where)
        self.node = node
        self.loc: Location | None = getattr(node, "loc", where)
        self.used: set[Any] = set()

    def key_loc(self, key: Any) -> Location | None:
        return getattr(self.node, "key_loc", {}).get(key, self.loc)

    def value_loc(self, key: Any) -> Location | None:
        return getattr(self.node, "value_loc", {}).get(key, self.loc)

    def fail(self, key: Any, message: str) -> InputError:
        """An error positioned at ``key``'s value (or the mapping), to raise."""
        return self.error(message, self.value_loc(key) if key in self.node else self.loc)

    def has(self, key: str) -> bool:
        return key in self.node

    def raw(self, key: str, default: Any = ..., required: bool = False) -> Any:
        self.used.add(key)
        if key not in self.node:
            if default is ... or required:
                raise self.error(f"{self.what}: missing required key {quoted(key)}", self.loc)
            return default
        return self.node[key]

    def str(self, key: str, default: Any = ..., choices: Iterable[str] | None = None) -> Any:
        value = self.raw(key, default)
        if key not in self.node:
            return value
        if not isinstance(value, str):
            raise self.fail(key, f"{key}: expected a string, got {type_name(value)}")
        if choices is not None and value not in (choices := tuple(choices)):
            raise self.fail(
                key, f"{key}: expected one of {', '.join(choices)}, got {quoted(value)}"
            )
        return value

    def float(
        self,
        key: str,
        default: Any = ...,
        min: float | None = None,
        max: float | None = None,
        min_exclusive: bool = False,
    ) -> Any:
        value = self.raw(key, default)
        if key not in self.node:
            return value
        return check_number(value, lambda m: self.fail(key, f"{key}: {m}"), min, max, min_exclusive)

    def int(self, key: str, default: Any = ..., min: int | None = None) -> Any:
        value = self.raw(key, default)
        if key not in self.node:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"{key}: expected an integer, got {type_name(value)}")
        if min is not None and value < min:
            raise self.fail(key, f"{key}: expected an integer >= {min}, got {value}")
        return value

    def bool(self, key: str, default: Any = ...) -> Any:
        value = self.raw(key, default)
        if key in self.node and not isinstance(value, bool):
            raise self.fail(key, f"{key}: expected true or false, got {type_name(value)}")
        return value

    def time(
        self, key: str, default: Any = ..., tick_rate: float | None = None, positive: bool = False
    ) -> Any:
        value = self.raw(key, default)
        if key not in self.node:
            return value
        try:
            seconds = parse_time(value, tick_rate)
        except ValueError as exc:
            raise self.fail(key, f"{key}: {exc}") from None
        if positive and seconds <= 0:
            raise self.fail(key, f"{key}: expected a time > 0, got {quoted(value)}")
        return seconds

    def map(self, key: str, default: Any = ...) -> Any:
        value = self.raw(key, default)
        if key in self.node and not isinstance(value, dict):
            raise self.fail(key, f"{key}: expected a mapping, got {type_name(value)}")
        return value

    def list(self, key: str, default: Any = ...) -> Any:
        value = self.raw(key, default)
        if key in self.node and not isinstance(value, list):
            raise self.fail(key, f"{key}: expected a list, got {type_name(value)}")
        return value

    def sub(self, key: str, what: str | None = None) -> Fields:
        """``Fields`` over the mapping under ``key`` (required)."""
        return Fields(self.map(key), what or f"{self.what}.{key}", self.error, self.value_loc(key))

    def done(self) -> None:
        """Raise on the first key that no accessor asked for."""
        for key in self.node:
            if key not in self.used:
                known = ", ".join(sorted(str(k) for k in self.used)) or "none"
                raise self.error(
                    f"{self.what}: unknown key {quoted(key)} (known: {known})", self.key_loc(key)
                )


def check_number(
    value: Any,
    fail: Callable[[str], InputError],
    min: float | None = None,
    max: float | None = None,
    min_exclusive: bool = False,
) -> float:
    """Return ``value`` as float if it is a number in range, else raise ``fail(reason)``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise fail(f"expected a number, got {type_name(value)}")
    value = float(value)
    if value != value or value in (float("inf"), float("-inf")):
        raise fail(f"expected a finite number, got {value}")
    if min is not None and (value <= min if min_exclusive else value < min):
        raise fail(f"expected a number {'>' if min_exclusive else '>='} {min:g}, got {value:g}")
    if max is not None and value > max:
        raise fail(f"expected a number <= {max:g}, got {value:g}")
    return value


def type_name(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, bool):
        return f"{str(value).lower()} (a boolean)"
    if isinstance(value, str):
        return f"the string {quoted(value)}"
    return f"{quoted(value)} ({type(value).__name__})"
