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


def fake_world(scene, seed):
    """A real World over ``scene`` on the shared face fakes: the template face, whose
    mouth opens 2 px per label index (no motion graphs needed)."""
    from fakes import fake_parts

    from sim.assembly import build_world

    step = np.zeros((68, 2), np.float32)
    step[48:68, 1] = 2.0
    return build_world(scene, seed=seed, **fake_parts(template_face(), step))
