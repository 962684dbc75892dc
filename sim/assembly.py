"""Assembly: a scene -> a ready ``World`` (layout rows, tables, clip source, systems).

The one place that wires the simulation together; the CLI, the viewer, the tests and
the benchmarks call ``build_world``. ``sim.world`` and the systems never import this
module (the layering test, ``tests/test_layers.py``, keeps it so).
"""

from __future__ import annotations

import gc
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from components import Affection, Character, Crowd, FaceTrack, Knowledge, Mood, Personality
from sim.actions import ActionTable
from sim.behaviour.decay import DecayPool
from sim.errors import SceneError
from sim.face.play import PlayingPoses
from sim.face.table import build_face_table
from sim.frames import FrameStore
from sim.layout import Layout, layout_rows
from sim.motion.idle import IdleMotion
from sim.recorder import Tracks
from sim.rows import ByRow, PerBlock, Sparse
from sim.scene.schema import Scene
from sim.tables import (
    ContagionTable,
    FaceTable,
    MoodTable,
    PlacementTable,
    RequestTable,
    Tables,
)
from sim.tick import Clock, TickQueues
from sim.world import World
from systems.compose import ComposeSystem
from systems.decay import DecaySystem
from systems.events import EventSystem
from systems.idle import IdleSystem
from systems.order import PRIORITY
from systems.perception import PerceptionSystem
from systems.playback import PlaybackSystem
from systems.recorder import Recorder
from systems.stimulus import StimulusSystem
from systems.synthesis import SynthesisSystem

if TYPE_CHECKING:
    from sim.motion.build import Progress
    from sim.motion.graph import MotionGraphs
    from sim.motion.source import ClipSource, IdleSource

#: Frame rate clips are synthesised for (playback advances cursors at this rate).
CLIP_FPS = 30.0


def build_world(
    scene: Scene,
    *,
    seed: int | None = None,
    graphs: MotionGraphs | None = None,
    clips: ClipSource | None = None,
    idle: IdleSource | None = None,
    record: bool = False,
    record_stride: int = 1,
    progress: Progress | None = None,
) -> World:
    """A ``World`` running ``scene``.

    Parameters
    ----------
    scene : a loaded ``Scene``.
    seed : overrides ``scene.seed``; the world's one rng is drawn from it.
    graphs : ``MotionGraphs``; default: ``scene_graphs(scene)`` (built or cached),
        loaded only when ``clips`` or ``idle`` need them.
    clips : the clip source (default: a ``Synthesizer`` on ``graphs``).
    idle : the idle motion (default: ``IdleMotion`` on ``graphs``; unused when the
        scene turns idle off).
    record : keep poses and moods in ``world.tracks`` (every ``record_stride``-th tick).
    progress : told how a graph build on a cache miss goes (``sim.motion.build.Progress``).
    """
    # a build makes a few Python objects per character (components, entities, names):
    # with the cyclic collector on, its full passes over them made big builds
    # superlinear (100k characters: most of the build); nothing built here is a cycle
    # that needs collecting before the build ends
    enabled = gc.isenabled()
    gc.disable()
    try:
        return _build_world(scene, seed, graphs, clips, idle, record, record_stride, progress)
    finally:
        if enabled:
            gc.enable()


def _build_world(
    scene: Scene,
    seed: int | None,
    graphs: MotionGraphs | None,
    clips: ClipSource | None,
    idle: IdleSource | None,
    record: bool,
    record_stride: int,
    progress: Progress | None,
) -> World:
    seed = scene.seed if seed is None else int(seed)
    rng = np.random.default_rng(seed)
    need_idle = scene.idle.enabled and idle is None
    if graphs is None and (clips is None or need_idle):
        graphs = scene_graphs(scene, progress=progress)
    if graphs is not None:
        check_labels(scene, graphs)
    if clips is None:
        from sim.motion.synth import Synthesizer

        clips = Synthesizer(graphs, fps=CLIP_FPS)
    layout = layout_rows(scene, rng)
    tables = _tables(scene, layout, clips)
    actions = ActionTable([scene.mindmaps[m] for m in layout.mindmaps], tuple(scene.emotions))
    _configure_decay(scene, layout, tables.decay)
    if scene.idle.enabled:
        if idle is None:
            idle = IdleMotion(
                graphs, hop_interval_s=scene.idle.hop_interval, hold_s=scene.idle.hold, fps=CLIP_FPS
            )
        f = tables.face
        # start copies the anchors into its own (R, n) arrays
        tables.idle = idle.start({r: f.anchor[j] for j, r in enumerate(f.regions)}, rng)
    else:
        idle = None
    neutral = getattr(clips, "neutral", None)
    if neutral is not None and np.ptp(np.asarray(neutral)) > 1e-6:
        # identities and life, drawn after everything else the scene draws (a stand-in
        # source with a point-like neutral has no face to give an identity to)
        tables.appearance, tables.life = _faces(scene, layout, np.asarray(neutral), rng)
        if record:  # read from the first tick on: made now, not inside a system's step
            tables.appearance.make()
            _ = tables.life.height
    index = cKDTree(layout.position.astype(np.float64)) if layout.n else None
    clock, queues = Clock(1.0 / float(scene.tick_rate)), TickQueues()
    store = FrameStore(tables.face.pose.shape[1], tables.face.regions)
    components = _components(layout, tables)
    mindmaps = [scene.mindmaps[m] for m in layout.mindmaps]
    tracks = Tracks() if record else None
    systems = _systems(
        scene,
        layout,
        tables,
        index,
        clock,
        queues,
        rng,
        actions,
        store,
        clips,
        idle,
        components,
        tracks,
        max(1, int(record_stride)),
    )
    return World(
        scene=scene,
        seed=seed,
        rng=rng,
        layout=layout,
        tables=tables,
        index=index,
        clock=clock,
        queues=queues,
        actions=actions,
        store=store,
        clips=clips,
        components=components.entities,
        knowledge=components.knowledge,
        systems=systems,
        priority=PRIORITY,
        tracks=tracks,
        mindmaps=mindmaps,
        graphs=graphs,
        playing_poses=systems["playback"].poses,
    )


def _tables(scene: Scene, layout: Layout, clips: ClipSource) -> Tables:
    n, e = layout.n, len(scene.emotions)
    regions = tuple(clips.source_nodes())
    # the layout's columns become the tables' (the layout is not read after the build:
    # a copy would only double them)
    placement = PlacementTable(n)
    placement.position = _column(layout.position, placement.position)
    placement.radius = _column(layout.radius, placement.radius)
    placement.mindmap_id = _column(layout.mindmap_id, placement.mindmap_id)
    mood = MoodTable(n, e)
    mood.personality = _column(layout.personality, mood.personality)
    mood.mood = _column(layout.mood, mood.mood)
    mood.context = _column(layout.context, mood.context)
    decay = DecayPool(n, e, np.float32)
    decay.restart(np.any(mood.mood != mood.personality, axis=1), mood.mood)  # a start mood fades
    face = FaceTable(n, int(clips.n_landmarks), regions)
    for j, node in enumerate(clips.source_nodes().values()):
        face.anchor[j] = node
    return Tables(
        placement=placement,
        mood=mood,
        decay=decay,
        contagion=ContagionTable(n, scene.perception.refractory),
        face=face,
        requests=RequestTable(n),
    )


def _column(values: np.ndarray, like: np.ndarray) -> np.ndarray:
    """``values`` as the column ``like`` is (dtype, shape, C order): adopted, not copied."""
    out = np.ascontiguousarray(values, like.dtype)
    if out.shape != like.shape:
        raise ValueError(f"column of shape {like.shape} given {out.shape}")
    return out


def _faces(scene: Scene, layout: Layout, mean: np.ndarray, rng: np.random.Generator):
    """Each character's identity (``face:`` or drawn) and life (issue 11)."""
    specs = [c.face for c in scene.characters]  # the first rows are the named characters
    subjects = None
    if any(s is not None and s.subject is not None for s in specs):
        subjects = database_subjects(scene.database.spec, scene.database.seed)
    return build_face_table(
        layout.n,
        mean.astype(np.float32),
        specs,
        scene.life,
        tuple(scene.emotions),
        rng,
        subjects,
    )


def database_subjects(spec: str, seed: int) -> dict[str, np.ndarray]:
    """Subject id -> neutral face (68, 2): the first frame of its first sequence."""
    from sim.data.spec import load_db

    out: dict[str, np.ndarray] = {}
    for s in load_db(spec, seed=seed):
        if s.subject not in out and s.frames.shape[1] == 68:
            out[s.subject] = np.asarray(s.frames[0], np.float64)
    return out


def _configure_decay(scene: Scene, layout: Layout, decay: DecayPool) -> None:
    for mid, name in enumerate(layout.mindmaps):
        prm = scene.mindmaps[name].params
        decay.configure(
            layout.mindmap_id == mid,
            duration=prm.decay_duration,
            curve=prm.decay_curve,
            hint_interval=prm.hint_interval,
        )


@dataclass(slots=True)
class Characters:
    """The esper entities' components, and who each row is for the systems.

    Attributes
    ----------
    entities : per entity, its components: a named character's ``Character, Mood,
        Personality, Affection, Knowledge, FaceTrack`` (one row), a crowd's ``Crowd,
        Mood, Personality, Affection, FaceTrack`` (its rows).
    by_row : row -> its ``Character`` (a crowd member's made when asked for).
    affection : row -> its ``Affection`` (a crowd's members share their crowd's).
    knowledge : row -> its ``Knowledge`` (a crowd member's made when first used, then kept).
    """

    entities: list[tuple]
    by_row: Sequence[Character]
    affection: Sequence[Affection]
    knowledge: Sparse


def _components(layout: Layout, tables: Tables) -> Characters:
    """One entity per named character and per crowd; nothing per crowd member."""
    rows = layout.rows
    entities, named, affection = [], {}, []
    for b in rows.blocks:
        # affection is read as tuples in the scene's emotion order (eq. 2)
        aff = Affection({k: tuple(v.tolist()) for k, v in b.affection.items()})
        affection.append(aff)
        handles = (
            Mood(tables.mood, b.rows),
            Personality(tables.mood, b.rows),
            aff,
        )
        if b.crowd is None:
            c = named[b.start] = Character(b.name, b.mindmap, b.start, None)
            entities.append((c, *handles, Knowledge(), FaceTrack(tables.face, b.start)))
        else:
            crowd = Crowd(b.crowd, b.mindmap, slice(b.start, b.stop))
            entities.append((crowd, *handles, FaceTrack(tables.face, b.rows)))

    def character(row: int) -> Character:
        c = named.get(row)
        if c is None:
            b = rows.block_of(row)
            c = Character(b.name_of(row), b.mindmap, row, b.crowd)
        return c

    knowledge = Sparse(rows.n, lambda row: Knowledge())
    for ent in entities:  # a named character's component is its row's knowledge
        if isinstance(ent[0], Character):
            knowledge.made[ent[0].row] = ent[4]
    return Characters(entities, ByRow(rows.n, character), PerBlock(rows, affection), knowledge)


def _systems(
    scene,
    layout,
    tables,
    index,
    clock,
    queues,
    rng,
    actions,
    store,
    clips,
    idle,
    components,
    tracks,
    stride,
) -> dict:
    t = tables
    targets, sources = event_targets(scene, layout)
    chars, affs, knows = components.by_row, components.affection, components.knowledge
    mindmaps = [scene.mindmaps[m] for m in layout.mindmaps]
    rate = None if t.life is None or not scene.life.timing else t.life.rate
    # writes the poses the tick leaves unwritten (playing faces, idle writes)
    # face.pose rows get the neutral when first read or written (PlayingPoses.rest),
    # unless an idle motion that writes face.pose itself (a stand-in) runs
    neutral = np.asarray(clips.neutral, np.float32)
    deferred = idle is None or isinstance(idle, IdleMotion)
    if not deferred:
        t.face.pose[:] = neutral
    poses = PlayingPoses(
        t.face, store, rate, None if idle is None else (idle, t.idle), neutral if deferred else None
    )
    procs = {
        "events": EventSystem(scene.events, targets, sources, clock, queues),
        "perception": PerceptionSystem(
            t.placement, t.contagion, clock, queues, scene.perception, index
        ),
        "stimulus": StimulusSystem(
            t.placement,
            t.mood,
            t.contagion,
            t.face,
            clock,
            queues,
            rng,
            mindmaps,
            tuple(scene.emotions),
            chars,
            affs,
            knows,
            actions,
            t.appearance,
            scene.life.latency_per_metre,
        ),
        "decay": DecaySystem(t.placement, t.mood, t.decay, t.face, clock, queues, actions),
        "synthesis": SynthesisSystem(
            t.face,
            t.requests,
            store,
            clips,
            queues,
            rng,
            scene.face,
            t.appearance,
            t.life,
            poses,
        ),
        "playback": PlaybackSystem(
            t.face,
            store,
            queues,
            scene.face,
            CLIP_FPS,
            actions,
            idle is not None,
            rate,
            poses,
        ),
    }
    if t.appearance is not None:
        procs["compose"] = ComposeSystem(t.face, t.mood, t.appearance, t.life, clock, rng, actions)
    if idle is not None:
        procs["idle"] = IdleSystem(t.face, t.idle, idle, queues, rng)
    if tracks is not None:
        procs["recorder"] = Recorder(
            t.face, t.mood, clock, tracks, stride, t.appearance, t.life, poses
        )
    return procs


def event_targets(scene: Scene, layout: Layout) -> tuple[list[np.ndarray], list[int]]:
    """Per scene event: the rows it reaches (sorted int64) and its source row (or -1)."""
    xy = layout.position.astype(np.float64)
    who = layout.rows
    targets, sources = [], []
    for ev in scene.events:
        t = ev.target
        if t.everyone:
            rows = np.arange(layout.n)
        elif t.center is not None:
            d = xy - np.asarray(t.center)
            rows = np.nonzero(np.einsum("ij,ij->i", d, d) <= t.radius**2)[0]
        else:
            parts = [_named_rows(who, nm) for nm in t.names]
            rows = np.unique(np.concatenate(parts))
        targets.append(rows.astype(np.int64))
        sources.append(-1 if ev.source is None else who.row_of(ev.source))
    return targets, sources


def _named_rows(who, name: str) -> np.ndarray:
    """The row of the character ``name``, else the rows of the crowd ``name``."""
    try:
        return np.array([who.row_of(name)])
    except KeyError:
        return who.crowd_rows(name)


def scene_graphs(scene: Scene, *, progress: Progress | None = None) -> MotionGraphs:
    """The motion graphs of the scene's ``database:`` settings (built or cached)."""
    from sim.motion.cache import graphs_for

    db = scene.database
    return graphs_for(
        db.spec,
        compression=db.compression,
        sample_threshold=db.sample_threshold,
        merge_threshold=db.merge_threshold,
        seed=db.seed,
        progress=progress,
    )


def check_labels(scene: Scene, graphs: MotionGraphs) -> None:
    """Every expression a mind map asks for must have a peak in every region graph."""
    peaks = {region: g.peak_counts() for region, g in graphs.regions.items()}
    for mm_name, mm in scene.mindmaps.items():
        for action in mm.actions.values():
            for region, have in peaks.items():
                if action.label not in have:
                    raise SceneError(
                        f"mind map {mm_name!r}: action {action.name!r} needs expression "
                        f"{action.label!r}, which no peak of region {region!r} of database "
                        f"{scene.database.spec!r} carries",
                        scene.path,
                    )
