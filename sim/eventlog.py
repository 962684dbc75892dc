"""events.jsonl records from the raw stimulus log that ``StimulusSystem`` keeps."""

from __future__ import annotations

import numpy as np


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
