"""The viewer's mind-map side panel: the selected character's map, live and editable.

The panel shows the map of one character (``open_for``) with its mood and personality
bars, lights the path of each stimulus that reaches that character (stimulus ->
emotions it moves -> the action chosen, with the fuzziness draw) and shows stimuli it
copied from others as extra nodes. Edits go through ``LiveEdits`` (one editor per map,
one undo history) and apply at once to every character using that map;
personality edits change the shown character only (personality is per character,
in the scene, not in the map). Ctrl+S saves the map to its YAML file.

The window hands it input in screen pixels (framebuffer) and lets it draw last.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sim.behaviour.live_edits import LiveEdits, mindmap_name_of, personality_of
from sim.behaviour.mindmap import MindMap
from sim.behaviour.mindmap_edit import MindMapEditor
from sim.errors import CrowdfaceError
from sim.viewer.mindmap_draw import MindMapPainter, PanelView, node_pixels
from sim.viewer.mindmap_layout import (
    ACTION,
    E_ACTION,
    E_CHAIN,
    E_STIMULUS,
    EMOTION,
    STIMULUS,
    MapLayout,
    layout_mindmap,
    nearest_edge,
    nearest_node,
)
from sim.viewer.mindmap_live import reaction_path

HELP = """\
mind map panel (M opens it for the selected face)
click           select a node or an edge
scroll, drag    change the selected edge's weight
up / down       weight +- 0.05 (an emotion: personality)
left / right    decay duration -+ 0.5 s;  C: decay curve
L, then click   link: stimulus -> emotion, action -> action
Del             remove the selected edge or node
A / N           add an action / a stimulus at the emotion
P               flag the action as representative
ctrl+Z / ctrl+Y undo / redo;  ctrl+S: save the map
M               close the panel"""

#: Seconds a reaction's path stays lit (fading).
GLOW_S = 3.0
STEP = 0.05
DRAG_PX_PER_UNIT = 200.0
PICK_NODE_PX, PICK_EDGE_PX = 14.0, 8.0
CURVE_ORDER = ("linear", "quadratic", "sigmoid")


class MindMapPanel:
    """Mind-map panel state and input; ``draw`` paints it with ``MindMapPainter``.

    Parameters
    ----------
    ctx : moderngl.Context
    scene_path : path
        The scene the maps were loaded from (saving finds each map's file from it).
    """

    def __init__(self, ctx: Any, scene_path: str | Path) -> None:
        self.painter = MindMapPainter(ctx)
        self.scene_path = Path(scene_path)
        self.open = False
        self.row: int | None = None
        self.edits = LiveEdits()
        self.selected_node: int | None = None
        self.selected_edge: int | None = None
        self.linking = False
        self.status = ""
        self.error = ""
        self.reaction = ""
        self._lit: tuple[np.ndarray, np.ndarray] | None = None
        self._lit_at = -np.inf
        self._seen_events = 0
        self.copied: dict[str, tuple[np.ndarray, str]] = {}
        self._layout: MapLayout | None = None
        self._pending: tuple | None = None  # selection to find again after a relayout
        self.scale = 1

    # -- what is shown ----------------------------------------------------------------
    @staticmethod
    def map_name(world, row: int) -> str:
        """Name of the mind map character ``row`` uses."""
        return mindmap_name_of(world, row)

    def mindmap(self, world) -> MindMap:
        return world.scene.mindmaps[self.map_name(world, self.row)]

    def editor(self, world) -> MindMapEditor:
        return self.edits.editor(world, self.map_name(world, self.row))

    def layout(self, world) -> MapLayout:
        if self._layout is None:
            copied = [(n, w, src) for n, (w, src) in self.copied.items()]
            self._layout = layout_mindmap(self.mindmap(world), copied)
            self._reselect(self._layout)
        return self._layout

    def rect(self, viewport: tuple[int, int]) -> tuple[float, float, float, float]:
        """The panel's pixel rectangle: the right side of the window, below the status."""
        w = min(560.0, max(viewport[0] * 0.45, 200.0))
        return viewport[0] - w, 30.0, w, max(viewport[1] - 64.0, 100.0)

    def contains(self, viewport: tuple[int, int], px: tuple[float, float]) -> bool:
        x, y, w, h = self.rect(viewport)
        return self.open and x <= px[0] <= x + w and y <= px[1] <= y + h

    def open_for(self, world, row: int | None) -> None:
        """Show character ``row``'s map (None: say that a face must be selected)."""
        if row is None:
            self.open = False
            self.status = "select a face first (click it)"
            return
        if row != self.row:
            self.copied = {}
            self._lit = None
            self.reaction = ""
            self._seen_events = len(world.events)
        self.row, self.open = row, True
        self.selected_node = self.selected_edge = self._pending = None
        self.error = ""
        self._layout = None

    def reset(self, world) -> None:
        """After a reload: the maps are the files' again; nothing to undo."""
        self.edits.reset()
        self.open = self.open and self.row is not None and self.row < len(world.names)
        self._layout, self._lit, self.copied, self._pending = None, None, {}, None
        self.selected_node = self.selected_edge = None
        self._seen_events = 0

    # -- live: reactions of the shown character ------------------------------------------
    def follow(self, world, now: float) -> None:
        """Read the world's new events; light the path of the last one for our character."""
        events = world.events
        new, self._seen_events = events[self._seen_events :], len(events)
        if self.row is None:
            return
        me = world.names[self.row]
        for ev in new:
            if ev["target"] != me:
                continue
            if ev["how"] == "copied" and ev["stimulus"] not in self.copied:
                self.copied[ev["stimulus"]] = (self._copied_weights(world, ev), ev["copied_from"])
                self._layout = None
            self._light(world, ev, now)

    def _copied_weights(self, world, ev: dict) -> np.ndarray:
        src = world.row_of(ev["copied_from"])
        w = world.scene.mindmaps[self.map_name(world, src)].as_stimulus(ev["stimulus"])
        return np.zeros(len(world.emotions)) if w is None else np.asarray(w, np.float64)

    def _light(self, world, ev: dict, now: float) -> None:
        if self.open:
            path = reaction_path(self.layout(world), self.mindmap(world), ev)
            self._lit, self._lit_at, self.reaction = (path.nodes, path.edges), now, path.text

    # -- drawing ---------------------------------------------------------------------
    def draw(self, world, viewport: tuple[int, int], now: float) -> None:
        if not self.open or self.row is None:
            return
        lay, mm = self.layout(world), self.mindmap(world)
        ed = self.editor(world)
        lit_n = lit_e = None
        glow = 0.0
        if self._lit is not None:
            lit_n, lit_e = self._lit
            glow = max(0.0, 1.0 - (now - self._lit_at) / GLOW_S)
        row = self.row
        title = f"{world.names[row]}: {mm.name}" + (" *" if ed.dirty else "")
        hint = "L: click the node to link to" if self.linking else "H: panel keys"
        view = PanelView(
            title=title,
            mood=np.asarray(world.moods[row]),
            personality=personality_of(world, row),
            lit_nodes=lit_n,
            lit_edges=lit_e,
            glow=glow,
            reaction=self.reaction,
            selected_node=self.selected_node,
            selected_edge=self.selected_edge,
            status=self.status,
            error=self.error,
            lines=[self._selection_text(lay), hint],
        )
        self.painter.draw(lay, mm, self.rect(viewport), viewport, view, scale=self.scale)

    def _selection_text(self, lay: MapLayout) -> str:
        if self.selected_edge is not None:
            i, j = lay.edges[self.selected_edge]
            kind = lay.edge_kind[self.selected_edge]
            if kind == E_CHAIN:
                return f"chain {lay.names[i]} then {lay.names[j]}"
            return f"edge {lay.names[i]} -> {lay.names[j]}: {lay.weight[self.selected_edge]:.2f}"
        if self.selected_node is not None:
            return f"node {lay.names[self.selected_node]}"
        return "click a node or an edge"

    # -- editing ---------------------------------------------------------------------
    def _apply(self, world, edit) -> bool:
        """Run ``edit(editor)`` on the shown map and apply it live; errors are shown."""
        try:
            self.status = self.edits.apply(world, self.map_name(world, self.row), edit)
        except CrowdfaceError as exc:
            self.error = " ".join(str(exc).split())
            return False
        self.error = ""
        self._relayout()
        return True

    def _relayout(self) -> None:
        """The map changed: lay it out again on next use, keeping the selection by name."""
        old, self._layout, self._lit = self._layout, None, None
        node, edge = self.selected_node, self.selected_edge
        self.selected_node = self.selected_edge = None
        if old is None:
            return
        if node is not None:
            self._pending = ("node", int(old.kind[node]), old.names[node])
        elif edge is not None:
            i, j = old.edges[edge].tolist()
            self._pending = ("edge", int(old.edge_kind[edge]), old.names[i], old.names[j])

    def _reselect(self, lay: MapLayout) -> None:
        pending, self._pending = self._pending, None
        if pending is None:
            return
        if pending[0] == "node":
            hits = [
                k
                for k, (kd, n) in enumerate(zip(lay.kind.tolist(), lay.names, strict=True))
                if kd == pending[1] and n == pending[2]
            ]
            self.selected_node = hits[0] if hits else None
        else:
            self.selected_edge = _edge_index(lay, *pending[1:])

    def undo(self, world) -> None:
        self.status = self.edits.undo(world) or "nothing to undo"
        self.error = ""
        self._relayout()

    def redo(self, world) -> None:
        self.status = self.edits.redo(world) or "nothing to redo"
        self.error = ""
        self._relayout()

    def set_personality(self, world, emotion: int, delta: float) -> None:
        self.status = self.edits.personality(world, self.row, emotion, delta)

    def change_weight(self, world, delta: float) -> None:
        """Change the selected edge's weight by ``delta`` (refused outside [0, 1])."""
        lay = self.layout(world)
        k = self.selected_edge
        if k is None:
            self.status = "select an edge first"
            return
        kind = int(lay.edge_kind[k])
        i, j = lay.edges[k].tolist()
        value = round(float(lay.weight[k]) + delta, 2)
        if kind == E_ACTION:
            self._apply(world, lambda ed: ed.set_action_weight(lay.names[j], value))
        elif kind == E_STIMULUS and not lay.copied[i]:
            self._apply(world, lambda ed: ed.set_stimulus_weight(lay.names[i], lay.names[j], value))
        else:
            self.status = "this edge has no weight to change"
            return

    def _find_edge(self, world, kind: int, a: str, b: str) -> int | None:
        return _edge_index(self.layout(world), kind, a, b)

    def remove_selected(self, world) -> None:
        lay = self.layout(world)
        if self.selected_edge is not None:
            k = self.selected_edge
            i, j = lay.edges[k].tolist()
            kind = int(lay.edge_kind[k])
            if kind == E_STIMULUS and not lay.copied[i]:
                self._apply(world, lambda ed: ed.set_stimulus_weight(lay.names[i], lay.names[j], 0))
            elif kind == E_CHAIN:
                self._apply(world, lambda ed: ed.set_then(lay.names[i], None))
            elif kind == E_ACTION:
                self._apply(world, lambda ed: ed.remove_action(lay.names[j]))
            self.selected_edge = None
        elif self.selected_node is not None:
            i = self.selected_node
            kind = int(lay.kind[i])
            if kind == ACTION:
                self._apply(world, lambda ed: ed.remove_action(lay.names[i]))
            elif kind == STIMULUS and not lay.copied[i]:
                self._apply(world, lambda ed: ed.remove_stimulus(lay.names[i]))
            else:
                self.status = "only actions and stimuli can be removed"
            self.selected_node = None

    def _emotion_of_selection(self, lay: MapLayout) -> str | None:
        if self.selected_node is not None and lay.emotion_of[self.selected_node] >= 0:
            return lay.names[1 + int(lay.emotion_of[self.selected_node])]
        return None

    def add_action(self, world) -> None:
        lay = self.layout(world)
        emotion = self._emotion_of_selection(lay)
        if emotion is None:
            self.status = "select an emotion first"
            return
        name = _fresh(f"{emotion}_act", self.mindmap(world).actions)
        self._apply(world, lambda ed: ed.add_action(name, emotion, 0.5))

    def add_stimulus(self, world) -> None:
        lay = self.layout(world)
        emotion = self._emotion_of_selection(lay)
        if emotion is None:
            self.status = "select an emotion first"
            return
        name = _fresh("stimulus", self.mindmap(world).stimuli)
        self._apply(world, lambda ed: ed.add_stimulus(name, {emotion: 0.5}))

    def toggle_representative(self, world) -> None:
        lay = self.layout(world)
        i = self.selected_node
        if i is None or lay.kind[i] != ACTION:
            self.status = "select an action first"
            return
        emotion = lay.names[1 + int(lay.emotion_of[i])]
        flag = None if lay.representative[i] else lay.names[i]
        self._apply(world, lambda ed: ed.set_representative(emotion, flag))

    def link(self, world, target: int) -> None:
        """Make an edge from the selected node to ``target``."""
        lay = self.layout(world)
        src = self.selected_node
        self.linking = False
        if src is None:
            return
        a, b = int(lay.kind[src]), int(lay.kind[target])
        na, nb = lay.names[src], lay.names[target]
        if a == STIMULUS and b == EMOTION and not lay.copied[src]:
            self._apply(world, lambda ed: ed.set_stimulus_weight(na, nb, 0.5))
        elif a == ACTION and b == ACTION:
            self._apply(world, lambda ed: ed.set_then(na, nb))
        else:
            self.status = "link a stimulus to an emotion, or an action to an action"

    def param(self, world, key: str, value) -> None:
        self._apply(world, lambda ed: ed.set_param(key, value))

    def save(self, world) -> str | None:
        """Save the shown map to its file; the error message, or None."""
        name = self.map_name(world, self.row)
        try:
            path = self.edits.save(world, self.scene_path, name)
        except CrowdfaceError as exc:
            self.error = f"save failed: {' '.join(str(exc).split())}"
            return self.error
        self.error, self.status = "", f"saved {name} to {path.name}"
        return None

    # -- input (framebuffer pixels) ----------------------------------------------------
    def click(self, world, viewport: tuple[int, int], px: tuple[float, float]) -> None:
        lay = self.layout(world)
        pos = node_pixels(lay, self.rect(viewport), self.scale)
        node, dn = nearest_node(lay, np.asarray(px), pos)
        if self.linking:
            if dn <= PICK_NODE_PX:
                self.link(world, node)
            else:
                self.linking = False
            return
        if dn <= PICK_NODE_PX:
            self.selected_node, self.selected_edge = node, None
            return
        edge, de = nearest_edge(lay, np.asarray(px), pos)
        if de <= PICK_EDGE_PX:
            self.selected_node, self.selected_edge = None, edge
        else:
            self.selected_node = self.selected_edge = None

    def scroll(self, world, dy: float) -> None:
        self.change_weight(world, STEP * float(np.sign(dy)))

    def drag(self, world, dy_px: float) -> None:
        """A vertical drag: up raises the selected edge's weight."""
        self.change_weight(world, -dy_px / DRAG_PX_PER_UNIT)

    def key(self, world, glfw, key: int, mods: int) -> bool:
        """Handle a key press meant for the panel; False if it is not one."""
        ctrl = bool(mods & glfw.MOD_CONTROL)
        lay = self.layout(world)
        if ctrl and key == glfw.KEY_Z:
            (self.redo if mods & glfw.MOD_SHIFT else self.undo)(world)
        elif ctrl and key == glfw.KEY_Y:
            self.redo(world)
        elif key in (glfw.KEY_UP, glfw.KEY_DOWN):
            delta = STEP if key == glfw.KEY_UP else -STEP
            node = self.selected_node
            if self.selected_edge is None and node is not None and lay.kind[node] == EMOTION:
                self.set_personality(world, int(lay.emotion_of[node]), delta)
            else:
                self.change_weight(world, delta)
        elif key in (glfw.KEY_LEFT, glfw.KEY_RIGHT):
            d = self.mindmap(world).params.decay_duration
            self.param(world, "duration", max(0.0, d + (0.5 if key == glfw.KEY_RIGHT else -0.5)))
        elif key == glfw.KEY_C:
            curve = self.mindmap(world).params.decay_curve
            self.param(world, "curve", CURVE_ORDER[(CURVE_ORDER.index(curve) + 1) % 3])
        elif key in (glfw.KEY_DELETE, glfw.KEY_BACKSPACE):
            self.remove_selected(world)
        elif key == glfw.KEY_A:
            self.add_action(world)
        elif key == glfw.KEY_N:
            self.add_stimulus(world)
        elif key == glfw.KEY_P:
            self.toggle_representative(world)
        elif key == glfw.KEY_L:
            self.linking = self.selected_node is not None
            self.status = "click the node to link to" if self.linking else "select a node first"
        else:
            return False
        return True

    def release(self) -> None:
        self.painter.release()


def _edge_index(lay: MapLayout, kind: int, a: str, b: str) -> int | None:
    """Index of the edge ``a -> b`` of ``kind`` in ``lay``, or None."""
    for k, (i, j) in enumerate(lay.edges.tolist()):
        if lay.edge_kind[k] == kind and lay.names[i] == a and lay.names[j] == b:
            return k
    return None


def _fresh(stem: str, taken) -> str:
    k = 1
    while f"{stem}{k}" in taken:
        k += 1
    return f"{stem}{k}"
