"""Mind maps from YAML: inline in a scene, or in their own file included by path.

Schema (every key optional except ``emotion`` and ``weight`` of an action)::

    name: villager                 # default: the scene's key, or the file name
    description: a friendly local  # free text
    emotions: [happiness, surprise, ...]  # the map's emotional nodes (see below)
    stimuli:                       # stimulus -> weights on emotions, each in [0, 1]
      gift: {happiness: 0.6, surprise: 0.8}
    actions:                       # performing actions
      gasp: {label: surprise, emotion: surprise, weight: 0.7, then: smile}
      smile: {emotion: happiness, weight: 0.4}   # label defaults to the emotion
    representative:                # emotion -> action hinted while the mood decays
      happiness: smile
    mood: {alpha: 0.5, beta: 0.5, lambda: 0.3, form: blend}   # or form: paper
    decay: {duration: 5s, curve: sigmoid, hint_interval: 2s}  # linear|quadratic|sigmoid
    fuzziness: 0.05                # action-choice tolerance, in [0, 1]

A scene gives its ordered emotion list; the map's ``emotions:`` (when present) must
be among them and the map's vectors are over the scene's list. Standalone
(``emotions=None``) the map's own list is used, or the seven CK+ emotions.

``{include: mindmaps/villager.yaml}`` loads another file, relative to the including
file; other keys beside ``include`` override the included ones (entries of
``stimuli``, ``actions``, ``representative``, ``mood`` and ``decay`` one by one).
Every error is a ``MindMapError`` naming file:line:column.
"""

from __future__ import annotations

import difflib
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim.behaviour.mindmap import CURVES, FORMS, Action, MindMap, MoodParams, find_chain_cycle
from sim.data.labels import EMOTIONS, LABELS
from sim.errors import Location, MindMapError
from sim.names import name_problem, quoted, shorten
from sim.yamlio import Fields, YMap, check_number, load_yaml, type_name

#: Keys of a mind map mapping (besides ``include``).
TOP_KEYS = (
    "name",
    "description",
    "emotions",
    "stimuli",
    "actions",
    "representative",
    "mood",
    "decay",
    "fuzziness",
)
#: Includes may nest this deep (a chain, not a cycle, of included files).
MAX_INCLUDE_DEPTH = 16
#: Sections whose entries an including map may override one by one.
MERGED_SECTIONS = ("stimuli", "actions", "representative", "mood", "decay")


def _kloc(node: Any, key: Any) -> Location | None:
    return getattr(node, "key_loc", {}).get(key, getattr(node, "loc", None))


def _vloc(node: Any, key: Any) -> Location | None:
    return getattr(node, "value_loc", {}).get(key, getattr(node, "loc", None))


def _known(name: str, options: Collection[str]) -> str:
    """``(known: a, b)`` plus a did-you-mean for near misses."""
    close = difflib.get_close_matches(name, list(options), n=1)
    hint = f"; did you mean {quoted(close[0])}?" if close else ""
    return f"(known: {shorten(', '.join(options), 200) or 'none'}{hint})"


def _name(value: Any, what: str, where: Location | None) -> str:
    if not isinstance(value, str) or not value:
        raise MindMapError(f"{what} names must be strings, got {type_name(value)}", where)
    return value


def _weight(value: Any, what: str, where: Location | None) -> float:
    def fail(reason: str) -> MindMapError:
        return MindMapError(f"{what}: weight must be a number in [0, 1]: {reason}", where)

    return check_number(value, fail, min=0.0, max=1.0)


def _merge(base: YMap, over: YMap) -> YMap:
    """``base`` with ``over``'s keys (except ``include``) on top, positions kept."""
    out = YMap()
    out.loc = getattr(base, "loc", getattr(over, "loc", None))
    out.key_loc, out.value_loc = {}, {}

    def put(key: Any, value: Any, src: Any) -> None:
        out[key] = value
        out.key_loc[key] = _kloc(src, key)
        out.value_loc[key] = _vloc(src, key)

    for key, value in base.items():
        put(key, value, base)
    for key, value in over.items():
        if key == "include":
            continue
        if key in MERGED_SECTIONS and isinstance(value, dict) and isinstance(out.get(key), dict):
            put(key, _merge(out[key], value), over)
        else:
            put(key, value, over)
    return out


def _load_file(path: Path) -> YMap:
    """A mind map file's top-level mapping."""
    node = load_yaml(path, MindMapError)
    if not isinstance(node, dict):
        # the kind only, never the value: an included file's content is not echoed
        kind = "a list" if isinstance(node, list) else f"a {type(node).__name__} value"
        raise MindMapError(
            f"mind map file: expected a mapping at the top, got {kind}",
            getattr(node, "loc", Location(str(path), 1, 1)),
        )
    return node


@dataclass(frozen=True, slots=True)
class IncludePolicy:
    """Where ``include:`` may read: inside ``root`` (the scene's folder tree) unless
    ``allow_outside`` (``--allow-include-outside``); None root: the including file's folder."""

    root: Path | None = None
    allow_outside: bool = False


def _check_inside(rel: str, path: Path, policy: IncludePolicy, base_dir: Path, at: Any) -> None:
    if policy.allow_outside:
        return
    if Path(rel).is_absolute() or rel.startswith("~"):
        raise MindMapError(
            "include: absolute paths are refused (write a path relative to the scene, "
            "or pass --allow-include-outside)",
            at,
        )
    root = (policy.root or base_dir).resolve()
    if not path.resolve().is_relative_to(root):
        raise MindMapError(
            f"include: {shorten(rel)} is outside the scene's folder {shorten(root, 240)} "
            "(pass --allow-include-outside to allow it)",
            at,
        )


def _resolve(
    node: Any,
    what: str,
    base_dir: Path,
    seen: tuple[Path, ...],
    where: Any,
    policy: IncludePolicy = IncludePolicy(),
) -> YMap:
    """Follow ``include:`` (recursively, relative to each including file, inside
    ``policy``'s root)."""
    if not isinstance(node, dict):
        raise MindMapError(
            f"{what}: expected a mapping (or {{include: file.yaml}}), got {type_name(node)}",
            getattr(node, "loc", where),
        )
    if "include" not in node:
        return node
    rel = node["include"]
    at = _vloc(node, "include")
    if not isinstance(rel, str) or not rel.strip():
        raise MindMapError(f"include: expected a file path, got {type_name(rel)}", at)
    path = Path(rel)
    if not path.is_absolute():
        path = base_dir / path
    _check_inside(rel, path, policy, base_dir, at)
    real = path.resolve()
    if at is not None and at.file and Path(at.file).is_file():
        here = Path(at.file).resolve()  # the including file is on the include chain too
        seen = seen if seen and seen[-1] == here else (*seen, here)
    if real in seen:
        chain = " -> ".join(p.name for p in (*seen[seen.index(real) :], real))
        raise MindMapError(f"include cycle {chain}", at)
    if not path.is_file():
        raise MindMapError(f"include: file not found: {shorten(path, 240)}", at)
    if len(seen) >= MAX_INCLUDE_DEPTH:
        raise MindMapError(f"include: more than {MAX_INCLUDE_DEPTH} nested includes", at)
    base = _resolve(_load_file(path), what, path.parent, (*seen, real), where, policy)
    return _merge(base, node)


def _emotions(f: Fields, scene: tuple[str, ...] | None) -> tuple[str, ...]:
    if not f.has("emotions"):
        return tuple(scene) if scene is not None else EMOTIONS
    items = f.list("emotions")
    node = f.node["emotions"]
    own: list[str] = []
    for i, e in enumerate(items):
        at = node.item_loc[i] if hasattr(node, "item_loc") else f.value_loc("emotions")
        _name(e, "emotion", at)
        if e in own:
            raise MindMapError(f"emotions: duplicate emotion {quoted(e)}", at)
        if scene is not None and e not in scene:
            raise MindMapError(
                f"emotions: {quoted(e)} is not one of the scene's emotions {_known(e, scene)}", at
            )
        own.append(e)
    if not own:
        raise MindMapError("emotions: expected at least one emotion", f.value_loc("emotions"))
    return tuple(scene) if scene is not None else tuple(own)


def parse_mindmap(
    node: Any,
    name: str | None = None,
    *,
    emotions: tuple[str, ...] | None = EMOTIONS,
    labels: Collection[str] = LABELS,
    base_dir: Path | str | None = None,
    tick_rate: float | None = None,
    includes: IncludePolicy | None = None,
) -> MindMap:
    """A ``MindMap`` from a YAML mapping (inline, or ``{include: path}`` plus overrides).

    Parameters
    ----------
    node : YMap
        The mind map's mapping, from ``sim.yamlio`` (positions are used in errors).
    name : str, optional
        The map's name (a scene's key); default the ``name:`` key, else the file stem.
    emotions : tuple of str, optional
        The scene's ordered emotions; None: the map's own ``emotions:`` list.
    labels : collection of str
        Expression labels the database has (actions' ``label`` must be one).
    base_dir : path, optional
        Directory includes are relative to; default the directory of ``node``'s file.
    tick_rate : float, optional
        Ticks per second, so bare integer times (ticks) are allowed.
    includes : IncludePolicy, optional
        Where includes may read; default inside ``base_dir``'s folder tree.

    Raises
    ------
    MindMapError
        With file:line:column, for anything the schema (module docstring) forbids.
    """
    loc = getattr(node, "loc", None)
    if base_dir is None:
        base_dir = Path(loc.file).parent if loc is not None else Path.cwd()
    what = f"mind map {quoted(name)}" if name else "mind map"
    policy = includes if includes is not None else IncludePolicy(Path(base_dir))
    node = _resolve(node, what, Path(base_dir), (), loc, policy)
    f = Fields(node, what, MindMapError)
    for key in TOP_KEYS:  # unknown (misspelt) keys first: they explain later errors
        f.raw(key, None)
    f.done()
    own_name = f.str("name", None)
    if own_name is not None and (problem := name_problem(own_name)) is not None:
        raise MindMapError(f"name: {problem}", f.value_loc("name"))
    f.str("description", "")
    if name is None:
        name = own_name or (Path(node.loc.file).stem if getattr(node, "loc", None) else "mindmap")
    ems = _emotions(f, emotions)
    stimuli = _stimuli(f, ems)
    actions = _actions(f, ems, labels)
    representative = _representative(f, ems, actions)
    params = _params(f, tick_rate)
    f.done()
    return MindMap(
        name=name,
        emotions=ems,
        stimuli=stimuli,
        actions=actions,
        representative=representative,
        params=params,
        description=node.get("description", ""),
    )


def _stimuli(f: Fields, ems: tuple[str, ...]) -> dict[str, np.ndarray]:
    """``stimuli:``: name -> (E,) weights over ``ems``."""
    index = {e: i for i, e in enumerate(ems)}
    stimuli: dict[str, np.ndarray] = {}
    smap = f.map("stimuli", {})
    for key, weights in smap.items():
        sname = _name(key, "stimulus", _kloc(smap, key))
        if not isinstance(weights, dict):
            raise MindMapError(
                f"stimulus {quoted(sname)}: expected a mapping of emotion: weight, "
                f"got {type_name(weights)}",
                _vloc(smap, key),
            )
        w = np.zeros(len(ems))
        for emotion, value in weights.items():
            if emotion not in index:
                raise MindMapError(
                    f"stimulus {quoted(sname)}: unknown emotion {quoted(emotion)} "
                    f"{_known(str(emotion), ems)}",
                    _kloc(weights, emotion),
                )
            w[index[emotion]] = _weight(
                value, f"stimulus {quoted(sname)}, {emotion}", _vloc(weights, emotion)
            )
        stimuli[sname] = w
    return stimuli


def _actions(f: Fields, ems: tuple[str, ...], labels: Collection[str]) -> dict[str, Action]:
    """``actions:``, with ``then:`` targets and chain cycles checked."""
    actions: dict[str, Action] = {}
    then_at: dict[str, Location | None] = {}
    amap = f.map("actions", {})
    for key, spec in amap.items():
        aname = _name(key, "action", _kloc(amap, key))
        a = Fields(spec, f"action {quoted(aname)}", MindMapError, _vloc(amap, key))
        emotion = a.str("emotion")
        if emotion not in ems:
            raise MindMapError(
                f"action {quoted(aname)}: unknown emotion {quoted(emotion)} {_known(emotion, ems)}",
                a.value_loc("emotion"),
            )
        weight = _weight(a.raw("weight"), f"action {quoted(aname)}", a.value_loc("weight"))
        label = a.str("label", emotion)
        if label not in labels:
            src = "label" if a.has("label") else "emotion"
            why = "" if a.has("label") else " (label defaults to the emotion)"
            raise MindMapError(
                f"action {quoted(aname)}: expression label {quoted(label)} is not in the database"
                f"{why} {_known(label, tuple(labels))}",
                a.value_loc(src),
            )
        then = a.raw("then", None)
        if then is not None:
            then = _name(then, "then: action", a.value_loc("then"))
            then_at[aname] = a.value_loc("then")
        a.done()
        actions[aname] = Action(aname, label, emotion, weight, then)
    for aname, action in actions.items():
        if action.then is not None and action.then not in actions:
            raise MindMapError(
                f"action {quoted(aname)}: then: unknown action {quoted(action.then)} "
                f"{_known(action.then, tuple(actions))}",
                then_at[aname],
            )
    if cycle := find_chain_cycle(actions):
        raise MindMapError(f"chain cycle {' -> '.join(cycle)}", then_at[cycle[0]])
    return actions


def _representative(f: Fields, ems: tuple[str, ...], actions: dict[str, Action]) -> dict[str, str]:
    """``representative:``: emotion -> one of its own actions."""
    representative: dict[str, str] = {}
    rmap = f.map("representative", {})
    for emotion, aname in rmap.items():
        if emotion not in ems:
            raise MindMapError(
                f"representative: unknown emotion {quoted(emotion)} {_known(str(emotion), ems)}",
                _kloc(rmap, emotion),
            )
        aname = _name(aname, "representative action", _vloc(rmap, emotion))
        if aname not in actions:
            raise MindMapError(
                f"representative for {quoted(emotion)}: unknown action {quoted(aname)} "
                f"{_known(aname, tuple(actions))}",
                _vloc(rmap, emotion),
            )
        if actions[aname].emotion != emotion:
            raise MindMapError(
                f"representative for {quoted(emotion)}: action {quoted(aname)} hangs from "
                f"{quoted(actions[aname].emotion)}, not {quoted(emotion)}",
                _vloc(rmap, emotion),
            )
        representative[emotion] = aname
    return representative


def _params(f: Fields, tick_rate: float | None) -> MoodParams:
    d = MoodParams()
    mood = Fields(f.map("mood", {}), "mood", MindMapError, f.value_loc("mood"))
    alpha = mood.float("alpha", d.alpha, min=0.0, max=1.0)
    beta = mood.float("beta", d.beta, min=0.0, max=1.0)
    lam = mood.float("lambda", d.lam, min=0.0, max=1.0)
    form = mood.str("form", d.form, choices=FORMS)
    mood.done()
    decay = Fields(f.map("decay", {}), "decay", MindMapError, f.value_loc("decay"))
    duration = decay.time("duration", d.decay_duration, tick_rate=tick_rate)
    curve = decay.str("curve", d.decay_curve, choices=CURVES)
    hint = None
    if decay.raw("hint_interval", None) is not None:
        hint = decay.time("hint_interval", tick_rate=tick_rate, positive=True)
    decay.done()
    fuzz = f.float("fuzziness", d.fuzziness, min=0.0, max=1.0)
    return MoodParams(alpha, beta, lam, form, duration, curve, hint, fuzz)


def load_mindmap_file(
    path: str | Path,
    *,
    emotions: tuple[str, ...] | None = EMOTIONS,
    labels: Collection[str] = LABELS,
    tick_rate: float | None = None,
    includes: IncludePolicy | None = None,
) -> MindMap:
    """Read one mind map file (see the module docstring); ``emotions=None``: its own list.

    Its includes stay inside the file's folder tree unless ``includes`` says otherwise.
    """
    path = Path(path)
    return parse_mindmap(
        _load_file(path),
        None,
        emotions=emotions,
        labels=labels,
        base_dir=path.parent,
        tick_rate=tick_rate,
        includes=includes,
    )
