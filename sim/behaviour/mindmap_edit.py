"""Editing a mind map: small named edits, undo/redo, checked by the YAML loader itself.

The editor keeps the map as a *spec*: plain data in the YAML schema of
``sim.behaviour.mindmap_yaml`` (``stimuli``, ``actions``, ``representative``,
``mood``, ``decay``, ``fuzziness``; times in seconds). Every edit changes a copy of the
spec and parses it with ``parse_mindmap``, so a refused edit raises the very
``MindMapError`` message a YAML file with that content would give (without the
file:line, since the edit has none), and an accepted one yields a new ``MindMap``
(maps are shared by many characters and never changed in place).
"""

from __future__ import annotations

import copy
from collections.abc import Collection
from typing import Any

from sim.behaviour.mindmap import MindMap
from sim.behaviour.mindmap_yaml import parse_mindmap
from sim.data.labels import LABELS
from sim.errors import MindMapError

Spec = dict[str, Any]
#: ``set_param`` keys: spec section and key (None: a top-level key).
PARAMS: dict[str, tuple[str | None, str]] = {
    "alpha": ("mood", "alpha"),
    "beta": ("mood", "beta"),
    "lambda": ("mood", "lambda"),
    "form": ("mood", "form"),
    "duration": ("decay", "duration"),
    "curve": ("decay", "curve"),
    "hint_interval": ("decay", "hint_interval"),
    "fuzziness": (None, "fuzziness"),
}
#: Spec keys holding times (seconds in the spec, ``"2.5s"`` in YAML).
TIME_KEYS = ("duration", "hint_interval")


def to_spec(mm: MindMap) -> Spec:
    """The canonical spec of ``mm``: stimulus weights listed where non-zero, every
    action with its label, every parameter; order as in the map."""
    p = mm.params
    decay: dict[str, Any] = {"duration": p.decay_duration, "curve": p.decay_curve}
    if p.hint_interval is not None:
        decay["hint_interval"] = p.hint_interval
    actions = {}
    for name, a in mm.actions.items():
        actions[name] = {"label": a.label, "emotion": a.emotion, "weight": a.weight}
        if a.then is not None:
            actions[name]["then"] = a.then
    return {
        "stimuli": {
            s: {e: float(w[i]) for i, e in enumerate(mm.emotions) if w[i] > 0}
            for s, w in mm.stimuli.items()
        },
        "actions": actions,
        "representative": dict(mm.representative),
        "mood": {"alpha": p.alpha, "beta": p.beta, "lambda": p.lam, "form": p.form},
        "decay": decay,
        "fuzziness": p.fuzziness,
    }


def yaml_value(key: str, value: Any) -> Any:
    """A spec value as it is written in YAML (times as ``"2.5s"``)."""
    if key in TIME_KEYS and isinstance(value, int | float) and not isinstance(value, bool):
        return f"{value:g}s"
    return value


def _yaml_tree(spec: Spec) -> Spec:
    tree = copy.deepcopy(spec)
    tree["decay"] = {k: yaml_value(k, v) for k, v in tree["decay"].items()}
    return tree


def from_spec(
    spec: Spec,
    name: str,
    emotions: tuple[str, ...],
    *,
    labels: Collection[str] = LABELS,
    description: str = "",
) -> MindMap:
    """Parse ``spec`` as the YAML loader would; ``MindMapError`` with its message."""
    tree = _yaml_tree(spec)
    if description:
        tree["description"] = description
    return parse_mindmap(tree, name, emotions=emotions, labels=labels, base_dir=".")


class MindMapEditor:
    """Edits of one mind map with undo and redo.

    Parameters
    ----------
    mindmap : MindMap
        The map as loaded; ``original`` keeps it (saving diffs against it).
    labels : collection of str
        Expression labels the database has (an action's label must be one).

    Every edit method returns the new ``MindMap`` (also ``self.mindmap``) or raises
    ``MindMapError`` and changes nothing.
    """

    def __init__(self, mindmap: MindMap, labels: Collection[str] = LABELS) -> None:
        self.original = mindmap
        self.mindmap = mindmap
        self.labels = tuple(labels)
        self.spec = to_spec(mindmap)
        self._undo: list[tuple[Spec, MindMap, str]] = []
        self._redo: list[tuple[Spec, MindMap, str]] = []

    @property
    def name(self) -> str:
        return self.mindmap.name

    @property
    def emotions(self) -> tuple[str, ...]:
        return self.mindmap.emotions

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)

    @property
    def dirty(self) -> bool:
        """Whether the map differs from the one loaded."""
        return self.spec != to_spec(self.original)

    def _apply(self, spec: Spec, what: str) -> MindMap:
        mm = from_spec(
            spec,
            self.mindmap.name,
            self.mindmap.emotions,
            labels=self.labels,
            description=self.mindmap.description,
        )
        self._undo.append((self.spec, self.mindmap, what))
        self._redo.clear()
        self.spec, self.mindmap = spec, mm
        return mm

    def _edit(self) -> Spec:
        return copy.deepcopy(self.spec)

    @property
    def last_edit(self) -> str | None:
        """Description of the edit ``undo`` would step back, or None."""
        return self._undo[-1][2] if self._undo else None

    def revert(self) -> None:
        """Drop the last edit for good (its caller could not apply it): no redo."""
        if self._undo:
            self.spec, self.mindmap, _ = self._undo.pop()

    def undo(self) -> str | None:
        """Step back one edit; its description, or None when there is none."""
        if not self._undo:
            return None
        spec, mm, what = self._undo.pop()
        self._redo.append((self.spec, self.mindmap, what))
        self.spec, self.mindmap = spec, mm
        return what

    def redo(self) -> str | None:
        """Redo the last undone edit; its description, or None."""
        if not self._redo:
            return None
        spec, mm, what = self._redo.pop()
        self._undo.append((self.spec, self.mindmap, what))
        self.spec, self.mindmap = spec, mm
        return what

    # -- edits ----------------------------------------------------------------------
    def _stimulus(self, spec: Spec, stimulus: str) -> dict[str, float]:
        if stimulus not in spec["stimuli"]:
            known = ", ".join(spec["stimuli"]) or "none"
            raise MindMapError(f"no stimulus {stimulus!r} (known: {known})")
        return spec["stimuli"][stimulus]

    def _action(self, spec: Spec, action: str) -> dict[str, Any]:
        if action not in spec["actions"]:
            known = ", ".join(spec["actions"]) or "none"
            raise MindMapError(f"no action {action!r} (known: {known})")
        return spec["actions"][action]

    def set_stimulus_weight(self, stimulus: str, emotion: str, weight: float) -> MindMap:
        """The edge stimulus -> emotion; a new emotion adds an edge, 0 removes it."""
        spec = self._edit()
        edges = self._stimulus(spec, stimulus)
        if weight == 0 and emotion in self.emotions:
            edges.pop(emotion, None)
        else:
            edges[emotion] = weight
        return self._apply(spec, f"{stimulus} -> {emotion} = {weight:.2f}")

    def set_action_weight(self, action: str, weight: float) -> MindMap:
        """The edge emotion -> action (the mood value the action suits)."""
        spec = self._edit()
        self._action(spec, action)["weight"] = weight
        return self._apply(spec, f"{action} weight = {weight:.2f}")

    def set_then(self, action: str, then: str | None) -> MindMap:
        """Chain ``action`` to ``then`` (None removes the chain edge); cycles refused."""
        spec = self._edit()
        a = self._action(spec, action)
        if then is None:
            a.pop("then", None)
        else:
            a["then"] = then
        return self._apply(spec, f"{action} then {then or 'nothing'}")

    def add_stimulus(self, name: str, weights: dict[str, float]) -> MindMap:
        """A new stimulus node with its edges."""
        spec = self._edit()
        if name in spec["stimuli"]:
            raise MindMapError(f"stimulus {name!r} exists already")
        spec["stimuli"][name] = {e: w for e, w in weights.items() if w != 0}
        return self._apply(spec, f"add stimulus {name}")

    def remove_stimulus(self, name: str) -> MindMap:
        spec = self._edit()
        self._stimulus(spec, name)
        del spec["stimuli"][name]
        return self._apply(spec, f"remove stimulus {name}")

    def add_action(
        self, name: str, emotion: str, weight: float, label: str | None = None
    ) -> MindMap:
        """A new performing action hanging from ``emotion`` (label: the emotion's)."""
        spec = self._edit()
        if name in spec["actions"]:
            raise MindMapError(f"action {name!r} exists already")
        spec["actions"][name] = {"label": label or emotion, "emotion": emotion, "weight": weight}
        return self._apply(spec, f"add action {name}")

    def remove_action(self, name: str) -> MindMap:
        """Remove an action, and the chain edges and representative flag pointing at it."""
        spec = self._edit()
        self._action(spec, name)
        del spec["actions"][name]
        for a in spec["actions"].values():
            if a.get("then") == name:
                del a["then"]
        spec["representative"] = {e: a for e, a in spec["representative"].items() if a != name}
        return self._apply(spec, f"remove action {name}")

    def set_representative(self, emotion: str, action: str | None) -> MindMap:
        """Flag ``action`` as ``emotion``'s representative (None clears the flag)."""
        spec = self._edit()
        if action is None:
            spec["representative"].pop(emotion, None)
        else:
            spec["representative"][emotion] = action
        return self._apply(spec, f"representative {emotion} = {action or 'none'}")

    def set_param(self, key: str, value: Any) -> MindMap:
        """A mood or decay parameter: one of ``PARAMS`` (times in seconds)."""
        if key not in PARAMS:
            raise MindMapError(f"unknown parameter {key!r} (known: {', '.join(PARAMS)})")
        section, field = PARAMS[key]
        spec = self._edit()
        target = spec if section is None else spec[section]
        if value is None:
            target.pop(field, None)
        else:
            target[field] = value
        shown = f"{value:.3g}" if isinstance(value, float) else value
        return self._apply(spec, f"{key} = {shown}")
