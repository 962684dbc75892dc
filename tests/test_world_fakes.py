"""Helpers of the crowd tests (no tests here): stand-ins for the synthesiser and idle
motion in system tests, and one graph cache folder for the whole test session.

They follow the contract of ``sim.motion.synth.Synthesizer`` and
``sim.motion.idle.IdleMotion`` with tiny, exact behaviour: a clip to label k is 10
frames moving every landmark by k px in x, ending on node k of every region.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.data.labels import LABELS
from sim.motion.clip import Clip

REGIONS = ("upper", "lower")
N_LANDMARKS = 68
NEUTRAL = np.zeros((N_LANDMARKS, 2), np.float32)


class FakeSynth:
    n_landmarks = N_LANDMARKS

    def __init__(self) -> None:
        self.calls: list[tuple[str, str]] = []

    def source_nodes(self) -> dict[str, int]:
        return dict.fromkeys(REGIONS, 0)

    def _clip(self, label: str, start: dict[str, int], end: int, kind: str) -> Clip:
        self.calls.append((kind, label))
        a = float(start[REGIONS[0]])
        t = np.linspace(0.0, 1.0, 10, dtype=np.float32)
        x = a + (end - a) * t
        frames = np.zeros((10, N_LANDMARKS, 2), np.float32)
        frames[:, :, 0] = x[:, None]
        paths = {r: np.array([start[r], end]) for r in REGIONS}
        return Clip(frames, paths, dict.fromkeys(REGIONS, end), label)

    def clip(self, to_label, rng, *, start=None, variation=True) -> Clip:
        start = start or self.source_nodes()
        return self._clip(to_label, start, LABELS.index(to_label), "clip")

    def hint(self, to_label, rng, *, start=None, fraction=0.35, variation=True) -> Clip:
        start = start or self.source_nodes()
        return self._clip(to_label, start, LABELS.index(to_label), "hint")

    def to_neutral(self, start, rng, *, variation=True) -> Clip:
        return self._clip("neutral", start, 0, "neutral")


@dataclass
class FakeIdleState:
    nodes: dict[str, np.ndarray]


class FakeIdle:
    """Holds nodes still; the pose of node k is every landmark at x = k."""

    def start(self, nodes, rng) -> FakeIdleState:
        return FakeIdleState({r: np.asarray(v).copy() for r, v in nodes.items()})

    def advance(self, state, mask, dt, rng) -> None:
        pass

    def write_poses(self, state, out, mask) -> None:
        out[mask, :, 0] = state.nodes[REGIONS[0]][mask][:, None]
        out[mask, :, 1] = 0.0

    def nodes(self, state):
        return state.nodes

    def set_nodes(self, state, rows, nodes) -> None:
        for r, v in nodes.items():
            state.nodes[r][rows] = v


def graph_cache(tmp_path_factory) -> Path:
    """A ``CROWDFACE_CACHE`` folder shared by every test module of this session.

    The builtin graphs are then built once per session (seconds) and loaded after.
    """
    path = tmp_path_factory.getbasetemp() / "graph-cache"
    path.mkdir(exist_ok=True)
    return path
