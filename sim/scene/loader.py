"""YAML scene -> ``Scene``: every key checked, every error at file:line:col.

The schema by example is in ``scenes/plaza.yaml`` and the README ("Scenes"). Mind maps
(inline or ``include:``) are parsed by ``sim.behaviour.mindmap_yaml.parse_mindmap``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sim.crowd_layouts import LAYOUTS
from sim.data.labels import EMOTIONS, LABELS
from sim.errors import DatabaseError, Location, SceneError
from sim.limits import (
    MAX_BURST_VARIANTS,
    MAX_CHARACTERS,
    MAX_EVENTS,
    MAX_LAG_PATTERNS,
    MAX_MINDMAPS,
    MAX_REGION_LAG,
    MAX_TICK_RATE,
    MAX_TICKS,
)
from sim.names import crowd_member_name, member_of, name_problem, quoted, shorten
from sim.scene.face_yaml import read_face, read_life
from sim.scene.schema import (
    RETURNS,
    CharacterSpec,
    CrowdSpec,
    DatabaseSettings,
    EventSpec,
    FaceSettings,
    IdleSettings,
    PerceptionSettings,
    Scene,
    Target,
    Zone,
)
from sim.yamlio import Fields, check_number, load_yaml, type_name


def load_scene(path: str | Path, *, allow_include_outside: bool = False) -> Scene:
    """Read and validate a scene file; raises ``SceneError`` naming file:line:col.

    Mind map includes stay inside the scene file's folder tree unless
    ``allow_include_outside``. Names that become file names follow ``sim.names``.
    """
    path = Path(path)
    root = load_yaml(path, SceneError)
    return _Reader(path, root, allow_include_outside).scene()


class _Reader:
    def __init__(self, path: Path, root: Any, allow_include_outside: bool = False) -> None:
        self.path = path
        self.allow_include_outside = allow_include_outside
        self.top = Fields(root, "scene", SceneError, Location(str(path), 1, 1))

    def safe_name(self, f: Fields, key: str, default: Any = ...) -> Any:
        """``f.str(key)`` that must be a safe file name (``sim.names``)."""
        value = f.str(key, default)
        problem = name_problem(value)
        if problem is not None:
            where = f.value_loc(key) if f.has(key) else f.loc
            if not f.has(key):
                problem += f" (the file name {quoted(value)}; set {key}: in the scene)"
            raise SceneError(f"{key}: {problem}", where)
        return value

    def bounded(self, f: Fields, key: str, limit: int, what: str) -> Any:
        items = f.list(key, [])
        if len(items) > limit:
            raise f.fail(key, f"{key}: more than {limit:,} {what} ({len(items):,})")
        return items

    # -- small typed helpers -------------------------------------------------------
    def vector(self, f: Fields, key: str, *, default: Any = ..., ranges: bool = False) -> Any:
        """Emotion weights ``{emotion: w}`` (missing = 0) -> (E,), or (lo, hi) if ranges."""
        node = f.map(key, default)
        if key not in f.node:
            return node
        lo = np.zeros(len(self.emotions), dtype=np.float32)
        hi = np.zeros(len(self.emotions), dtype=np.float32)
        for name, value in node.items():
            where = node.value_loc.get(name, node.loc)
            if name not in self.emotions:
                raise SceneError(
                    f"{key}: unknown emotion {quoted(name)} "
                    f"(known: {shorten(', '.join(self.emotions), 200)})",
                    node.key_loc.get(name, node.loc),
                )
            if ranges and isinstance(value, list):
                if len(value) != 2:
                    raise SceneError(
                        f"{key}.{name}: expected a number or a range [lo, hi], "
                        f"got a list of {len(value)}",
                        where,
                    )
                a, b = (
                    self.weight(v, f"{key}.{name}", value.item_loc[i]) for i, v in enumerate(value)
                )
                if a > b:
                    raise SceneError(f"{key}.{name}: range [{a:g}, {b:g}] has lo > hi", where)
            else:
                a = b = self.weight(value, f"{key}.{name}", where)
            idx = self.emotions.index(name)
            lo[idx], hi[idx] = a, b
        return (lo, hi) if ranges else lo

    @staticmethod
    def weight(value: Any, what: str, where: Location) -> float:
        def fail(m: str) -> SceneError:
            return SceneError(f"{what}: {m}", where)

        return check_number(value, fail, 0.0, 1.0)

    def point(self, f: Fields, key: str, default: Any = ...) -> Any:
        value = f.raw(key, default)
        if key not in f.node:
            return value
        where = f.value_loc(key)
        if not isinstance(value, list) or len(value) != 2:
            raise SceneError(f"{key}: expected a point [x, y], got {type_name(value)}", where)
        xy = []
        for i, v in enumerate(value):
            xy.append(check_number(v, lambda m, i=i: SceneError(f"{key}[{i}]: {m}", where)))
        return (xy[0], xy[1])

    @staticmethod
    def section(top: Fields, key: str) -> Fields | None:
        """The optional section ``key``, or None when the scene leaves it out."""
        if not top.has(key):
            top.raw(key, None)  # still listed among the known keys of a typo's error
            return None
        return top.sub(key)

    # -- sections ----------------------------------------------------------------
    def scene(self) -> Scene:
        top = self.top
        name = self.safe_name(top, "name", self.path.stem)
        seed = top.int("seed", 0, min=0)
        self.tick_rate = top.float(
            "tick_rate", 30.0, min=0.0, max=MAX_TICK_RATE, min_exclusive=True
        )
        duration = top.time("duration", 10.0, tick_rate=self.tick_rate, positive=True)
        if duration * self.tick_rate > MAX_TICKS:
            raise top.fail(
                "duration",
                f"duration: {duration:g} s at {self.tick_rate:g} ticks/s is more than "
                f"{MAX_TICKS:,} ticks",
            )
        self.duration = duration
        database = self.database(top)
        self.emotions = self.emotion_list(top)
        self.mindmaps = self.mindmap_section(top)
        perception = self.perception(top)
        idle = self.idle(top)
        face = self.face(top)
        life = read_life(top, self.tick_rate)
        view = self.section(top, "view")
        depth = 0.0
        if view is not None:
            depth = view.float("depth", 0.0, min=0.0, max=0.8)
            view.done()
        contexts = self.contexts(top)
        world_stimuli = self.world_stimuli(top)
        characters = self.characters(top)
        crowds = self.crowds(top)
        self.names = self.check_names(characters, crowds)
        self.crowd_names = {c.name for c in crowds}
        for spec in [*characters, *crowds]:
            for other, _ in spec.affection.items():
                if other not in self.names and other not in self.crowd_names:
                    raise SceneError(
                        f"affection towards {quoted(other)}: no character or crowd of that name",
                        spec.loc,
                    )
        self.world_stimuli_map = world_stimuli
        self.members = {c.name: c for c in characters}
        self.crowd_map = {c.name: c for c in crowds}
        events = self.events(top)
        top.done()
        return Scene(
            path=self.path,
            name=name,
            seed=seed,
            tick_rate=self.tick_rate,
            duration=duration,
            database=database,
            emotions=self.emotions,
            mindmaps=self.mindmaps,
            characters=characters,
            crowds=crowds,
            contexts=contexts,
            perception=perception,
            idle=idle,
            face=face,
            world_stimuli=world_stimuli,
            events=events,
            life=life,
            depth=depth,
        )

    def database(self, top: Fields) -> DatabaseSettings:
        f = self.section(top, "database")
        if f is None:
            return DatabaseSettings()
        out = DatabaseSettings(
            spec=f.str("spec", "builtin"),
            sample_threshold=f.float("sample_threshold", None, min=0.0, min_exclusive=True),
            merge_threshold=f.float("merge_threshold", None, min=0.0, min_exclusive=True),
            seed=f.int("seed", 0, min=0),
        )
        thresholds = out.sample_threshold is not None or out.merge_threshold is not None
        default = None if thresholds else 0.9
        out.compression = f.float("compression", default, min=0.0, max=1.0)
        if thresholds and f.has("compression"):
            raise f.fail("compression", "give either compression or thresholds, not both")
        f.done()
        from sim.data.spec import split_spec  # lazy: it imports every loader

        try:
            split_spec(out.spec)  # a bad SPEC is named here, not when the world loads it
        except DatabaseError as exc:
            raise f.fail("spec", f"database.spec: {exc.message}") from None
        return out

    def emotion_list(self, top: Fields) -> tuple[str, ...]:
        value = top.list("emotions", None)
        if value is None:
            return EMOTIONS
        where = top.value_loc("emotions")
        if not value:
            raise SceneError("emotions: expected at least one emotion", where)
        seen: list[str] = []
        for i, item in enumerate(value):
            if not isinstance(item, str) or not item:
                raise SceneError(
                    f"emotions[{i}]: expected a name, got {type_name(item)}", value.item_loc[i]
                )
            if item in seen:
                raise SceneError(f"emotions: {quoted(item)} is listed twice", value.item_loc[i])
            seen.append(item)
        return tuple(seen)

    def mindmap_section(self, top: Fields) -> dict[str, Any]:
        from sim.behaviour.mindmap_yaml import IncludePolicy, parse_mindmap

        node = top.map("mindmaps", None)
        if not node:
            raise SceneError(
                "scene: expected a 'mindmaps:' section with at least one mind map", top.loc
            )
        if len(node) > MAX_MINDMAPS:
            raise top.fail("mindmaps", f"mindmaps: more than {MAX_MINDMAPS:,} mind maps")
        policy = IncludePolicy(self.path.parent, self.allow_include_outside)
        out = {}
        for name, body in node.items():
            where = node.value_loc.get(name, node.loc)
            if (problem := name_problem(name)) is not None:
                raise SceneError(f"mindmaps: {problem}", node.key_loc.get(name, node.loc))
            if not isinstance(body, dict):
                raise SceneError(
                    f"mindmaps.{name}: expected a mapping, got {type_name(body)}", where
                )
            out[str(name)] = parse_mindmap(
                body,
                str(name),
                emotions=self.emotions,
                labels=LABELS,
                base_dir=self.path.parent,
                tick_rate=self.tick_rate,
                includes=policy,
            )
        return out

    def perception(self, top: Fields) -> PerceptionSettings:
        f, d = self.section(top, "perception"), PerceptionSettings()
        if f is None:
            return d
        out = PerceptionSettings(
            enabled=f.bool("enabled", d.enabled),
            radius=f.float("radius", d.radius, min=0.0),
            refractory=f.time("refractory", d.refractory, tick_rate=self.tick_rate),
            max_hops=f.int("max_hops", d.max_hops, min=0),
        )
        f.done()
        return out

    def idle(self, top: Fields) -> IdleSettings:
        f, d = self.section(top, "idle"), IdleSettings()
        if f is None:
            return d
        out = IdleSettings(
            enabled=f.bool("enabled", d.enabled),
            hop_interval=f.time(
                "hop_interval", d.hop_interval, tick_rate=self.tick_rate, positive=True
            ),
            hold=f.time("hold", d.hold, tick_rate=self.tick_rate),
        )
        f.done()
        return out

    def face(self, top: Fields) -> FaceSettings:
        f, d = self.section(top, "face"), FaceSettings()
        if f is None:
            return d
        out = FaceSettings(
            hold=f.time("hold", d.hold, tick_rate=self.tick_rate),
            variation=f.bool("variation", d.variation),
            max_clips_per_tick=f.int("max_clips_per_tick", d.max_clips_per_tick, min=1),
            variants=f.int("variants", d.variants, min=1),
            burst_variants=f.int("burst_variants", d.burst_variants, min=1),
            region_lag=f.time("region_lag", d.region_lag, tick_rate=self.tick_rate),
            lag_patterns=f.int("lag_patterns", d.lag_patterns, min=1),
            returns=f.str("returns", d.returns, choices=RETURNS),
            max_versions_per_tick=f.int("max_versions_per_tick", d.max_versions_per_tick, min=1),
        )
        if out.burst_variants > MAX_BURST_VARIANTS:
            raise f.fail(
                "burst_variants",
                f"burst_variants: expected an integer <= {MAX_BURST_VARIANTS}, "
                f"got {out.burst_variants}",
            )
        if not 0.0 <= out.region_lag <= MAX_REGION_LAG:
            raise f.fail(
                "region_lag",
                f"region_lag: expected a time from 0 to {MAX_REGION_LAG:g}s, "
                f"got {out.region_lag:g}s",
            )
        if out.lag_patterns > MAX_LAG_PATTERNS:
            raise f.fail(
                "lag_patterns",
                f"lag_patterns: expected an integer <= {MAX_LAG_PATTERNS}, got {out.lag_patterns}",
            )
        f.done()
        return out

    def contexts(self, top: Fields) -> list[Zone]:
        items = top.list("contexts", [])
        out = []
        for i, item in enumerate(items):
            f = Fields(item, f"contexts[{i}]", SceneError, items.item_loc[i])
            zone = Zone(weights=self.vector(f, "weights"), name=f.str("name", f"context {i}"))
            shapes = [k for k in ("circle", "rect") if f.has(k)]
            if len(shapes) > 1:
                raise f.fail("rect", f"contexts[{i}]: give one of circle or rect, not both")
            if f.has("circle"):
                c = f.sub("circle")
                zone.shape, zone.center = "circle", self.point(c, "center")
                zone.radius = c.float("radius", min=0.0)
                c.done()
            elif f.has("rect"):
                r = f.sub("rect")
                zone.shape, zone.min, zone.max = "rect", self.point(r, "min"), self.point(r, "max")
                if zone.min[0] > zone.max[0] or zone.min[1] > zone.max[1]:
                    raise r.fail("max", f"rect: max {list(zone.max)} is below min {list(zone.min)}")
                r.done()
            f.done()
            out.append(zone)
        return out

    def world_stimuli(self, top: Fields) -> dict[str, np.ndarray]:
        node = top.map("world_stimuli", {})
        holder = Fields(node, "world_stimuli", SceneError, top.value_loc("world_stimuli"))
        out = {str(name): self.vector(holder, name) for name in list(node)}
        holder.done()
        return out

    def mindmap_ref(self, f: Fields) -> str:
        name = f.str("mindmap")
        if name not in self.mindmaps:
            raise f.fail(
                "mindmap",
                f"mindmap: unknown mind map {quoted(name)} "
                f"(known: {shorten(', '.join(sorted(self.mindmaps)), 200)})",
            )
        return name

    def affection(self, f: Fields) -> dict[str, np.ndarray]:
        node = f.map("affection", {})
        holder = Fields(node, "affection", SceneError, f.value_loc("affection"))
        out = {str(other): self.vector(holder, other) for other in list(node)}
        holder.done()
        return out

    def characters(self, top: Fields) -> list[CharacterSpec]:
        items = self.bounded(top, "characters", MAX_CHARACTERS, "characters")
        out = []
        for i, item in enumerate(items):
            f = Fields(item, f"characters[{i}]", SceneError, items.item_loc[i])
            name = self.safe_name(f, "name")
            personality = self.vector(f, "personality")
            spec = CharacterSpec(
                name=name,
                position=self.point(f, "position", (0.0, 0.0)),
                mindmap=self.mindmap_ref(f),
                personality=personality,
                mood=self.vector(f, "mood", default=None),
                context=self.vector(f, "context", default=None),
                affection=self.affection(f),
                perception_radius=f.float("perception_radius", None, min=0.0),
                loc=f.loc,
                face=read_face(f, self.path.parent),
            )
            if spec.mood is None:
                spec.mood = personality.copy()
            f.done()
            out.append(spec)
        return out

    def crowds(self, top: Fields) -> list[CrowdSpec]:
        items = self.bounded(top, "crowds", MAX_CHARACTERS, "crowds")
        out = []
        total = 0
        for i, item in enumerate(items):
            f = Fields(item, f"crowds[{i}]", SceneError, items.item_loc[i])
            name = self.safe_name(f, "name")
            count = f.int("count", min=1)
            total += count
            if total > MAX_CHARACTERS:
                raise f.fail("count", f"count: the crowds total more than {MAX_CHARACTERS:,}")
            layout = f.str("layout", "grid", choices=LAYOUTS)
            lo, hi = self.vector(f, "personality", ranges=True)
            mood = self.vector(f, "mood", default=None, ranges=True)
            size = self.point(f, "size", (10.0, 10.0))
            if size[0] < 0 or size[1] < 0:
                raise f.fail("size", f"size: expected non-negative extents, got {list(size)}")
            spec = CrowdSpec(
                name=name,
                count=count,
                mindmap=self.mindmap_ref(f),
                layout=layout,
                center=self.point(f, "center", (0.0, 0.0)),
                size=size,
                radius=f.float("radius", 5.0, min=0.0),
                personality_lo=lo,
                personality_hi=hi,
                mood_lo=None if mood is None else mood[0],
                mood_hi=None if mood is None else mood[1],
                context=self.vector(f, "context", default=None),
                affection=self.affection(f),
                perception_radius=f.float("perception_radius", None, min=0.0),
                loc=f.loc,
                groups=f.int("groups", 6, min=1),
                jitter=f.float("jitter", 0.15, min=0.0, max=0.5),
            )
            f.done()
            out.append(spec)
        return out

    def check_names(self, characters: list[CharacterSpec], crowds: list[CrowdSpec]) -> set[str]:
        """Names are unique, also as file names: case-insensitively (macOS, Windows) and
        against crowd members' generated names (a character ``mob-001`` beside a crowd
        ``mob`` would share ``csv/mob-001.csv`` and ``to: mob-001``)."""
        seen: dict[str, CharacterSpec | CrowdSpec] = {}
        for spec in [*characters, *crowds]:
            first = seen.get(spec.name.casefold())
            if first is not None:
                line = first.loc.line if first.loc else "?"
                same = (
                    "is used twice"
                    if first.name == spec.name
                    else (f"differs from {quoted(first.name)} only by case")
                )
                raise SceneError(
                    f"name {quoted(spec.name)} {same} (first at line {line})", spec.loc
                )
            seen[spec.name.casefold()] = spec
        if len(characters) + sum(c.count for c in crowds) > MAX_CHARACTERS:
            raise SceneError(f"scene: more than {MAX_CHARACTERS:,} characters", self.top.loc)
        counts = {c.name.casefold(): c.count for c in crowds}
        by_key = {c.name.casefold(): c for c in crowds}
        for spec in [*characters, *crowds]:
            crowd = member_of(spec.name.casefold(), counts)
            if crowd is not None:
                other = by_key[crowd]
                member = crowd_member_name(other.name, 0, other.count)
                raise SceneError(
                    f"name {quoted(spec.name)} is also the name of a member of crowd "
                    f"{quoted(other.name)} (line {other.loc.line if other.loc else '?'}; "
                    f"members are named {member}, ...); rename one of them",
                    spec.loc,
                )
        if not characters and not crowds:
            raise SceneError("scene: expected at least one character or crowd", self.top.loc)
        return {c.name for c in characters}

    def target(self, f: Fields, key: str) -> Target:
        value = f.raw(key)
        where = f.value_loc(key)
        if value == "everyone":
            return Target(everyone=True)
        if isinstance(value, str):
            value_list, locs = [value], [where]
        elif isinstance(value, list):
            value_list, locs = value, value.item_loc
        elif isinstance(value, dict):
            g = Fields(value, key, SceneError, where)
            t = Target(center=self.point(g, "center"), radius=g.float("radius", min=0.0))
            g.done()
            return t
        else:
            raise SceneError(
                f"{key}: expected a name, a list of names, 'everyone' or "
                f"{{center: [x, y], radius: r}}, got {type_name(value)}",
                where,
            )
        for item, loc in zip(value_list, locs, strict=True):
            if not isinstance(item, str):
                raise SceneError(f"{key}: expected a name, got {type_name(item)}", loc)
            if item not in self.names and item not in self.crowd_names:
                raise SceneError(f"{key}: no character or crowd named {quoted(item)}", loc)
        return Target(names=tuple(value_list))

    def target_maps(self, target: Target) -> set[str]:
        """Mind map names of everyone a name-list target reaches (circles: all maps)."""
        if not target.names:
            return set(self.mindmaps)
        out = set()
        for n in target.names:
            spec = self.members.get(n) or self.crowd_map[n]
            out.add(spec.mindmap)
        return out

    def events(self, top: Fields) -> list[EventSpec]:
        items = self.bounded(top, "events", MAX_EVENTS, "events")
        out = []
        for i, item in enumerate(items):
            f = Fields(item, f"events[{i}]", SceneError, items.item_loc[i])
            at = self.event_time(f)
            if f.has("world"):
                out.append(self.world_event(f, at))
            else:
                out.append(self.stimulus_event(f, at))
            f.done()
        out.sort(key=lambda e: e.at)  # stable: same-time events keep file order
        return out

    def event_time(self, f: Fields) -> float:
        value = f.raw("at")
        where = f.value_loc("at")
        negative = (
            isinstance(value, int | float) and not isinstance(value, bool) and value < 0
        ) or (isinstance(value, str) and value.strip().startswith("-"))
        if negative:
            raise SceneError(
                f"at: event time {quoted(value)} is in the past (the scene starts at 0s)", where
            )
        at = f.time("at", tick_rate=self.tick_rate)
        if at > self.duration + 1e-9:
            raise SceneError(
                f"at: event at {at:g}s is after the scene ends (duration {self.duration:g}s)", where
            )
        return at

    def stimulus_event(self, f: Fields, at: float) -> EventSpec:
        name = f.str("stimulus")
        source = f.str("from", None)
        if source is not None and source not in self.names:
            raise f.fail("from", f"from: no character named {quoted(source)}")
        target = self.target(f, "to")
        if source is not None:
            mm = self.mindmaps[self.members[source].mindmap]
            if mm.as_stimulus(name) is None:
                raise f.fail("stimulus", _unknown(name, mm, f"{source}'s mind map"))
        else:
            for mm_name in sorted(self.target_maps(target)):
                mm = self.mindmaps[mm_name]
                if mm.as_stimulus(name) is None:
                    raise f.fail("stimulus", _unknown(name, mm, f"mind map {quoted(mm_name)}"))
        return EventSpec(at=at, stimulus=name, target=target, source=source, loc=f.loc)

    def world_event(self, f: Fields, at: float) -> EventSpec:
        name = f.str("world")
        weights = self.vector(f, "weights", default=None)
        if weights is None:
            if name not in self.world_stimuli_map:
                known = ", ".join(sorted(self.world_stimuli_map)) or "none"
                raise f.fail(
                    "world",
                    f"world: unknown world stimulus {quoted(name)} (known: {known}); "
                    "declare it under world_stimuli or give weights",
                )
            weights = self.world_stimuli_map[name]
        if f.has("to"):
            target = self.target(f, "to")
        else:
            target = Target(center=self.point(f, "center"), radius=f.float("radius", min=0.0))
        return EventSpec(
            at=at, stimulus=name, target=target, world=True, weights=weights, loc=f.loc
        )


def _unknown(name: str, mm: Any, whose: str) -> str:
    known = sorted(set(mm.stimuli) | set(mm.actions))
    shown = shorten(", ".join(known), 200) or "none"
    return f"stimulus {quoted(name)} is not in {whose} (known: {shown})"
