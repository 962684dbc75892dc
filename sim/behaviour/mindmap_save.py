"""Saving an edited mind map back to its YAML file, keeping everything not edited.

Only the *differences* between the loaded map and the edited one are written, into a
round-trip (ruamel.yaml) tree of the file, so the user's comments, key order, flow or
block style and untouched lines stay as they were. ruamel.yaml is used only here, for
writing (the optional extra ``edit``); loading stays on ``sim.yamlio``. The new text is
parsed back with the project's loader and must give exactly the edited map before it
replaces the file (atomically: a failed save leaves the old file).

Where the map lives (``locate``): a mind map file is saved in place; a map inline in a
scene is saved inline; ``{include: file}`` is saved to that file (it must stay in the
scene's folder). An include with overrides beside it is refused: an override cannot
express a removal.
"""

from __future__ import annotations

import difflib
import io
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sim.atomic import atomic_path
from sim.behaviour.mindmap_edit import MindMapEditor, Spec, to_spec, yaml_value
from sim.behaviour.mindmap_yaml import parse_mindmap
from sim.data.labels import LABELS
from sim.errors import InputError, MindMapError
from sim.yamlio import load_yaml, loads_yaml

EXTRA_HINT = "saving mind maps needs ruamel.yaml: pip install 'crowdface[edit]'"


@dataclass(frozen=True)
class SaveTarget:
    """Where a map is written: ``file`` and the keys from its top to the map's mapping."""

    file: Path
    keys: tuple[str, ...] = ()


def locate(path: str | Path, name: str) -> SaveTarget:
    """Where mind map ``name`` loaded from ``path`` (a mind map file or a scene) lives."""
    path = Path(path)
    root = load_yaml(path, MindMapError)
    if not (isinstance(root, dict) and "mindmaps" in root):
        return SaveTarget(path)
    maps = root["mindmaps"]
    if not isinstance(maps, dict) or name not in maps:
        raise MindMapError(f"no mind map {name!r} in {path}")
    node = maps[name]
    if not isinstance(node, dict) or "include" not in node:
        return SaveTarget(path, ("mindmaps", name))
    if len(node) > 1:
        raise MindMapError(
            f"mind map {name!r} is an include with overrides; edit {node['include']} "
            "or move the overrides into it to save",
            node.value_loc.get("include") if hasattr(node, "value_loc") else None,
        )
    folder = path.resolve().parent
    target = (path.parent / str(node["include"])).resolve()
    if not target.is_relative_to(folder):
        raise MindMapError(
            f"include {node['include']!r} leaves the scene's folder {folder}; not saving there"
        )
    return SaveTarget(target)


#: Indentation styles tried (mapping, sequence, dash offset): the file's own is kept.
_INDENTS = ((2, 4, 2), (2, 2, 0), (4, 4, 2), (4, 6, 4), (4, 4, 0))


def _yaml(indent: tuple[int, int, int] = _INDENTS[0]):
    try:
        from ruamel.yaml import YAML
    except ImportError:
        raise InputError(EXTRA_HINT) from None
    y = YAML(typ="rt")
    y.preserve_quotes = True
    y.width = 4096  # never re-wrap the user's long lines
    y.indent(mapping=indent[0], sequence=indent[1], offset=indent[2])
    return y


def _dump(y, doc) -> str:
    out = io.StringIO()
    y.dump(doc, out)
    return out.getvalue()


def _yaml_like(text: str):
    """A round-trip YAML whose unedited dump of ``text`` is ``text`` (or the closest)."""
    best, best_diff = None, None
    for indent in _INDENTS:
        y = _yaml(indent)
        same = _dump(y, y.load(text))
        diff = sum(a != b for a, b in zip(same.splitlines(), text.splitlines(), strict=False))
        if diff == 0 and len(same) == len(text):
            return y
        if best_diff is None or diff < best_diff:
            best, best_diff = y, diff
    return best


def _new_map(like: Any):
    """An empty round-trip mapping, in flow style when ``like``'s entries are."""
    from ruamel.yaml.comments import CommentedMap

    out = CommentedMap()
    values = list(like.values()) if hasattr(like, "values") else []
    if values and all(getattr(v, "fa", None) is not None and v.fa.flow_style() for v in values):
        out.fa.set_flow_style()
    return out


def apply_diff(node: Any, old: Spec, new: Spec) -> None:
    """Change round-trip mapping ``node`` (was ``old``) so that it reads ``new``.

    Keys only in ``old`` are deleted, changed leaves replaced in place (their
    position and comments kept), new keys appended; equal parts are not touched.
    """
    for key in old:
        if key not in new and key in node:
            del node[key]
    for key, value in new.items():
        before = old.get(key)
        if before == value and key in old:
            continue  # unchanged (a default the file leaves out stays left out)
        if isinstance(value, dict):
            if key not in node or not hasattr(node[key], "items"):
                node[key] = _new_map(node)
            apply_diff(node[key], before if isinstance(before, dict) else {}, value)
        else:
            node[key] = yaml_value(key, value)


def render_saved(text: str, target: SaveTarget, old: Spec, new: Spec) -> str:
    """``text`` (the file) with the map at ``target.keys`` changed from ``old`` to ``new``."""
    y = _yaml_like(text)
    doc = y.load(text)
    baseline = _dump(y, doc)
    node = doc
    for key in target.keys:
        node = node[key]
    apply_diff(node, old, new)
    return splice(text, baseline, _dump(y, doc))


def splice(text: str, baseline: str, edited: str) -> str:
    """``edited``'s changes to ``baseline`` (ruamel's dump before and after the edit)
    applied to the user's ``text``, line by line.

    ruamel rewrites a few things it reads (a flow mapping split over lines is joined);
    only the lines the edit changed are taken from its dump, the rest stay the user's.
    When a changed line has no counterpart in ``text``, the whole dump is used.
    """
    if baseline == text:
        return edited
    b, t, e = (s.splitlines(keepends=True) for s in (baseline, text, edited))
    at: dict[int, int] = {}  # baseline line -> the same line in text
    for block in difflib.SequenceMatcher(None, b, t, autojunk=False).get_matching_blocks():
        at.update({block.a + k: block.b + k for k in range(block.size)})
    out = list(t)
    hunks = difflib.SequenceMatcher(None, b, e, autojunk=False).get_opcodes()
    for tag, i1, i2, j1, j2 in reversed(hunks):
        if tag == "equal":
            continue
        if i1 < i2:
            span = [at.get(i) for i in range(i1, i2)]
            if None in span or span != list(range(span[0], span[0] + len(span))):
                return edited
            t1, t2 = span[0], span[-1] + 1
        elif i1 - 1 in at:
            t1 = t2 = at[i1 - 1] + 1
        elif i1 in at:
            t1 = t2 = at[i1]
        else:
            return edited
        out[t1:t2] = e[j1:j2]
    return "".join(out)


def save_mindmap(
    editor: MindMapEditor,
    target: SaveTarget,
    *,
    emotions: tuple[str, ...] | None = None,
    labels: Collection[str] = LABELS,
) -> Path:
    """Write ``editor``'s map to ``target`` atomically; return the file written.

    The file is read again now (edits made to it meanwhile are kept where the map was
    not edited). ``emotions`` is the scene's list (default: the map's).

    Raises
    ------
    MindMapError
        The new text would not load to the edited map (nothing written).
    InputError
        ruamel.yaml missing, or the file cannot be read or written (old file kept).
    """
    try:
        text = target.file.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot read: {exc}", str(target.file)) from None
    new_spec = editor.spec
    saved = render_saved(text, target, to_spec(editor.original), new_spec)
    node = loads_yaml(saved, str(target.file), MindMapError)
    for key in target.keys:
        node = node[key]
    back = parse_mindmap(
        node,
        editor.name,
        emotions=emotions or editor.emotions,
        labels=labels,
        base_dir=target.file.parent,
    )
    if to_spec(back) != new_spec:
        raise MindMapError(
            f"saving mind map {editor.name!r} would not give the edited map; nothing written",
            str(target.file),
        )
    try:
        with atomic_path(target.file) as tmp:
            tmp.write_text(saved, encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot write: {exc}", str(target.file)) from None
    editor.original = editor.mindmap  # the next save diffs against what is on disk now
    return target.file
