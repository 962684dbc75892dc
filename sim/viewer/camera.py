"""A 2-D camera (pan and zoom) and the face-to-screen transform, in numpy.

Coordinates: world units with x right and y up; face pixels with y down (DB images);
screen pixels with the origin at the top-left corner and y down (glfw cursor and image
rows). The vertex shader (``shaders/transform.glsl``) implements the same maths in GL
window coordinates (y up); tests compare the two by transform feedback.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MIN_ZOOM = 1e-3
MAX_ZOOM = 1e5


@dataclass
class Camera:
    """Screen pixel ``(w/2, h/2)`` looks at world ``center``; ``zoom`` px per world unit."""

    center: np.ndarray = field(default_factory=lambda: np.zeros(2, np.float64))
    zoom: float = 100.0

    def __post_init__(self) -> None:
        self.center = np.asarray(self.center, np.float64).reshape(2)

    def world_to_screen(self, world: np.ndarray, viewport: tuple[int, int]) -> np.ndarray:
        """World points, shape (..., 2) -> screen pixels (top-left origin, y down)."""
        w, h = viewport
        d = (np.asarray(world, np.float64) - self.center) * self.zoom
        return np.stack([d[..., 0] + w / 2.0, h / 2.0 - d[..., 1]], axis=-1)

    def screen_to_world(self, screen: np.ndarray, viewport: tuple[int, int]) -> np.ndarray:
        """Screen pixels, shape (..., 2) -> world points."""
        w, h = viewport
        s = np.asarray(screen, np.float64)
        return np.stack(
            [
                self.center[0] + (s[..., 0] - w / 2.0) / self.zoom,
                self.center[1] - (s[..., 1] - h / 2.0) / self.zoom,
            ],
            axis=-1,
        )

    def pan_pixels(self, dx: float, dy: float) -> None:
        """Move the view so the world follows a drag of ``(dx, dy)`` screen pixels."""
        self.center = self.center + np.array([-dx, dy]) / self.zoom

    def zoom_at(
        self, factor: float, screen: tuple[float, float], viewport: tuple[int, int]
    ) -> None:
        """Zoom by ``factor`` keeping the world point under ``screen`` fixed."""
        before = self.screen_to_world(np.asarray(screen), viewport)
        self.zoom = float(np.clip(self.zoom * factor, MIN_ZOOM, MAX_ZOOM))
        after = self.screen_to_world(np.asarray(screen), viewport)
        self.center = self.center + (before - after)

    def fit(
        self, lo: np.ndarray, hi: np.ndarray, viewport: tuple[int, int], margin: float = 0.05
    ) -> None:
        """Frame the world box ``lo..hi`` (each shape (2,)) in the viewport."""
        lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
        size = np.maximum(hi - lo, 1e-6)
        w, h = viewport
        self.center = (lo + hi) / 2.0
        self.zoom = float(
            np.clip(min(w / size[0], h / size[1]) * (1.0 - 2 * margin), MIN_ZOOM, MAX_ZOOM)
        )


def face_to_world(
    poses: np.ndarray, positions: np.ndarray, anchors: np.ndarray, face_scale: float
) -> np.ndarray:
    """Landmarks in face pixels -> world.

    Parameters
    ----------
    poses : array_like, shape (N, L, 2)
        Face pixels, y down.
    positions : array_like, shape (N, 2)
        World position of each face's anchor point.
    anchors : array_like, shape (N, 2)
        The face pixel placed at the position.
    face_scale : float
        World units per face pixel.

    Returns
    -------
    ndarray, shape (N, L, 2), float64
    """
    rel = np.asarray(poses, np.float64) - np.asarray(anchors, np.float64)[:, None, :]
    rel[..., 1] *= -1.0
    return np.asarray(positions, np.float64)[:, None, :] + rel * face_scale
