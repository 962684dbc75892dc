"""The crowd's ``World``: one esper context, the columnar tables and the tick's systems.

A ``World`` is assembled, not built here: ``sim.assembly.build_world`` turns a scene
into layout rows, tables, a clip source and systems and hands them over. Each World
is its own esper context (a unique name, switched to on every step and deleted by
``close``), so several worlds (tests, a reloaded scene) never share entities. The
viewer reads ``positions``, ``poses`` and ``moods`` and never writes them.
"""

from __future__ import annotations

import itertools
import weakref
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import esper
import numpy as np
from scipy.spatial import cKDTree

from sim.actions import ActionTable
from sim.behaviour.mindmap import MindMap
from sim.errors import SceneError
from sim.eventlog import event_record
from sim.frames import FrameStore
from sim.layout import Layout
from sim.scene.schema import Scene
from sim.tables import NO_ACTION, ClipKind, Tables
from sim.tick import Clock, Stimulus, StimulusBatch, TickQueues

if TYPE_CHECKING:
    from sim.face.play import PlayingPoses
    from sim.motion.graph import MotionGraphs
    from sim.motion.source import ClipSource
    from sim.recorder import Tracks

_ids = itertools.count(1)


class World:
    """A running scene (make one with ``sim.assembly.build_world``).

    Parameters
    ----------
    scene : the loaded ``Scene``.
    seed : the seed of ``rng``.
    rng : the world's one generator (the systems hold the same object).
    layout : the characters' starting rows.
    tables : the columnar state, filled from ``layout``.
    index : spatial index over the positions (None without characters).
    clock, queues : shared with the systems.
    actions : every performing action by code.
    store : the clip frame store.
    clips : the clip source.
    components : per esper entity, its components (a named character's, ``Character``
        first, or a crowd's, ``Crowd`` first: ``components``' docstring).
    knowledge : row -> the character's ``Knowledge`` (made on first use).
    systems : step name (``systems.order.PRIORITY``) -> processor, in tick order.
    priority : step name -> esper priority.
    tracks : the recording (None when not recording).
    mindmaps : mind maps by ``mindmap_id``.
    graphs : the motion graphs behind ``clips`` (None when a stand-in makes the clips).
    playing_poses : writes the poses of playing faces, which a tick leaves unwritten.
    """

    def __init__(
        self,
        *,
        scene: Scene,
        seed: int,
        rng: np.random.Generator,
        layout: Layout,
        tables: Tables,
        index: cKDTree | None,
        clock: Clock,
        queues: TickQueues,
        actions: ActionTable,
        store: FrameStore,
        clips: ClipSource,
        components: list[tuple[Any, ...]],
        knowledge: Sequence[Any],
        systems: dict[str, esper.Processor],
        priority: Mapping[str, int],
        tracks: Tracks | None,
        mindmaps: list,
        graphs: MotionGraphs | None = None,
        playing_poses: PlayingPoses | None = None,
    ) -> None:
        self.scene, self.seed, self.rng = scene, seed, rng
        self.tick_rate = float(scene.tick_rate)
        self.dt = 1.0 / self.tick_rate
        self.emotions = tuple(scene.emotions)
        self.layout, self.tables, self.index = layout, tables, index
        self.clock, self.queues, self.actions = clock, queues, actions
        self.store, self.synth, self.tracks, self.graphs = store, clips, tracks, graphs
        self.systems = dict(systems)
        # a tick leaves the poses of playing faces unwritten: ``poses`` writes them
        self._playing_poses = playing_poses
        self.mindmap_list = mindmaps
        self.names = layout.names  # made when read (``sim.rows.RowNames``)
        self.knowledge = knowledge
        self._events: list[dict] = []
        self._composed_at = -1  # tick of the last composition of ``poses``
        self._ctx = f"crowdface-world-{next(_ids)}"
        previous = esper.current_world
        esper.switch_world(self._ctx)
        self.entities = [esper.create_entity(*comps) for comps in components]
        for name, proc in self.systems.items():
            esper.add_processor(proc, priority=priority[name])
        esper.switch_world(previous)
        self._finalizer = weakref.finalize(self, _drop_context, self._ctx)

    @property
    def idle(self):
        """The idle-motion state table (None when the scene turns idle motion off)."""
        return self.tables.idle

    # -- contract: what viewers and commands read --------------------------------------
    @property
    def tick(self) -> int:
        return self.clock.tick

    @property
    def time(self) -> float:
        return self.clock.tick * self.dt

    @property
    def positions(self) -> np.ndarray:
        """(N, 2) float32 metres."""
        return self.tables.placement.position

    @property
    def poses(self) -> np.ndarray:
        """(N, L, 2) float32 face pixels: the composed faces (identity, expression, life)."""
        looks = self.tables.appearance
        if self._composed_at != self.clock.tick:  # composed where read, once per tick
            if self._playing_poses is not None:
                self._playing_poses.sync()
            if looks is not None:
                from sim.face.table import compose_table

                compose_table(self.tables.face.pose, looks, self.tables.life)
            self._composed_at = self.clock.tick
        return self.tables.face.pose if looks is None else looks.pose

    @property
    def face(self):
        """The appearance table (identities, composed poses); None without graphs."""
        return self.tables.appearance

    @property
    def life(self):
        """The life table (blinks, eyes, head, latency, time warp); None without graphs.

        Its ``head`` is written here: a tick leaves it to its readers (``LifeTable.settle``).
        """
        life = self.tables.life
        if life is not None:
            life.settle()
        return life

    @property
    def crowd_of(self) -> list[str]:
        """Each character's crowd name, "" for named characters."""
        return self.layout.rows.crowd_of()

    @property
    def moods(self) -> np.ndarray:
        """(N, E) float32."""
        return self.tables.mood.mood

    @property
    def events(self) -> list[dict]:
        """Every stimulus received so far (the events.jsonl records), in order."""
        raw, done = self.queues.log, self._events
        done.extend(event_record(r, self.names, self.emotions) for r in raw.records(len(done)))
        return done

    def step(self) -> None:
        """Advance one fixed tick."""
        esper.switch_world(self._ctx)
        self.clock.time = self.clock.tick * self.dt
        esper.process(self.dt)
        self.clock.tick += 1

    def run(self, seconds: float) -> None:
        """Advance ``round(seconds * tick_rate)`` ticks."""
        for _ in range(self.ticks_for(seconds)):
            self.step()

    def ticks_for(self, seconds: float) -> int:
        return int(round(seconds * self.tick_rate))

    def stimulus_names(self) -> list[str]:
        """Every stimulus of the scene's mind maps, then its world stimuli, in scene order."""
        out: dict[str, None] = {}
        for mm in self.scene.mindmaps.values():
            out.update(dict.fromkeys(mm.stimuli))
        out.update(dict.fromkeys(self.scene.world_stimuli))
        return list(out)

    def send_stimulus(self, target: int, name: str, source: int | None = None) -> None:
        """Queue ``name`` for character ``target`` from ``source`` (None: the player)."""
        self._check_row(target, "target")
        if source is not None:
            self._check_row(source, "source")
        self.queues.stimuli.append(
            Stimulus(int(target), name, -1 if source is None else int(source))
        )

    def world_stimulus(
        self,
        name: str,
        position: np.ndarray | tuple[float, float],
        radius: float,
        weights: Mapping[str, float] | None = None,
    ) -> None:
        """Queue a world stimulus (own weights) for everyone within ``radius`` of ``position``."""
        if weights is None:
            if name not in self.scene.world_stimuli:
                known = ", ".join(self.scene.world_stimuli) or "none"
                raise SceneError(f"unknown world stimulus {name!r} (known: {known})")
            vec = self.scene.world_stimuli[name]
        else:
            vec = np.zeros(len(self.emotions), np.float32)
            for e, w in weights.items():
                if e not in self.emotions or not 0.0 <= float(w) <= 1.0:
                    raise SceneError(f"world stimulus {name!r}: bad weight {e}={w!r}")
                vec[self.emotions.index(e)] = w
        if radius < 0:
            raise SceneError(f"world stimulus {name!r}: radius must be >= 0, got {radius}")
        origin = (float(position[0]), float(position[1]))
        rows = self.rows_within(position, radius)
        zeros = np.zeros(len(rows), np.int64)  # one batch: a blast reaches thousands
        batch = StimulusBatch(rows, [name], zeros, zeros - 1, zeros, vec, origin)
        self.queues.stimuli.append(batch)

    def update_mindmap(self, name: str, mindmap: MindMap) -> np.ndarray:
        """Swap mind map ``name`` for ``mindmap`` (an edit), live, for every character
        using it; return their rows.

        The world is updated in place, no rebuild: the map list the systems read, the
        action table (codes renumbered; the action each face shows, the next action of
        its ``then:`` chain and every clip asked for but not made yet keep their names,
        and ones naming a removed action are dropped), and the decay parameters of those
        rows. Moods, faces and what each character learned are kept. ``mindmap`` must
        be over the scene's emotions and ask only for expressions the graphs carry.
        """
        names = list(self.layout.mindmaps)
        if name not in names:
            raise SceneError(f"no mind map {name!r} (known: {', '.join(names)})")
        if tuple(mindmap.emotions) != self.emotions:
            raise SceneError(f"mind map {name!r}: emotions differ from the scene's")
        if self.graphs is not None:  # as sim.assembly.check_labels, for this map
            for action in mindmap.actions.values():
                for region, g in self.graphs.regions.items():
                    if action.label not in g.peak_counts():
                        raise SceneError(
                            f"mind map {name!r}: action {action.name!r} needs expression "
                            f"{action.label!r}, which no peak of region {region!r} of "
                            f"database {self.scene.database.spec!r} carries"
                        )
        mid = names.index(name)
        old = self.mindmap_list[mid]
        self.scene.mindmaps[name] = mindmap
        self.mindmap_list[mid] = mindmap
        for proc in self.systems.values():  # systems hold their own list of the maps
            maps = getattr(proc, "mindmaps", None)
            if isinstance(maps, list) and len(maps) == len(self.mindmap_list):
                maps[mid] = mindmap
        fresh = ActionTable(self.mindmap_list, self.emotions)
        remap = np.full(len(self.actions.names) + 1, NO_ACTION, np.int32)  # [-1]: none
        for m, codes in enumerate(self.actions.code):
            for aname, code in codes.items():
                remap[code] = fresh.code[m].get(aname, NO_ACTION)
        face, rq = self.tables.face, self.tables.requests
        face.action[:] = remap[face.action]
        face.chain_next[:] = remap[face.chain_next]
        asked = (rq.kind == ClipKind.ACTION) | (rq.kind == ClipKind.HINT)
        rq.action[asked] = remap[rq.action[asked]]
        rq.kind[asked & (rq.action == NO_ACTION)] = ClipKind.NONE  # its action was removed
        for req in self.queues.requests:  # batches not merged into the table yet
            if req.kind in (ClipKind.ACTION, ClipKind.HINT):
                req.actions = remap[req.actions]
                keep = req.actions != NO_ACTION
                req.rows, req.labels, req.actions = (
                    req.rows[keep],
                    req.labels[keep],
                    req.actions[keep],
                )
        vars(self.actions).update(vars(fresh))  # systems keep their reference to the table
        rows = np.flatnonzero(self.tables.placement.mindmap_id == mid)
        if old.params != mindmap.params:
            prm = mindmap.params
            self.tables.decay.configure(
                rows,
                duration=prm.decay_duration,
                curve=prm.decay_curve,
                hint_interval=prm.hint_interval,
            )
        return rows

    def set_personality(self, row: int, personality: np.ndarray) -> None:
        """Character ``row``'s personality (E,), in [0, 1], from now on (a live edit)."""
        self._check_row(row, "row")
        v = np.asarray(personality, np.float32)
        if v.shape != (len(self.emotions),) or not np.all((v >= 0) & (v <= 1)):
            raise SceneError(f"personality: expected {len(self.emotions)} values in [0, 1]")
        self.tables.mood.personality[row] = v

    def current_action(self, i: int) -> str | None:
        """The performing action character ``i`` shows now (None when idle)."""
        code = int(self.tables.face.action[i])
        return None if code == NO_ACTION else self.actions.names[code]

    def row_of(self, name: str) -> int:
        """The row of the character ``name`` (KeyError when there is none)."""
        return self.layout.rows.row_of(name)

    def crowd_rows(self, crowd: str) -> np.ndarray:
        """Rows (sorted, int64) of the members of the generated crowd ``crowd``."""
        return self.layout.rows.crowd_rows(crowd)

    def rows_within(self, position: np.ndarray | tuple[float, float], radius: float) -> np.ndarray:
        """Rows (sorted) of characters within ``radius`` of ``position``."""
        if self.index is None:
            return np.zeros(0, np.int64)
        idx = self.index.query_ball_point(np.asarray(position, np.float64), float(radius))
        return np.sort(np.asarray(idx, np.int64))

    def close(self) -> None:
        """Delete this world's esper context (also done when the World is collected)."""
        self._finalizer()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def nbytes(self) -> int:
        """Bytes held by the tables' columns."""
        return self.tables.nbytes()

    def _check_row(self, i: int, what: str) -> None:
        if not 0 <= int(i) < len(self.names):
            raise SceneError(f"{what}: no character {i} (the scene has {len(self.names)})")


def _drop_context(name: str) -> None:
    if name in esper.list_worlds():
        if esper.current_world == name:
            esper.switch_world("default")
        esper.delete_world(name)
