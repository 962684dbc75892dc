"""StimulusSystem: the tick's stimuli -> moods (eq. 2-4, batched), decay, actions."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import esper
import numpy as np

from components import Affection, Character, Knowledge
from sim.actions import ActionTable
from sim.behaviour.choose import ActionChoice, choose_actions
from sim.behaviour.columns import put_rows
from sim.behaviour.knowledge import resolve_stimulus
from sim.behaviour.mindmap import MindMap
from sim.behaviour.mood import mood_after_stimuli
from sim.face.table import AppearanceTable
from sim.tables import ClipKind, ContagionTable, FaceTable, MoodTable, PlacementTable
from sim.tick import Clock, Requests, Stimulus, TickQueues
from sim.unique import distinct

_ACTION = ClipKind.ACTION  # (an enum's class attribute costs a lookup through its metaclass)


class StimulusSystem(esper.Processor):
    """Deliver every queued stimulus.

    Per stimulus (an event, so a Python loop): a world stimulus (an explosion) lands
    with the weights the scene gave it, whatever a receiver's mind map says about that
    name (it is one event, felt alike by everyone it reaches; ``how`` is ``world``).
    Any other stimulus is resolved in the receiver's mind map (known, learned, or
    copied from the source's). A stimulus without a source uses lambda = 0 in eq. 2:
    there is nobody to feel affection towards, so the action's emotion counts whole
    (scaling it by 1 - lambda would weaken every world event for no reason). Then, in
    one vectorised call per mind map, eq. 2-4 over the batch; the receivers' decay
    restarts from the new mood (``queues.restarted``, done by ``DecaySystem``). Last, for
    the batch at once (``choose_actions``), choose the performing actions, queue their
    clips and ``then:`` chains; and log the events. Several stimuli for one receiver in a tick
    apply in order (one round each).

    Parameters
    ----------
    characters, affection, knowledge : components by row.
    mindmaps : mind maps by ``placement.mindmap_id``.
    """

    READS = frozenset(
        {"placement.mindmap_id", "mood.mood", "mood.personality", "mood.context"}
        | {"placement.position"}
    )
    WRITES = frozenset(
        {"mood.mood", "contagion.hop", "contagion.last_perceived", "face.chain_next"}
        | {"appearance.delay"}
    )

    def __init__(
        self,
        placement: PlacementTable,
        mood: MoodTable,
        contagion: ContagionTable,
        face: FaceTable,
        clock: Clock,
        queues: TickQueues,
        rng: np.random.Generator,
        mindmaps: Sequence[MindMap],
        emotions: tuple[str, ...],
        characters: Sequence[Character],
        affection: Sequence[Affection],
        knowledge: Sequence[Knowledge],
        actions: ActionTable,
        appearance: AppearanceTable | None = None,
        delay_per_metre: float = 0.0,
    ) -> None:
        self.placement, self.mood, self.contagion, self.face = placement, mood, contagion, face
        # reactions start later the further the target stands from the stimulus' source
        self.appearance, self.delay_per_metre = appearance, delay_per_metre
        self.clock, self.queues, self.rng = clock, queues, rng
        self.actions = actions
        self.mindmaps, self.emotions = list(mindmaps), emotions
        self.characters, self.affection = characters, affection
        self.knowledge = knowledge
        self.zero = np.zeros(len(emotions), np.float32)
        self._known: dict[tuple[int, str], tuple[MindMap, np.ndarray]] = {}
        # stimulus names -> (the map, ``shared_answers``) in a world of one map
        self._memo: dict[tuple[str, ...], tuple] = {}
        self._owner: np.ndarray | None = None  # row -> index into ``_owners`` (lazy)
        self._owners: list[Affection] = []
        self._choices: list[ActionChoice] = []
        self._choices_for: tuple = ()  # the code table and maps they were built from
        self._names_for: list | None = None  # ``actions.names`` that ``_names`` was made of
        self._names = np.zeros(0, object)  # action names by code, then None (code -1)
        # read-only blocks sliced per tick: no origin (NaN) and no affection (0)
        self._no_origin = np.zeros((0, 2), np.float32)
        self._no_affect = np.zeros((0, len(emotions)), np.float32)

    def process(self, dt: float) -> None:
        queued, self.queues.stimuli = self.queues.stimuli, []
        if not queued:
            return
        b = self.columns(queued)
        w_row, how, weights, all_known = self.resolve_all(b)
        if not all_known:
            known = w_row >= 0
            unknown = (~known).nonzero()[0]  # nobody knows them: logged first
            self.log_rows(b.select(unknown), None, None, None, None, None)
            live = known.nonzero()[0]
            if not len(live):
                return
            b, w_row = b.select(live), w_row[live]
        # rounds: each round holds each receiver at most once, in queue order (the
        # k-th stimulus of a receiver this tick is in round k)
        t = b.target
        if len(t) <= 256 and len(set(t.tolist())) == len(t):  # a tick's few: all distinct
            self.apply(b, w_row, how, weights)
            return
        order = t.argsort(kind="stable")
        ts = t[order]
        pos = np.arange(len(ts))
        start = np.zeros(len(ts), np.int64)  # where each receiver's run starts, sorted
        np.multiply(pos[1:], ts[1:] != ts[:-1], out=start[1:])
        rank = np.empty(len(ts), np.int64)
        rank[order] = pos - np.maximum.accumulate(start)
        if not rank.any():
            self.apply(b, w_row, how, weights)
            return
        for r in range(int(rank.max()) + 1):
            now = rank == r
            self.apply(b.select(now), w_row[now], how, weights)

    def columns(self, queued: list) -> _Columns:
        """The queue (``Stimulus`` objects and ``StimulusBatch``es) as one set of columns."""
        keys: dict[tuple, int] = {}  # (name, id(weights) or None) -> key index
        info: list[tuple[str, np.ndarray | None]] = []

        def key(name: str, weights: np.ndarray | None) -> int:
            kk = (name, None if weights is None else id(weights))
            k = keys.get(kk)
            if k is None:
                k = keys[kk] = len(info)
                info.append((name, weights))
            return k

        blocks: list[np.ndarray] = []  # (4, k) int64 each: target, key, source, hop
        origins: list[np.ndarray | None] = []  # (k, 2) float32 each; None: no origins
        sizes: list[int] = []
        singles: list[Stimulus] = []

        def flush() -> None:
            if singles:
                rows = [(s.target, key(s.name, s.weights), s.source, s.hop) for s in singles]
                blocks.append(np.array(rows, np.int64).T)
                if all(s.origin is None for s in singles):
                    origins.append(None)
                else:
                    nan = (np.nan, np.nan)
                    got = [nan if s.origin is None else s.origin for s in singles]
                    origins.append(np.array(got, np.float32).reshape(len(singles), 2))
                sizes.append(len(singles))
                singles.clear()

        for item in queued:
            if isinstance(item, Stimulus):
                singles.append(item)
                continue
            flush()
            local = np.array([key(n, item.weights) for n in item.names], np.int64)
            name = local[np.asarray(item.name, np.int64)]
            blocks.append(np.array([item.target, name, item.source, item.hop], np.int64))
            k = len(name)
            if item.origin is None:
                origins.append(None)
            else:
                origins.append(np.broadcast_to(np.asarray(item.origin, np.float32), (k, 2)))
            sizes.append(k)
        flush()
        cols = np.concatenate(blocks, axis=1) if len(blocks) > 1 else blocks[0]
        if all(o is None for o in origins):
            k = cols.shape[1]
            if len(self._no_origin) < k:
                size = max(k, 2 * len(self._no_origin))
                self._no_origin = np.full((size, 2), np.nan, np.float32)
                self._no_origin.flags.writeable = False
            origin = self._no_origin[:k]
        else:
            none = np.float32(np.nan)
            pairs = zip(origins, sizes, strict=True)
            origin = np.concatenate([np.full((k, 2), none) if o is None else o for o, k in pairs])
        return _Columns(np.ascontiguousarray(cols), origin, info)

    def resolve_all(self, b: _Columns) -> tuple[np.ndarray, list, np.ndarray, bool]:
        """Per stimulus, the row of its weights in ``weights`` and the ``how`` of that
        row (-1: nobody knows it); and whether everybody knows theirs. A world stimulus
        and a stimulus the receiver's mind map knows resolve alike for every receiver of
        a mind map: answered once per (mind map, stimulus) (a blast reaches thousands);
        the rest (learned, copied, unknown) one by one in queue order, as copying
        changes what a receiver knows.
        """
        nk = len(b.keys)
        mids = None if len(self.mindmaps) == 1 else self.placement.mindmap_id.take(b.target)
        if mids is None:  # a world of one mind map
            pairs, inv = None, b.key
        elif len(mids) and not (mids != mids[0]).any():  # one mind map: per stimulus name
            pairs, inv = [(int(mids[0]), k) for k in range(nk)], b.key
        else:
            uniq, inv = np.unique(mids.astype(np.int64) * nk + b.key, return_inverse=True)
            pairs = [divmod(p, nk) for p in uniq.tolist()]
        memo = None
        if pairs is None and all(world is None for _, world in b.keys):
            # one map, no world weights: the shared answers follow from the names alone
            # (and the map, which ``World.update_mindmap`` swaps); a tick's names are
            # mostly the last tick's
            names = tuple(name for name, _ in b.keys)
            memo = self._memo.get(names)
            if memo is None or memo[0] is not self.mindmaps[0]:
                memo = self._memo[names] = (self.mindmaps[0], *self.shared_answers(b, None))
                if len(self._memo) > 256:  # names in new orders: keep the newest
                    self._memo = {names: memo}
            _, lut, weights, how, table, one_by_one = memo
        else:
            lut, weights, how, table, one_by_one = self.shared_answers(b, pairs)
        w_row = lut.take(inv.reshape(-1))
        all_known = not (lut == -1).any()
        if not one_by_one:
            return w_row, how, table, all_known
        weights, how = list(weights), list(how)
        for i in (w_row == -2).nonzero()[0].tolist():
            w, h = self.resolve_one(b, i)
            if w is None:
                w_row[i] = -1
                all_known = False
            else:
                w_row[i] = len(weights)
                weights.append(w)
                how.append(h)
        table = np.array(weights, np.float32).reshape(len(weights), len(self.emotions))
        return w_row, how, table, all_known

    def shared_answers(
        self, b: _Columns, pairs: list[tuple[int, int]] | None
    ) -> tuple[np.ndarray, list, list, np.ndarray, bool]:
        """``shared_answer`` for each (mind map, key) pair (None: map 0 and every key):
        per pair the row in ``weights`` (-1 nobody knows it, -2 one by one), the
        weights, their ``how``, the weights as a table, and whether any is -2."""
        weights: list[np.ndarray] = []
        how: list[str] = []
        lut = []
        for mid, k in [(0, k) for k in range(len(b.keys))] if pairs is None else pairs:
            name, world = b.keys[k]
            w, h = self.shared_answer(mid, name, world)
            if h is None:
                lut.append(-2)
            elif w is not None:
                lut.append(len(weights))
                weights.append(w)
                how.append(h)
            else:
                lut.append(-1)
        table = np.array(weights, np.float32).reshape(len(weights), len(self.emotions))
        return np.array(lut, np.int64), weights, how, table, -2 in lut

    def shared_answer(
        self, mid: int, name: str, world: np.ndarray | None
    ) -> tuple[np.ndarray | None, str | None]:
        """What stimulus ``name`` (``world`` weights or None) means to every receiver of
        mind map ``mid`` alike, or (None, None) when it depends on the receiver. A known
        name's answer is kept across ticks (for as long as the mind map is the same
        object: ``World.update_mindmap`` swaps it)."""
        receiver = self.mindmaps[mid]
        if world is None:
            hit = self._known.get((mid, name))
            if hit is not None and hit[0] is receiver:
                return hit[1], "known"
            if not receiver.knows(name):
                return None, None
        w, h = resolve_stimulus(name, receiver, {}, None, None, world)
        w32 = None if w is None else np.asarray(w, np.float32)
        if world is None and w32 is not None:
            self._known[(mid, name)] = (receiver, w32)
        return w32, h

    def resolve_one(self, b: _Columns, i: int) -> tuple[np.ndarray | None, str | None]:
        target, source = int(b.target[i]), int(b.source[i])
        name, world = b.keys[int(b.key[i])]
        mindmap_id = self.placement.mindmap_id
        receiver = self.mindmaps[int(mindmap_id[target])]
        learned = self.knowledge[target].learned
        src = source_learned = None
        if source >= 0:
            src = self.mindmaps[int(mindmap_id[source])]
            source_learned = self.knowledge[source].learned
        w, how = resolve_stimulus(name, receiver, learned, src, source_learned, world)
        if w is not None and how == "copied":
            learned[name] = np.asarray(w, np.float32).copy()  # the copy persists
        return (None if w is None else np.asarray(w, np.float32)), how

    def affects(self, rows: np.ndarray, sources: np.ndarray) -> np.ndarray:
        """Affection (k, E) float32 of each receiver towards its stimulus' source (eq.
        2), zero with no source or none felt; only rows whose ``Affection`` holds any
        are looked up one by one (read-only where nobody feels anything)."""
        if self._owner is None:  # which Affection object each row reads (shared by a crowd)
            objs = list(self.affection)
            ids = np.fromiter(map(id, objs), np.int64, len(objs))
            uniq, first, owner = np.unique(ids, return_index=True, return_inverse=True)
            self._owner = owner.reshape(-1).astype(np.int32)
            self._owners = [objs[k] for k in first.tolist()]
        few = len(self._owners) <= 64  # a crowd or a few named
        if few and not any(o.towards for o in self._owners):  # nobody feels anything
            k = len(rows)
            if len(self._no_affect) < k:
                e = len(self.emotions)
                self._no_affect = np.zeros((max(k, 2 * len(self._no_affect)), e), np.float32)
                self._no_affect.flags.writeable = False
            return self._no_affect[:k]
        out = np.zeros((len(rows), len(self.emotions)), np.float32)
        sourced = (sources >= 0).nonzero()[0]
        if not len(sourced):
            return out
        owner = self._owner.take(rows[sourced])
        if few:  # ask them all
            felt = np.array([bool(o.towards) for o in self._owners])[owner]
        else:
            ids, inv = np.unique(owner, return_inverse=True)
            felt = np.array([bool(self._owners[o].towards) for o in ids.tolist()])[inv]
        if not felt.any():
            return out
        has = felt
        for k in sourced[has].tolist():
            out[k] = self.affect(int(rows[k]), int(sources[k]))
        return out

    def affect(self, target: int, source: int) -> np.ndarray:
        towards = self.affection[target].towards
        if not towards:
            return self.zero
        src = self.characters[source]
        vec = towards.get(src.name)
        if vec is None and src.crowd is not None:
            vec = towards.get(src.crowd)
        return self.zero if vec is None else np.asarray(vec, np.float32)

    def apply(self, b: _Columns, wr: np.ndarray, how: list, weights: np.ndarray) -> None:
        """Eq. 2-4 for the stimuli ``b`` (one round), their weights' rows ``wr``."""
        m, mindmap_id = self.mood, self.placement.mindmap_id
        rows = b.target
        sources = b.source
        before = m.mood.take(rows, axis=0)
        emot = weights.take(wr, axis=0)
        affect = self.affects(rows, sources)
        if len(self.mindmaps) == 1:  # the whole batch at once
            after = self._moods_after(0, rows, before, emot, affect, sources)
            self.finish(b, rows, None, before, after, how, wr)
            return
        mids = mindmap_id.take(rows)
        after = np.empty_like(before)
        one = not (mids != mids[0]).any()
        for mid in [int(mids[0])] if one else distinct(mids).tolist():
            sel = slice(None) if one else (mids == mid).nonzero()[0]
            after[sel] = self._moods_after(
                mid, rows[sel], before[sel], emot[sel], affect[sel], sources[sel]
            )
        self.finish(b, rows, mids, before, after, how, wr)

    def _moods_after(
        self,
        mid: int,
        rows: np.ndarray,
        before: np.ndarray,
        emot: np.ndarray,
        affect: np.ndarray,
        sources: np.ndarray,
    ) -> np.ndarray:
        """Eq. 2-4 for ``rows`` of mind map ``mid``: their moods after, (k, E)."""
        prm, m = self.mindmaps[mid].params, self.mood
        # eq. 2 weighs the action against affection towards its source; a stimulus
        # with no source (a world event, a scripted one) has no second term.
        lam = np.where(sources >= 0, np.float32(prm.lam), np.float32(0.0))
        return mood_after_stimuli(
            before,
            emot,
            affect,
            lam,
            m.personality.take(rows, axis=0),
            m.context.take(rows, axis=0),
            alpha=prm.alpha,
            beta=prm.beta,
            form=prm.form,
        )

    def finish(
        self,
        b: _Columns,
        rows: np.ndarray,
        mids: np.ndarray | None,
        before: np.ndarray,
        after: np.ndarray,
        how: list,
        wr: np.ndarray,
    ) -> None:
        """The moods ``after`` (k, E) of ``rows`` (k,) land (``mids``: their mind maps,
        None in a world of one): decay restarts, actions are chosen and performed, the
        stimuli ``b`` are logged."""
        put_rows(self.mood.mood, rows, after)
        self.queues.restarted.append(rows)
        codes = choose_actions(self.choices(), mids, after, self.rng)
        acted = codes >= 0
        names = self.actions.names
        if self._names_for is not names:
            self._names, self._names_for = np.array([*names, None], object), names
        self.log_rows(b, how, wr, before, after, codes)
        every = acted.all()  # the usual: no selection
        if every or acted.any():
            hops, source, origin = b.hop, b.source, b.origin
            if not every:
                hops, source, origin = hops[acted], source[acted], origin[acted]
                rows, codes = rows[acted], codes[acted]
            hops = hops.astype(np.int16)
            if self.appearance is not None:  # reaction latency grows with the distance
                delay = self.delay_per_metre * self.distances(rows, source, origin)
                self.appearance.delay[rows] = delay
            # an object-array gather: one C loop, where a blast performs thousands
            self.perform(rows, codes, hops, self._names[codes].tolist())
            labels = self.actions.labels.take(codes)
            self.queues.requests.append(Requests(rows, _ACTION, labels, codes))

    def distances(self, target: np.ndarray, source: np.ndarray, origin: np.ndarray) -> np.ndarray:
        """Metres (k,) from each stimulus' source (its performer, or its ``origin`` (k,
        2) float32, NaN for none) to its target; 0 with neither (float32 differences)."""
        pos = self.placement.position
        sourced = (source >= 0)[:, None]
        # from the performer where there is one, else from the origin (NaN: none)
        at = np.where(sourced, pos.take(np.maximum(source, 0), axis=0), origin)
        d = pos.take(target, axis=0) - at
        far = np.hypot(d[:, 0], d[:, 1]).astype(np.float64)
        far[np.isnan(far)] = 0.0
        return far

    def choices(self) -> list[ActionChoice]:
        """Each mind map's actions as arrays, rebuilt when a map or the action codes
        change (``World.update_mindmap`` swaps both live)."""
        now = (self.actions.code, *self.mindmaps)
        if len(now) != len(self._choices_for) or any(
            a is not b for a, b in zip(now, self._choices_for, strict=True)
        ):
            codes = self.actions.code
            self._choices = [ActionChoice(mm, codes[mid]) for mid, mm in enumerate(self.mindmaps)]
            self._choices_for = now
        return self._choices

    def perform(
        self, rows: np.ndarray, codes: np.ndarray, hops: np.ndarray, names: list | None = None
    ) -> None:
        """Start the actions ``codes`` (k,) of ``rows`` (k,) (``names``: theirs, when
        known), with their ``then:`` chains; others perceive them next tick."""
        # MindMap checks every then: target and refuses cycles, so chains end
        self.face.chain_next[rows] = self.actions.then.take(codes)
        self.contagion.hop[rows] = hops
        self.contagion.last_perceived[rows] = self.clock.time  # a performer ignores its echo
        if names is None:
            names = np.array(self.actions.names, object)[codes].tolist()
        self.queues.performed.extend(zip(rows.tolist(), names, strict=True))

    def log_rows(
        self,
        b: _Columns,
        how: list | None,
        wr: np.ndarray | None,
        before: np.ndarray | None,
        after: np.ndarray | None,
        codes: np.ndarray | None,
    ) -> None:
        """Keep the raw records of stimuli ``b`` (``how[wr[i]]``, action code
        ``codes[i]``; None: unknown, no action) as one block; ``event_record`` formats
        them when someone reads them."""
        names = None if codes is None else self._names
        keys = [name for name, _ in b.keys]
        clock = self.clock
        self.queues.log.add(
            clock.tick, clock.time, b.block, keys, how, wr, before, after, names, codes
        )


@dataclass(slots=True)
class _Columns:
    """One tick's stimuli (or some of them) as columns (k,): ``block`` (4, k) int64
    holds ``target``, ``key`` (into ``keys``: (name, world weights or None)),
    ``source`` and ``hop``; ``origin`` (k, 2) float32, NaN where none."""

    block: np.ndarray
    origin: np.ndarray
    keys: list[tuple[str, np.ndarray | None]]

    @property
    def target(self) -> np.ndarray:
        return self.block[0]

    @property
    def key(self) -> np.ndarray:
        return self.block[1]

    @property
    def source(self) -> np.ndarray:
        return self.block[2]

    @property
    def hop(self) -> np.ndarray:
        return self.block[3]

    def select(self, which: np.ndarray) -> _Columns:
        """The stimuli ``which`` (indices or a mask), in order."""
        return _Columns(np.ascontiguousarray(self.block[:, which]), self.origin[which], self.keys)
