"""The mind map of a character (paper sec. 6): emotional nodes, stimuli and actions.

A ``MindMap`` is immutable in practice: many characters of a crowd share one object,
so its stimulus arrays are read-only and nothing here changes it after construction.
What a character learns (copied stimuli) lives in that character's own ``learned``
dict (see ``sim.behaviour.knowledge``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from sim.errors import MindMapError

#: Eq. 4 forms: ``blend`` (default, plus sign, clipped) and ``paper`` (as printed).
FORMS: tuple[str, ...] = ("blend", "paper")
#: Decay curves (see ``sim.behaviour.decay``).
CURVES: tuple[str, ...] = ("linear", "quadratic", "sigmoid")


@dataclass(frozen=True)
class Action:
    """A performing action: an expression ``label`` hanging from ``emotion``.

    ``weight`` (in [0, 1]) is the edge to the emotion: the mood value the action suits
    best. ``then`` names the action queued after this one (a chain), or None.
    """

    name: str
    label: str
    emotion: str
    weight: float
    then: str | None = None


@dataclass
class MoodParams:
    """Mood model parameters of one mind map (times in seconds).

    ``alpha`` weighs the stimulus against the personality traits and ``beta`` the new
    input against the current mood (eq. 4); ``lam`` weighs affection against the
    action's emotion (eq. 2). ``hint_interval`` None means no representative hints.
    """

    alpha: float = 0.5
    beta: float = 0.5
    lam: float = 0.3
    form: str = "blend"
    decay_duration: float = 5.0
    decay_curve: str = "sigmoid"
    hint_interval: float | None = None
    fuzziness: float = 0.05

    def __post_init__(self) -> None:
        for key in ("alpha", "beta", "lam"):
            value = getattr(self, key)
            if not 0.0 <= value <= 1.0:
                raise MindMapError(f"{key} must be in [0, 1], got {value!r}")
        if self.form not in FORMS:
            raise MindMapError(f"form must be one of {', '.join(FORMS)}, got {self.form!r}")
        if self.decay_curve not in CURVES:
            raise MindMapError(
                f"decay curve must be one of {', '.join(CURVES)}, got {self.decay_curve!r}"
            )
        if not self.decay_duration >= 0.0:
            raise MindMapError(f"decay duration must be >= 0, got {self.decay_duration!r}")
        if self.hint_interval is not None and not self.hint_interval > 0.0:
            raise MindMapError(f"hint interval must be > 0, got {self.hint_interval!r}")
        if not 0.0 <= self.fuzziness <= 1.0:
            raise MindMapError(f"fuzziness must be in [0, 1], got {self.fuzziness!r}")


@dataclass(eq=False)  # holds arrays: identity, not field equality
class MindMap:
    """Emotional nodes, stimuli and performing actions of one kind of character.

    Parameters
    ----------
    name : str
        The mind map's name (``villager``).
    emotions : tuple of str, length E
        The scene's ordered emotion list; every vector here is over it.
    stimuli : dict of str to ndarray, shape (E,)
        Stimulus name -> weights on the emotions, each in [0, 1] (stored read-only).
    actions : dict of str to Action
        Performing actions by name, in declaration order.
    representative : dict of str to str
        Emotion -> the action that hints it while the mood decays (optional per emotion).
    params : MoodParams
    description : str
        Free text for authors (shown by ``crowdface mindmap show``).
    """

    name: str
    emotions: tuple[str, ...]
    stimuli: dict[str, np.ndarray] = field(default_factory=dict)
    actions: dict[str, Action] = field(default_factory=dict)
    representative: dict[str, str] = field(default_factory=dict)
    params: MoodParams = field(default_factory=MoodParams)
    description: str = ""

    def __post_init__(self) -> None:
        self.emotions = tuple(self.emotions)
        if len(set(self.emotions)) != len(self.emotions) or not self.emotions:
            raise MindMapError(f"mind map {self.name!r}: emotions must be unique and non-empty")
        self._index = {e: i for i, e in enumerate(self.emotions)}
        stimuli = {}
        for key, weights in self.stimuli.items():
            w = np.array(weights, dtype=np.float64)
            if w.shape != (len(self.emotions),):
                raise MindMapError(
                    f"mind map {self.name!r}: stimulus {key!r} expected shape "
                    f"({len(self.emotions)},), got {w.shape}"
                )
            if not np.all((w >= 0.0) & (w <= 1.0)):
                raise MindMapError(
                    f"mind map {self.name!r}: stimulus {key!r} weights must be in [0, 1]"
                )
            w.setflags(write=False)
            stimuli[key] = w
        self.stimuli = stimuli
        for a in self.actions.values():
            if a.emotion not in self._index:
                raise MindMapError(
                    f"mind map {self.name!r}: action {a.name!r} hangs from unknown emotion "
                    f"{a.emotion!r}"
                )
            if not 0.0 <= a.weight <= 1.0:
                raise MindMapError(
                    f"mind map {self.name!r}: action {a.name!r} weight must be in [0, 1], "
                    f"got {a.weight!r}"
                )
            if a.then is not None and a.then not in self.actions:
                raise MindMapError(
                    f"mind map {self.name!r}: action {a.name!r} then: unknown action {a.then!r}"
                )
        if cycle := find_chain_cycle(self.actions):
            raise MindMapError(f"mind map {self.name!r}: chain cycle {' -> '.join(cycle)}")
        for emotion, action in self.representative.items():
            if emotion not in self._index:
                raise MindMapError(
                    f"mind map {self.name!r}: representative for unknown emotion {emotion!r}"
                )
            if action not in self.actions:
                raise MindMapError(
                    f"mind map {self.name!r}: representative {action!r} is not an action"
                )
            if self.actions[action].emotion != emotion:
                raise MindMapError(
                    f"mind map {self.name!r}: representative action {action!r} for "
                    f"{emotion!r} hangs from {self.actions[action].emotion!r}"
                )

    def emotion_index(self, emotion: str) -> int:
        """Column of ``emotion`` in every (E,) vector; KeyError if unknown."""
        return self._index[emotion]

    def actions_of(self, emotion: str) -> list[Action]:
        """The performing actions hanging from ``emotion``, in declaration order."""
        return [a for a in self.actions.values() if a.emotion == emotion]

    def as_stimulus(self, name: str) -> np.ndarray | None:
        """Weights (E,) of stimulus ``name``, or of the performing action ``name``.

        A performing action counts as a stimulus whose weights are its emotion edge:
        one-hot on its emotion times its weight. None if the map knows neither.
        """
        if name in self.stimuli:
            return self.stimuli[name]
        action = self.actions.get(name)
        if action is None:
            return None
        w = np.zeros(len(self.emotions))
        w[self._index[action.emotion]] = action.weight
        w.setflags(write=False)
        return w

    def knows(self, name: str) -> bool:
        """Whether ``name`` is a stimulus or a performing action of this map."""
        return name in self.stimuli or name in self.actions

    def chain(self, name: str) -> list[Action]:
        """Action ``name`` followed by its ``then:`` chain, in firing order."""
        out = [self.actions[name]]
        while out[-1].then is not None:
            out.append(self.actions[out[-1].then])
        return out

    def weights(self, mapping: Mapping[str, float]) -> np.ndarray:
        """An (E,) vector from ``{emotion: value}`` (missing emotions are 0)."""
        w = np.zeros(len(self.emotions))
        for emotion, value in mapping.items():
            if emotion not in self._index:
                raise MindMapError(
                    f"unknown emotion {emotion!r} (known: {', '.join(self.emotions)})"
                )
            w[self._index[emotion]] = value
        return w


def find_chain_cycle(actions: Mapping[str, Action] | Iterable[Action]) -> list[str] | None:
    """The first ``then:`` cycle as names ``[a, b, a]``, or None.

    Actions are visited in declaration order, so the cycle reported is stable.
    """
    by_name = actions if isinstance(actions, Mapping) else {a.name: a for a in actions}
    done: set[str] = set()
    for start in by_name:
        path: list[str] = []
        on_path: dict[str, int] = {}
        node: str | None = start
        while node is not None and node in by_name and node not in done:
            if node in on_path:
                return [*path[on_path[node] :], node]
            on_path[node] = len(path)
            path.append(node)
            node = by_name[node].then
        done.update(path)
    return None
