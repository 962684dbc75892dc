"""events.jsonl records from the raw stimulus log that ``StimulusSystem`` keeps."""

from __future__ import annotations

import bisect
from collections.abc import Iterator

import numpy as np


class EventLog:
    """The raw stimulus records, one block per logged batch (``StimulusSystem.log_rows``).

    A blast logs thousands of stimuli in a tick: a block keeps their columns as the
    stimulus system had them (no tuple per record on the hot path); ``records``
    makes the per-record tuples that ``event_record`` reads, when someone reads them.
    ``len`` is the number of records.
    """

    def __init__(self) -> None:
        self._blocks: list[tuple] = []
        self._ends: list[int] = []  # records up to and including each block
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def add(
        self,
        tick: int,
        time: float,
        cols: np.ndarray,
        keys: list[str],
        how: list[str] | None,
        how_row: np.ndarray | None,
        before: np.ndarray | None,
        after: np.ndarray | None,
        action_names: np.ndarray | None,
        codes: np.ndarray | None,
    ) -> None:
        """One batch of k records.

        Parameters
        ----------
        cols : ndarray, shape (4, k), int64
            Target, index into ``keys`` (the stimulus name), source and hop per record
            (kept: the caller hands over an array nobody writes).
        how, how_row : the ``how`` of each record is ``how[how_row[i]]`` (None: unknown).
        before, after : ndarray, shape (k, E), or None
            Moods before and after, row i for record i.
        action_names, codes : ``action_names[codes[i]]`` is record i's action (code -1:
            the last entry, None); None: no action for any.
        """
        k = cols.shape[1]
        if not k:
            return
        self._blocks.append(
            (tick, time, cols, keys, how, how_row, before, after, action_names, codes)
        )
        self._n += k
        self._ends.append(self._n)

    def records(self, start: int = 0) -> Iterator[tuple]:
        """The raw records from record ``start`` on, in order: (tick, time, target row,
        source row or -1, stimulus, how or None, hop, moods before and after as (k, E)
        blocks or None, this record's row in them, action or None)."""
        b = bisect.bisect_right(self._ends, start)
        for j in range(b, len(self._blocks)):
            tick, time, cols, keys, how, how_row, before, after, names, codes = self._blocks[j]
            target, key, source, hop = cols.tolist()
            k = len(target)
            first = self._ends[j] - k
            hows = [None] * k if how is None else [how[w] for w in how_row.tolist()]
            acts = [None] * k if names is None else names[codes].tolist()
            for i in range(max(0, start - first), k):
                yield (
                    tick,
                    time,
                    target[i],
                    source[i],
                    keys[key[i]],
                    hows[i],
                    hop[i],
                    before,
                    after,
                    i,
                    acts[i],
                )

    def __iter__(self) -> Iterator[tuple]:
        return self.records(0)


def event_record(raw: tuple, names: list[str], emotions: tuple[str, ...]) -> dict:
    """One events.jsonl record from a raw log entry of ``StimulusSystem``.

    ``raw``: (tick, time, target row, source row or -1, stimulus, how or None, hop,
    moods before and after as (k, E) blocks shared by a batch's records or None, this
    record's row in them, action or None).
    """
    tick, time, target, source, name, how, hop, before, after, row, action = raw
    rec = {
        "tick": tick,
        "time": round(time, 6),
        "target": names[target],
        "source": names[source] if source >= 0 else None,
        "stimulus": name,
        "how": how if how is not None else "unknown",
    }
    if how == "copied":
        rec["copied_from"] = names[source]
    if hop:
        rec["hop"] = hop
    if before is not None:
        rec["mood_before"] = _mood(emotions, before[row])
        rec["mood_after"] = _mood(emotions, after[row])
    rec["action"] = action
    return rec


def _mood(emotions: tuple[str, ...], v: np.ndarray) -> dict[str, float]:
    return {e: round(float(x), 6) for e, x in zip(emotions, v.tolist(), strict=True)}
