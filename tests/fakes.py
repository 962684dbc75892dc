"""The one test stand-in for the face side of a world, and the session's graph cache.

``FakeClips`` is a ``sim.motion.source.ClipSource`` and ``FakeIdle`` an ``IdleSource``
with tiny, exact behaviour: every face is ``neutral + x * step``; a clip to label k
runs x from its start node to k over 10 frames and ends on node k of every region;
an idle face rests at x = its current node (region 0). The crowd tests use
``neutral`` 0 and ``step`` 1 px in x (x is then the node); the viewer tests a
readable face whose mouth opens with x.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.data.labels import LABELS
from sim.motion.clip import Clip

REGIONS = ("upper", "lower")
N_LANDMARKS = 68


def _x_step() -> np.ndarray:
    step = np.zeros((N_LANDMARKS, 2), np.float32)
    step[:, 0] = 1.0
    return step


class FakeClips:
    """Clips ``neutral + x(t) * step`` (``neutral``, ``step``: (L, 2))."""

    n_landmarks = N_LANDMARKS

    def __init__(self, neutral: np.ndarray | None = None, step: np.ndarray | None = None) -> None:
        self.neutral = np.zeros((N_LANDMARKS, 2), np.float32) if neutral is None else neutral
        self.step = _x_step() if step is None else step
        self.calls: list[tuple[str, str]] = []

    def source_nodes(self) -> dict[str, int]:
        return dict.fromkeys(REGIONS, 0)

    def pose(self, x: np.ndarray) -> np.ndarray:
        """(..., L, 2) faces at ``x`` (...)."""
        x = np.asarray(x, np.float32)[..., None, None]
        return (self.neutral + x * self.step).astype(np.float32)

    def _clip(self, label: str, start, end: int, kind: str) -> Clip:
        self.calls.append((kind, label))
        start = start or self.source_nodes()
        a = float(start[REGIONS[0]])
        x = a + (end - a) * np.linspace(0.0, 1.0, 10, dtype=np.float32)
        paths = {r: np.array([start[r], end]) for r in REGIONS}
        return Clip(self.pose(x), paths, dict.fromkeys(REGIONS, end), label)

    def clip(self, to_label, rng, *, start=None, variation=True) -> Clip:
        return self._clip(to_label, start, LABELS.index(to_label), "clip")

    def hint(self, to_label, rng, *, start=None, fraction=0.35, variation=True) -> Clip:
        return self._clip(to_label, start, LABELS.index(to_label), "hint")

    def to_neutral(self, start, rng, *, variation=True) -> Clip:
        return self._clip("neutral", start, 0, "neutral")


@dataclass
class FakeIdleState:
    """The fake's idle table: the node each face rests on, (R, n)."""

    cur: np.ndarray


class FakeIdle:
    """Holds faces still on their node: the pose is the clips' face at x = node."""

    def __init__(self, clips: FakeClips) -> None:
        self.clips = clips

    def start(self, nodes, rng) -> FakeIdleState:
        return FakeIdleState(np.stack([np.asarray(nodes[r], np.int64) for r in REGIONS]))

    def set_nodes(self, state, rows, nodes) -> None:
        for j, r in enumerate(REGIONS):
            state.cur[j, rows] = nodes[r]

    def advance(self, state, mask, dt, rng, *, anchor) -> None:
        pass

    def write_poses(self, state, out, mask) -> None:
        out[mask] = self.clips.pose(state.cur[0, mask])


def fake_parts(neutral: np.ndarray | None = None, step: np.ndarray | None = None) -> dict:
    """``build_world`` keyword arguments for a world on the fakes."""
    clips = FakeClips(neutral, step)
    return {"clips": clips, "idle": FakeIdle(clips)}


def graph_cache(tmp_path_factory) -> Path:
    """A ``CROWDFACE_CACHE`` folder shared by every test module of this session.

    The builtin graphs are then built once per session (seconds) and loaded after.
    """
    path = tmp_path_factory.getbasetemp() / "graph-cache"
    path.mkdir(exist_ok=True)
    return path
