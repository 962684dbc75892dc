"""Who reads and writes which table column: the declarations' shared part and checks.

Every system declares, as class attributes next to its code, the columns it reads
(``READS``) and writes (``WRITES``) as ``"table.column"`` (table names as in
``sim.tables.Tables``). A column has one writer unless it is listed in ``SHARED``
with every system that writes it and why; ``tests/test_access.py`` runs a scene with
every table watched and fails on any access a system did not declare.
"""

from __future__ import annotations

from collections.abc import Mapping

#: column -> (systems that write it, why it cannot have one writer).
SHARED: dict[str, tuple[frozenset[str], str]] = {
    "mood.mood": (
        frozenset({"stimulus", "decay"}),
        "a stimulus moves the mood (eq. 4), decay brings it back to the personality",
    ),
    "contagion.last_perceived": (
        frozenset({"perception", "stimulus"}),
        "perceiving an action and performing one both start the refractory time",
    ),
    "face.state": (
        frozenset({"synthesis", "playback"}),
        "synthesis starts a clip, playback ends it",
    ),
    "face.cursor": (
        frozenset({"synthesis", "playback"}),
        "synthesis rewinds it when a clip starts, playback advances it",
    ),
    "face.action": (
        frozenset({"synthesis", "playback"}),
        "the action shown is set when its clip starts and cleared when the face is back",
    ),
    "face.chain_next": (
        frozenset({"stimulus", "playback"}),
        "a reaction starts a then: chain, playback plays its next action when a clip ends",
    ),
    "face.offset": (
        frozenset({"synthesis", "playback"}),
        "synthesis sets a clip's blend offset, playback drops it when the blend is over",
    ),
    "appearance.delay": (
        frozenset({"stimulus", "synthesis"}),
        "a reaction sets its distance latency, synthesis spends it when the clip starts",
    ),
    "face.pose": (
        frozenset({"playback", "synthesis", "recorder", "bake_keyframes"}),
        "the tick leaves poses unwritten (sim.face.play.PlayingPoses): playback writes "
        "faces whose clip ends inside its blend (the others' last frames wait, kept "
        "with their clip, and idle motion mostly rewrites them first), synthesis the "
        "idle faces a clip starts from, readers (the recorder, a bake's keyframes) the rest",
    ),
    "life.head": (
        frozenset({"recorder", "bake_keyframes"}),
        "the tick leaves the head unwritten (LifeTable.settle): its readers write it",
    ),
    "idle.stale": (
        frozenset({"idle", "synthesis", "recorder", "bake_keyframes"}),
        "idle marks the poses it leaves unwritten; whoever writes them clears the mark",
    ),
}


def sharing_errors(declared: Mapping[str, frozenset[str]]) -> list[str]:
    """Columns written by several systems but not declared shared (or declared wrongly).

    ``declared`` maps a system's name (as in ``systems.order.PRIORITY``) to its ``WRITES``.
    """
    writers: dict[str, set[str]] = {}
    for system, writes in declared.items():
        for col in writes:
            writers.setdefault(col, set()).add(system)
    errors = []
    for col, who in sorted(writers.items()):
        shared = SHARED.get(col)
        if len(who) > 1 and (shared is None or not who <= shared[0]):
            errors.append(f"{col} is written by {', '.join(sorted(who))} but not declared shared")
    return errors
