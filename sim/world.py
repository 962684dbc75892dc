"""The crowd's esper world, built from a ``Scene``; a fixed-step clock.

Each ``World`` is its own esper context (a unique name, switched to on every step
and deleted by ``close``), so several worlds (tests, a reloaded scene) never share
entities. Hot per-character state lives in ``self.pools`` (``sim.pools``); the
viewer reads ``positions``, ``poses`` and ``moods`` and never writes them.
"""

from __future__ import annotations

import itertools
import weakref
from collections.abc import Mapping
from typing import TYPE_CHECKING

import esper
import numpy as np
from scipy.spatial import cKDTree

from components import (
    Affection,
    Character,
    FaceTrack,
    Knowledge,
    Mood,
    Perception,
    Personality,
    Position,
)
from sim import layouts
from sim.errors import SceneError
from sim.face.table import FaceTable, build_face_table
from sim.pools import ActionTable, Clock, CrowdPools, FrameStore, Stimulus, TickQueues
from sim.recorder import Tracks
from sim.scene.schema import CrowdSpec, Scene
from systems.decay import DecaySystem
from systems.events import EventSystem
from systems.face import FaceSystem
from systems.idle import IdleLink, IdleSystem
from systems.order import PRIORITY
from systems.perception import PerceptionSystem
from systems.playback import PlaybackSystem
from systems.recorder import Recorder
from systems.stimulus import StimulusSystem, event_record
from systems.synthesis import SynthesisSystem

if TYPE_CHECKING:
    from sim.motion.graph import MotionGraphs

_ids = itertools.count(1)
CLIP_FPS = 30.0


class World:
    """A running scene.

    Parameters
    ----------
    scene : a loaded ``Scene``.
    seed : overrides ``scene.seed``; the one rng of the world is drawn from it.
    graphs : ``MotionGraphs``; default ``graphs_for`` the scene's database (cached).
    record : keep poses and moods in ``self.tracks`` (every ``record_stride``-th tick).
    synthesizer, idle_motion : stand-ins for tests (default: built from ``graphs``).
    """

    def __init__(
        self,
        scene: Scene,
        *,
        seed: int | None = None,
        graphs: MotionGraphs | None = None,
        record: bool = False,
        record_stride: int = 1,
        synthesizer=None,
        idle_motion=None,
    ) -> None:
        self.scene = scene
        self.seed = scene.seed if seed is None else int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.tick_rate = float(scene.tick_rate)
        self.dt = 1.0 / self.tick_rate
        self.emotions = tuple(scene.emotions)
        self.clock = Clock(self.dt)
        if graphs is None and synthesizer is None:
            graphs = scene_graphs(scene)
        self.graphs = graphs
        if synthesizer is None:
            from sim.motion.synth import Synthesizer

            synthesizer = Synthesizer(graphs, fps=CLIP_FPS)
        self.synth = synthesizer
        if graphs is not None:
            _check_labels(scene, graphs)
        self._build_rows()
        self._build_ecs(record, max(1, int(record_stride)), idle_motion)

    # -- contract: what viewers and commands read --------------------------------------
    @property
    def tick(self) -> int:
        return self.clock.tick

    @property
    def time(self) -> float:
        return self.clock.tick * self.dt

    @property
    def positions(self) -> np.ndarray:
        return self.pools.position

    @property
    def poses(self) -> np.ndarray:
        """Composed faces (N, L, 2): identity, expression, life and head motion."""
        return self.pools.pose if self.face is None else self.face.pose

    @property
    def moods(self) -> np.ndarray:
        return self.pools.mood

    @property
    def events(self) -> list[dict]:
        """Every stimulus received so far (the events.jsonl records), in order."""
        raw, done = self.queues.log, self._events
        done.extend(event_record(r, self.names, self.emotions) for r in raw[len(done) :])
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
        for row in self.rows_within(position, radius).tolist():
            self.queues.stimuli.append(Stimulus(row, name, -1, vec, origin=origin))

    def current_action(self, i: int) -> str | None:
        """The performing action character ``i`` shows now (None when idle)."""
        code = int(self.pools.action[i])
        return None if code < 0 else self.actions.names[code]

    @property
    def crowd_of(self) -> list[str]:
        """Each character's crowd name, "" for named characters."""
        return [c or "" for c in self._crowd_of]

    def row_of(self, name: str) -> int:
        return self._row_of[name]

    def crowd_rows(self, crowd: str) -> np.ndarray:
        """Rows (sorted, int64) of the members of the generated crowd ``crowd``."""
        return np.flatnonzero(self._crowd_names == crowd)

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
        return self.pools.nbytes() + (0 if self.face is None else self.face.nbytes())

    # -- building -------------------------------------------------------------------
    def _check_row(self, i: int, what: str) -> None:
        if not 0 <= int(i) < len(self.names):
            raise SceneError(f"{what}: no character {i} (the scene has {len(self.names)})")

    def _build_rows(self) -> None:
        sc, rng = self.scene, self.rng
        e = len(self.emotions)
        names, crowd_of, maps, pos, pers, mood, ctx_own, aff, radius = (
            [],
            [],
            [],
            [],
            [],
            [],
            [],
            [],
            [],
        )
        for c in sc.characters:
            names.append(c.name)
            crowd_of.append(None)
            maps.append(c.mindmap)
            pos.append(np.asarray(c.position, np.float32)[None])
            pers.append(c.personality[None])
            mood.append(c.mood[None])
            ctx_own.append(None if c.context is None else c.context[None])
            aff.append([c.affection])
            radius.append([c.perception_radius])
        for cr in sc.crowds:
            width = len(str(cr.count))
            names.extend(f"{cr.name}-{i + 1:0{max(width, 3)}d}" for i in range(cr.count))
            crowd_of.extend([cr.name] * cr.count)
            maps.extend([cr.mindmap] * cr.count)
            pos.append(_layout(cr, rng))
            p = rng.uniform(cr.personality_lo, cr.personality_hi, (cr.count, e)).astype(np.float32)
            pers.append(p)
            if cr.mood_lo is None:
                mood.append(p.copy())
            else:
                mood.append(rng.uniform(cr.mood_lo, cr.mood_hi, (cr.count, e)).astype(np.float32))
            ctx_own.append(None if cr.context is None else np.tile(cr.context, (cr.count, 1)))
            aff.append([cr.affection] * cr.count)
            radius.append([cr.perception_radius] * cr.count)
        n = len(names)
        self.names = names
        self._row_of = {nm: i for i, nm in enumerate(names)}
        self._crowd_of = crowd_of
        self._crowd_names = np.array([c or "" for c in crowd_of])
        self._affection = [a for chunk in aff for a in chunk]
        mm_names = list(sc.mindmaps)
        self.mindmap_list = [sc.mindmaps[m] for m in mm_names]
        regions = tuple(self.synth.source_nodes())
        n_landmarks = _n_landmarks(self.graphs, self.synth)
        p = self.pools = CrowdPools(n, e, n_landmarks, regions)
        p.position[:] = np.concatenate(pos) if pos else np.zeros((0, 2))
        # characters stand still: one spatial index for perception and world stimuli
        self.index = cKDTree(p.position.astype(np.float64)) if n else None
        p.personality[:] = np.concatenate(pers)
        p.mood[:] = np.concatenate(mood)
        p.decay.restart(np.any(p.mood != p.personality, axis=1), p.mood)  # a starting mood fades
        p.mindmap_id[:] = [mm_names.index(m) for m in maps]
        default_r = sc.perception.radius
        p.radius[:] = [default_r if r is None else r for chunk in radius for r in chunk]
        # background context: the last listed zone holding the character wins; own beats zones
        for zone in sc.contexts:
            p.context[zone.contains(p.position.astype(np.float64))] = zone.weights
        row = 0
        for chunk, size in zip(
            ctx_own, [1] * len(sc.characters) + [c.count for c in sc.crowds], strict=True
        ):
            if chunk is not None:
                p.context[row : row + size] = chunk
            row += size
        self.actions = ActionTable(self.mindmap_list, self.emotions)
        for mid, mm in enumerate(self.mindmap_list):
            prm = mm.params
            p.decay.configure(
                p.mindmap_id == mid,
                duration=prm.decay_duration,
                curve=prm.decay_curve,
                hint_interval=prm.hint_interval,
            )
        for r, node in self.synth.source_nodes().items():
            p.nodes[r][:] = node
        neutral = getattr(self.graphs, "neutral", None)
        self.face = None
        if neutral is not None:
            p.pose[:] = np.asarray(neutral, np.float32)
            self.face = self._build_faces(np.asarray(neutral, np.float32))

    def _build_faces(self, mean: np.ndarray) -> FaceTable:
        """Each character's identity and life (issue 11), drawn after everything else."""
        sc = self.scene
        specs = [c.face for c in sc.characters]
        subjects = None
        if any(s is not None and s.subject is not None for s in specs):
            subjects = database_subjects(sc.database.spec, sc.database.seed)
        return build_face_table(
            len(self.names), mean, specs, sc.life, self.emotions, self.rng, subjects
        )

    def _build_ecs(self, record: bool, stride: int, idle_motion) -> None:
        sc, p = self.scene, self.pools
        self._ctx = f"crowdface-world-{next(_ids)}"
        previous = esper.current_world
        esper.switch_world(self._ctx)
        self.queues = TickQueues()
        self._events: list[dict] = []
        mm_names = list(sc.mindmaps)
        for row, name in enumerate(self.names):
            c = Character(name, mm_names[p.mindmap_id[row]], row, self._crowd_of[row])
            a = Affection({k: tuple(v.tolist()) for k, v in self._affection[row].items()})
            esper.create_entity(
                c,
                Position(row),
                Perception(row),
                Mood(row),
                Personality(row),
                a,
                Knowledge(),
                FaceTrack(row),
            )
        # systems touch entities one by one only for events, through these row-ordered
        # views of the components (esper's own query order is set order: never used)
        rows = sorted(
            esper.get_components(Character, Affection, Knowledge, FaceTrack),
            key=lambda item: item[1][0].row,
        )
        chars, affs, knows, tracks = (list(col) for col in zip(*(c for _, c in rows), strict=True))
        self.entities = [e for e, _ in rows]
        self.tracks_by_row = tracks
        self.store = FrameStore(p.pose.shape[1], tuple(p.nodes))
        idle = None
        if sc.idle.enabled:
            if idle_motion is None:
                from sim.motion.idle import IdleMotion

                idle_motion = IdleMotion(
                    self.graphs,
                    hop_interval_s=sc.idle.hop_interval,
                    hold_s=sc.idle.hold,
                    fps=CLIP_FPS,
                )
            idle = IdleLink(idle_motion, p.nodes, self.rng)
        self.idle = idle
        targets, sources = self._event_targets()
        procs = {
            "events": EventSystem(sc.events, targets, sources, self.clock, self.queues),
            "perception": PerceptionSystem(p, self.clock, self.queues, sc.perception, self.index),
            "stimulus": StimulusSystem(
                p,
                self.clock,
                self.queues,
                self.rng,
                self.mindmap_list,
                self.emotions,
                chars,
                affs,
                knows,
                tracks,
                self.actions,
                None if self.face is None else self.face.delay,
                sc.life.latency_per_metre,
            ),
            "decay": DecaySystem(p, self.queues, self.actions),
            "synthesis": SynthesisSystem(
                p, self.store, self.synth, self.queues, self.rng, sc.face, idle, self.face
            ),
            "playback": PlaybackSystem(
                p,
                self.store,
                self.queues,
                sc.face,
                CLIP_FPS,
                self.actions,
                tracks,
                idle,
                None if self.face is None or not sc.life.timing else self.face.life.rate,
            ),
        }
        if self.face is not None:
            procs["face"] = FaceSystem(p, self.face, self.clock, self.rng, self.actions)

        if idle is not None:
            procs["idle"] = IdleSystem(p, idle, self.rng)
        self.tracks = None
        if record:
            self.tracks = Tracks()
            pose = None if self.face is None else self.face.pose
            head = None if self.face is None else self.face.life.head
            procs["recorder"] = Recorder(p, self.clock, self.tracks, stride, pose, head)
        for name, proc in procs.items():
            esper.add_processor(proc, priority=PRIORITY[name])
        self.systems = procs
        esper.switch_world(previous)
        self._finalizer = weakref.finalize(self, _drop_context, self._ctx)

    def _event_targets(self) -> tuple[list[np.ndarray], list[int]]:
        p = self.pools
        xy = p.position.astype(np.float64)
        targets, sources = [], []
        for ev in self.scene.events:
            t = ev.target
            if t.everyone:
                rows = np.arange(len(self.names))
            elif t.center is not None:
                d = xy - np.asarray(t.center)
                rows = np.nonzero(np.einsum("ij,ij->i", d, d) <= t.radius**2)[0]
            else:
                parts = []
                for nm in t.names:
                    if nm in self._row_of:
                        parts.append(np.array([self._row_of[nm]]))
                    else:
                        parts.append(self.crowd_rows(nm))
                rows = np.unique(np.concatenate(parts))
            targets.append(rows.astype(np.int64))
            sources.append(-1 if ev.source is None else self._row_of[ev.source])
        return targets, sources


def _drop_context(name: str) -> None:
    if name in esper.list_worlds():
        if esper.current_world == name:
            esper.switch_world("default")
        esper.delete_world(name)


def _layout(cr: CrowdSpec, rng: np.random.Generator) -> np.ndarray:
    """Positions (count, 2) of a crowd's members."""
    n, (cx, cy), (w, h) = cr.count, cr.center, cr.size
    if cr.layout == "scatter":
        return layouts.scatter(n, cr.center, cr.size, rng).astype(np.float32)
    if cr.layout == "clusters":
        return layouts.clusters(n, cr.center, cr.size, rng, cr.groups).astype(np.float32)
    if cr.layout == "rows":
        return layouts.rows(n, cr.center, cr.size, rng, cr.jitter).astype(np.float32)
    if cr.layout == "ring":
        a = 2 * np.pi * np.arange(n) / n
        xy = np.stack([cx + cr.radius * np.cos(a), cy + cr.radius * np.sin(a)], 1)
    elif cr.layout == "random":
        xy = np.stack(
            [rng.uniform(cx - w / 2, cx + w / 2, n), rng.uniform(cy - h / 2, cy + h / 2, n)], 1
        )
    else:
        cols = max(1, int(np.ceil(np.sqrt(n * (w / h if h > 0 else n)))))
        rows = int(np.ceil(n / cols))
        gx = np.linspace(cx - w / 2, cx + w / 2, cols) if cols > 1 else np.array([cx])
        gy = np.linspace(cy + h / 2, cy - h / 2, rows) if rows > 1 else np.array([cy])
        xx, yy = np.meshgrid(gx, gy)  # filled from the top row down, left to right
        xy = np.stack([xx.ravel(), yy.ravel()], 1)[:n]
    return xy.astype(np.float32)


def database_subjects(spec: str, seed: int) -> dict[str, np.ndarray]:
    """Subject id -> neutral face (68, 2): the first frame of its first sequence."""
    from sim.data.spec import load_db

    out: dict[str, np.ndarray] = {}
    for s in load_db(spec, seed=seed):
        if s.subject not in out and s.frames.shape[1] == 68:
            out[s.subject] = np.asarray(s.frames[0], np.float64)
    return out


def scene_graphs(scene: Scene) -> MotionGraphs:
    """The motion graphs of the scene's ``database:`` settings (built or cached)."""
    from sim.motion.cache import graphs_for

    db = scene.database
    return graphs_for(
        db.spec,
        compression=db.compression,
        sample_threshold=db.sample_threshold,
        merge_threshold=db.merge_threshold,
        seed=db.seed,
    )


def _n_landmarks(graphs, synth) -> int:
    if graphs is not None:
        return int(graphs.n_landmarks)
    return int(getattr(synth, "n_landmarks", 68))


def _check_labels(scene: Scene, graphs) -> None:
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
