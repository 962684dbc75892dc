"""Scenes: YAML -> typed ``Scene`` objects (see ``sim.scene.schema``)."""

from sim.scene.loader import load_scene
from sim.scene.schema import Scene

__all__ = ["Scene", "load_scene"]
