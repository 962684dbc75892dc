"""The crowd's hot per-character state: a few columnar tables, grouped by concern.

Every column is a numpy array indexed by the character's row (N characters, E
emotions, L landmarks, R regions). Which system reads and writes which column is
declared next to each system (``READS``/``WRITES``) and checked by
``tests/test_access.py``; columns with more than one writer are listed, with the
reason, in ``systems.access.SHARED``. The decay columns are ``sim.behaviour.decay
.DecayPool`` and the idle-motion columns ``sim.motion.idle.IdleState``.

Codes stored in the columns are the ``IntEnum``s below; no column uses ``inf`` or
other out-of-band values as markers.
"""

from __future__ import annotations

import dataclasses
from enum import IntEnum
from typing import Any

import numpy as np

from sim.behaviour.columns import put_rows
from sim.behaviour.decay import DecayPool
from sim.face.blend import BlendOffsets
from sim.face.life import LifeTable
from sim.face.table import AppearanceTable
from sim.motion.idle import IdleState
from sim.motion.playback import BLEND_FRAMES as BLEND_FRAMES  # the playback rule's constant

#: ``FaceTable.action`` / ``chain_next`` / request action of "no action".
NO_ACTION = -1


class FaceState(IntEnum):
    """What a face is doing (``FaceTable.state``)."""

    IDLE = 0  # no clip: idle motion moves it
    PLAYING = 1  # a clip plays
    HOLDING = 2  # a clip ended on its peak; held for ``hold_left`` seconds
    WAITING = 3  # still at the peak; the next clip is requested and waits for synthesis


class ClipKind(IntEnum):
    """What a clip is (``FaceTable.kind``, ``RequestTable.kind``)."""

    ACTION = 0  # a performing action
    HINT = 1  # a decay hint (the first part of the representative action)
    NEUTRAL = 2  # back to the neutral face
    NONE = 3  # no request pending (``RequestTable`` only)


def columns(table: Any) -> dict[str, np.ndarray]:
    """Name -> array of every column of ``table`` (a table class or a slots dataclass);
    a sparse column (``BlendOffsets``) as the dense array it reads as."""
    return {k: np.asarray(v) if isinstance(v, BlendOffsets) else v for k, v in _held(table).items()}


def _held(table: Any) -> dict[str, np.ndarray | BlendOffsets]:
    if dataclasses.is_dataclass(table):
        items = ((f.name, getattr(table, f.name)) for f in dataclasses.fields(table))
    else:
        items = vars(table).items()
    return {k: v for k, v in items if isinstance(v, np.ndarray | BlendOffsets)}


class PlacementTable:
    """Where characters stand and who they are; written only when the world is built.

    Columns: ``position`` (N, 2) float32 metres; ``radius`` (N,) float32 perception
    radius in metres; ``mindmap_id`` (N,) int16 index into the world's mind maps.
    """

    def __init__(self, n: int) -> None:
        self.position = np.zeros((n, 2), np.float32)
        self.radius = np.zeros(n, np.float32)
        self.mindmap_id = np.zeros(n, np.int16)


class MoodTable:
    """The mood model (eq. 2-4): ``mood``, ``personality``, ``context``, each (N, E) float32."""

    def __init__(self, n: int, n_emotions: int) -> None:
        self.mood = np.zeros((n, n_emotions), np.float32)
        self.personality = np.zeros((n, n_emotions), np.float32)
        self.context = np.zeros((n, n_emotions), np.float32)


class ContagionTable:
    """Who perceived what when (perception between neighbours).

    Columns: ``last_perceived`` (N,) float64 seconds of the last action perceived or
    performed (``-refractory`` at the start: free from tick 0); ``hop`` (N,) int16
    reactions between a scripted stimulus and the current reaction.
    """

    def __init__(self, n: int, refractory: float) -> None:
        self.last_perceived = np.full(n, -float(refractory), np.float64)
        self.hop = np.zeros(n, np.int16)


class FaceTable:
    """Face playback.

    Columns: ``state`` (N,) int8 ``FaceState``; ``kind`` (N,) int8 ``ClipKind`` of the
    clip playing or last played; ``clip_id`` (N,) int32 into the frame store (-1
    none); ``action`` (N,) int32 code of the action shown (``NO_ACTION``);
    ``chain_next`` (N,) int32 code of the next action of a ``then:`` chain
    (``NO_ACTION``); ``cursor`` (N,) float32 frames into the clip; ``hold_left`` (N,)
    float32 seconds left at the peak; ``anchor`` (R, N) int64 graph node per region the
    face rests on (the neutral source, or where its last clip ended: the next clip's
    start and the idle hops' centre), a view of face-major (N, R) storage: the ticks
    read and write a face's nodes together (``anchors_of``, ``set_anchors``): one
    cache line, where region-major storage put them on R lines; ``pose`` (N, L, 2)
    float32 the face now; ``offset`` (N, L, 2) float32 pose at a clip's start minus its
    first frame, faded out over ``BLEND_FRAMES`` (``sim.face.blend.BlendOffsets``: held
    only for the faces in their blend; playback ends it, then it reads 0).
    """

    def __init__(self, n: int, n_landmarks: int, regions: tuple[str, ...]) -> None:
        self.regions = regions
        self.state = np.full(n, FaceState.IDLE, np.int8)
        self.kind = np.full(n, ClipKind.ACTION, np.int8)
        self.clip_id = np.full(n, -1, np.int32)
        self.action = np.full(n, NO_ACTION, np.int32)
        self.chain_next = np.full(n, NO_ACTION, np.int32)
        self.cursor = np.zeros(n, np.float32)
        self.hold_left = np.zeros(n, np.float32)
        self.anchor = np.zeros((n, len(regions)), np.int64).T
        self.pose = np.zeros((n, n_landmarks, 2), np.float32)
        self.offset = BlendOffsets(n, n_landmarks)


def anchors_of(anchor: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """(R, k) int64 the nodes of faces ``rows`` (k,) in ``FaceTable.anchor`` (R, N): one
    row gather (``take`` along axis 1 of the view would copy the whole column first)."""
    return anchor.T.take(rows, axis=0).T


def set_anchors(anchor: np.ndarray, rows: np.ndarray, nodes: np.ndarray) -> None:
    """Set the nodes of the distinct faces ``rows`` (k,) in ``FaceTable.anchor`` to
    ``nodes`` (k, R): a face's nodes one record (``put_rows``)."""
    put_rows(anchor.T, rows, np.ascontiguousarray(nodes, np.int64))


class RequestTable:
    """Clip requests waiting for synthesis, one per face (owned by ``SynthesisSystem``).

    Columns: ``kind`` (N,) int8 ``ClipKind`` (``NONE``: nothing pending); ``label``
    (N,) int16 into ``sim.data.labels.LABELS``; ``action`` (N,) int32 action code;
    ``seq`` (N,) int64 arrival order.
    """

    def __init__(self, n: int) -> None:
        self.kind = np.full(n, ClipKind.NONE, np.int8)
        self.label = np.zeros(n, np.int16)
        self.action = np.full(n, NO_ACTION, np.int32)
        self.seq = np.zeros(n, np.int64)


@dataclasses.dataclass(slots=True)
class Tables:
    """Every table of one world; ``idle`` is None when the scene turns idle motion off."""

    placement: PlacementTable
    mood: MoodTable
    decay: DecayPool
    contagion: ContagionTable
    face: FaceTable
    requests: RequestTable
    idle: IdleState | None = None
    appearance: AppearanceTable | None = None  # identities and composed poses (issue 11)
    life: LifeTable | None = None  # blinks, eyes, head, reaction timing

    @property
    def n(self) -> int:
        return len(self.placement.mindmap_id)

    def by_name(self) -> dict[str, Any]:
        """Table name (as in the access declarations) -> table."""
        return {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if getattr(self, f.name) is not None
        }

    def nbytes(self) -> int:
        """Bytes held by every column (a sparse column's own, not its dense size)."""
        return sum(a.nbytes for t in self.by_name().values() for a in _held(t).values())
