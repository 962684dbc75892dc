"""Small fakes and image helpers shared by the viewer tests (no GL here)."""

from __future__ import annotations

import numpy as np

from sim.data.labels import EMOTIONS
from sim.viewer.contours import template_face
from sim.viewer.palette import BACKGROUND


def known_pose() -> np.ndarray:
    """A (68, 2) face: the builtin database's first frame when it exists, else the template."""
    try:
        from sim.data.builtin import generate
    except ImportError:
        return template_face()
    return np.asarray(generate("builtin", seed=0).sequences[0].frames[0], np.float32)


def fake_tracks(T: int = 20, N: int = 12, tick_rate: float = 10.0, seed: int = 0) -> dict:
    """Tracks in the ``tracks.npz`` layout: faces on a grid, moods rising mid-run."""
    rng = np.random.default_rng(seed)
    face = known_pose()
    poses = np.repeat(np.repeat(face[None, None], N, axis=1), T, axis=0).astype(np.float32)
    bump = np.sin(np.linspace(0.0, np.pi, T))[:, None]
    poses[:, :, 48:68, 1] += (12.0 * bump * rng.uniform(0.5, 1.0, N))[:, :, None]
    moods = np.zeros((T, N, len(EMOTIONS)), np.float32)
    for n in range(N):
        if n % 4:  # every fourth face stays neutral
            moods[:, n, n % len(EMOTIONS)] = 0.8 * bump[:, 0]
    cols = int(np.ceil(np.sqrt(N)))
    grid = np.arange(N)
    positions = np.stack([grid % cols, grid // cols], axis=1).astype(np.float32) * 1.5
    return {
        "poses": poses,
        "moods": moods,
        "positions": positions,
        "names": np.array([f"c{i}" for i in range(N)]),
        "emotions": np.array(EMOTIONS),
        "tick_rate": np.float64(tick_rate),
        "times": np.arange(T) / tick_rate,
    }


def background_u8() -> np.ndarray:
    return np.round(np.asarray(BACKGROUND) * 255).astype(np.int16)


def ink_mask(image: np.ndarray, tol: int = 24) -> np.ndarray:
    """(H, W) bool: pixels that differ from the background colour."""
    return np.abs(image.astype(np.int16) - background_u8()).max(axis=-1) > tol


def tints(image: np.ndarray, mask: np.ndarray, min_pixels: int = 20) -> set[tuple[int, int, int]]:
    """Distinct colours (quantised to 1/8 steps) covering at least ``min_pixels`` pixels."""
    q = (image[mask] // 32).astype(np.int64)
    keys, counts = np.unique(q[:, 0] * 64 + q[:, 1] * 8 + q[:, 2], return_counts=True)
    return {(k // 64, k // 8 % 8, k % 8) for k in keys[counts >= min_pixels]}


# -- a small scene and face stand-ins for the window tests ------------------------------

SCENE = """\
name: square
seed: 3
tick_rate: 20
duration: 10s
perception: {radius: 1.2, refractory: 2s, max_hops: 1}
face: {hold: 300ms}
world_stimuli:
  bang: {fear: 0.9, surprise: 0.8}
mindmaps:
  folk:
    stimuli:
      gift: {happiness: 0.9}
      insult: {anger: 0.8}
    actions:
      smile: {label: happiness, emotion: happiness, weight: 0.4}
      frown: {label: anger, emotion: anger, weight: 0.4}
      gasp: {label: surprise, emotion: surprise, weight: 0.4}
      cower: {label: fear, emotion: fear, weight: 0.4}
    mood: {alpha: 0.6, beta: 0.5}
    decay: {duration: 3s, curve: linear}
characters:
  - {name: ann, position: [0, 0], mindmap: folk, personality: {happiness: 0.1}}
  - {name: ben, position: [3, 0], mindmap: folk, personality: {happiness: 0.1}}
  - {name: cat, position: [0, 3], mindmap: folk, personality: {happiness: 0.1}}
  - {name: dan, position: [3, 3], mindmap: folk, personality: {happiness: 0.1}}
"""


class FaceSynth:
    """Synthesiser stand-in (``sim.motion.synth.Synthesizer`` contract): a clip to label
    k opens the template face's mouth by 2k px over 10 frames."""

    n_landmarks = 68
    regions = ("upper", "lower")

    def source_nodes(self) -> dict[str, int]:
        return dict.fromkeys(self.regions, 0)

    def _clip(self, label: str, start, end: int):
        from sim.motion.clip import Clip

        start = start or self.source_nodes()
        a = float(start[self.regions[0]])
        t = np.linspace(0.0, 1.0, 10, dtype=np.float32)
        frames = np.repeat(template_face()[None], 10, axis=0)
        frames[:, 48:68, 1] += (2.0 * (a + (end - a) * t))[:, None]
        paths = {r: np.array([start[r], end]) for r in self.regions}
        return Clip(frames, paths, dict.fromkeys(self.regions, end), label)

    def clip(self, to_label, rng, *, start=None, variation=True):
        from sim.data.labels import LABELS

        return self._clip(to_label, start, LABELS.index(to_label))

    def hint(self, to_label, rng, *, start=None, fraction=0.35, variation=True):
        return self.clip(to_label, rng, start=start)

    def to_neutral(self, start, rng, *, variation=True):
        return self._clip("neutral", start, 0)


class FaceIdle:
    """Idle-motion stand-in: idle faces show the template face."""

    def start(self, nodes, rng):
        return {r: np.asarray(v).copy() for r, v in nodes.items()}

    def advance(self, state, mask, dt, rng) -> None:
        pass

    def write_poses(self, state, out, mask) -> None:
        out[mask] = template_face()

    def nodes(self, state):
        return state

    def set_nodes(self, state, rows, nodes) -> None:
        for r, v in nodes.items():
            state[r][rows] = v


def fake_world(scene, seed):
    """A real World over ``scene`` with the face stand-ins (no motion graphs needed)."""
    from sim.world import World

    return World(scene, seed=seed, synthesizer=FaceSynth(), idle_motion=FaceIdle())
