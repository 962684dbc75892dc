"""Live edits of a running world's mind maps and personalities, with one undo history.

One ``MindMapEditor`` per map name; every accepted edit is applied at once to the world
(``World.update_mindmap``: every character using that map) and recorded, as are
personality edits of one character (``World.set_personality``), so undo and redo walk
both kinds in the order they were made. Nothing here draws; the viewer's panel turns
clicks and keys into these calls.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from sim.behaviour.mindmap import MindMap
from sim.behaviour.mindmap_edit import MindMapEditor
from sim.errors import CrowdfaceError

Edit = Callable[[MindMapEditor], MindMap]


# The two reads of a world's tables the live edits need, in one place.
def mindmap_name_of(world, row: int) -> str:
    """Name of the mind map character ``row`` uses."""
    return world.layout.mindmaps[int(world.tables.placement.mindmap_id[row])]


def personality_of(world, row: int) -> np.ndarray:
    """Character ``row``'s personality, shape (E,) float32 (a copy)."""
    return np.array(world.tables.mood.personality[row], np.float32)


class LiveEdits:
    """Editors of a world's mind maps and the shared undo/redo history.

    Methods take the world (it may be replaced by a reload; call ``reset`` then) and
    raise ``CrowdfaceError`` subclasses with the loader's message when an edit is
    refused; a refused edit changes nothing.
    """

    def __init__(self) -> None:
        self.editors: dict[str, MindMapEditor] = {}
        self._history: list[tuple] = []  # ("map", name) | ("personality", row, old, new)
        self._future: list[tuple] = []

    def reset(self) -> None:
        """Forget every editor and the history (after the world was rebuilt from files)."""
        self.editors.clear()
        self._history.clear()
        self._future.clear()

    def editor(self, world, name: str) -> MindMapEditor:
        if name not in self.editors:
            self.editors[name] = MindMapEditor(world.scene.mindmaps[name])
        return self.editors[name]

    def apply(self, world, name: str, edit: Edit) -> str:
        """Run ``edit`` on map ``name``'s editor and apply the result live; what changed."""
        ed = self.editor(world, name)
        mm = edit(ed)  # MindMapError: refused by the loader's checks, nothing changed
        try:
            world.update_mindmap(name, mm)
        except CrowdfaceError:  # e.g. an expression the world's database lacks
            ed.revert()
            raise
        self._history.append(("map", name))
        self._future.clear()
        return ed.last_edit or ""

    def personality(self, world, row: int, emotion: int, delta: float) -> str:
        """Character ``row``'s personality on emotion column ``emotion`` + ``delta``."""
        old = personality_of(world, row)
        new = old.copy()
        new[emotion] = np.clip(round(float(old[emotion]) + delta, 2), 0.0, 1.0)
        world.set_personality(row, new)
        self._history.append(("personality", row, old, new))
        self._future.clear()
        return f"personality {world.emotions[emotion]} = {new[emotion]:.2f}"

    def undo(self, world) -> str | None:
        """Step back the last edit (of any map, or a personality); None if none."""
        if not self._history:
            return None
        item = self._history.pop()
        self._future.append(item)
        return "undo: " + self._step(world, item, back=True)

    def redo(self, world) -> str | None:
        if not self._future:
            return None
        item = self._future.pop()
        self._history.append(item)
        return "redo: " + self._step(world, item, back=False)

    def _step(self, world, item: tuple, back: bool) -> str:
        if item[0] == "map":
            ed = self.editors[item[1]]
            what = ed.undo() if back else ed.redo()
            world.update_mindmap(item[1], ed.mindmap)  # a state accepted before
            return what or ""
        _, row, old, new = item
        world.set_personality(row, old if back else new)
        return f"personality of {world.names[row]}"

    def save(self, world, scene_path: str | Path, name: str) -> Path:
        """Write map ``name`` to the file it came from (see ``mindmap_save``)."""
        from sim.behaviour.mindmap_save import locate, save_mindmap

        ed = self.editor(world, name)
        return save_mindmap(ed, locate(scene_path, name), emotions=tuple(world.emotions))
