"""The appearance table: per-character identity, amplitude, reaction delay, composed pose.

Written by ``systems.compose.ComposeSystem`` (amplitude, pose), ``StimulusSystem`` and
``SynthesisSystem`` (the distance part of the reaction latency: set, then consumed).
Built from the scene with the life table (``sim.face.life.LifeTable``): every
character draws its own identity from the face model unless its ``face:`` names a
database subject or a neutral file.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from sim.errors import SceneError
from sim.face import identity as fid
from sim.face.lazy import MadeOnRead
from sim.face.life import LifeConfig, LifeTable, arousal_weights, settle_head
from sim.scene.schema import FaceSpec

#: Spread of the per-region expressiveness of a face (0.25 = 0.75 .. 1.25).
STYLE = 0.25


class AppearanceTable:
    """Columns of N faces with L landmarks and R retargeted regions.

    Attributes
    ----------
    mean : (L, 2) the motion graphs' mean neutral (what clips are synthesised on).
    neutral : (N, L, 2) each character's own neutral, float32; made at its first read
        from ``identities`` (``sim.face.identity.CrowdIdentities``: the draws are made
        at the build, the faces when someone reads a landmark).
    retarget : (N, R, 2, 2) per-region displacement maps times each face's ``style``,
        float32; made at its first read, as ``neutral``.
    regions : R landmark index arrays (slices where contiguous).
    amplitude : (N,) current expression strength.
    delay : (N,) extra reaction latency of the next action clip, seconds (distance).
    pose : (N, L, 2) composed landmarks (what viewers and exports read); made at the
        first composition (a world nobody reads composes nothing and holds no poses).
    """

    NAME: ClassVar[str] = "appearance"

    neutral = MadeOnRead(lambda t: t._identities.neutral())
    retarget = MadeOnRead(lambda t: t._make_retarget())

    def __init__(
        self,
        mean: np.ndarray,
        regions: tuple,
        amplitude: np.ndarray,
        delay: np.ndarray,
        pose: np.ndarray,
        neutral: np.ndarray | None = None,
        retarget: np.ndarray | None = None,
        identities: fid.CrowdIdentities | None = None,
        style: np.ndarray | None = None,
    ) -> None:
        self.mean, self.regions = mean, regions
        self.amplitude, self.delay, self.pose = amplitude, delay, pose
        if neutral is not None:
            self.neutral = neutral
        if retarget is not None:
            self.retarget = retarget
        self._identities = identities
        self._style = style  # (N, R) float32, folded into retarget when it is made

    def _make_retarget(self) -> np.ndarray:
        out = self._identities.retarget(self.neutral)
        if self._style is not None:
            out *= self._style[:, :, None, None]
            self._style = None
        return out

    def make(self) -> None:
        """Make the identity columns now (a world that reads its faces every tick)."""
        _ = self.neutral, self.retarget


#: Faces composed per block by ``compose_table`` (the same bytes as one call).
COMPOSE_BLOCK = 1024


def compose_table(pose: np.ndarray, looks: AppearanceTable, life: LifeTable) -> np.ndarray:
    """Compose ``looks.pose`` from the mean-face ``pose`` (N, L, 2) and the life columns.

    Landmarks are composed where they are needed (DESIGN.md): when a reader asks
    (``World.poses``, the recorder), not every tick.
    """
    from sim.face.compose import compose

    if looks.pose.shape != looks.neutral.shape:
        looks.pose = np.empty_like(looks.neutral)
    settle_head(life)  # the head the tick left unwritten
    # a block of faces at a time: compose's temporaries stay in cache and are reused,
    # where whole-crowd temporaries were fresh pages every call (100k faces: 2.8x)
    for s in range(0, len(pose), COMPOSE_BLOCK):
        e = s + COMPOSE_BLOCK
        compose(
            looks.neutral[s:e],
            looks.retarget[s:e],
            looks.regions,
            pose[s:e] - looks.mean,
            looks.amplitude[s:e],
            life.blink[s:e],
            life.gaze[s:e],
            life.head[s:e],
            out=looks.pose[s:e],
        )
    return looks.pose


def region_slices(n_landmarks: int) -> tuple:
    """The retargeted regions of an L-landmark face, as ``AppearanceTable.regions``."""
    return _as_slices(fid.region_list(n_landmarks))


def _as_slices(regions: tuple[np.ndarray, ...]) -> tuple:
    out = []
    for idx in regions:
        idx = np.asarray(idx)
        contiguous = len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx)))
        out.append(slice(int(idx[0]), int(idx[0]) + len(idx)) if contiguous else idx)
    return tuple(out)


def build_face_table(
    n: int,
    mean: np.ndarray,
    faces: list[FaceSpec | None],
    life: LifeConfig,
    emotions: tuple[str, ...],
    rng: np.random.Generator,
    subjects: dict[str, np.ndarray] | None = None,
) -> tuple[AppearanceTable, LifeTable]:
    """Identities and life for ``n`` characters.

    Parameters
    ----------
    mean : ndarray, shape (L, 2)
    faces : per named character (the first rows), its ``FaceSpec`` or None.
    subjects : subject id -> neutral (68, 2) of the scene's database, for ``subject:``.
    """
    mean = np.asarray(mean, np.float32)
    n_lm = mean.shape[0]
    regions = fid.region_list(n_lm)
    given = {}
    for row, spec in enumerate(faces):
        if spec is None:
            continue
        if n_lm != 68:
            raise SceneError("face: needs a 68-landmark database", spec.loc)
        if spec.subject is not None:
            if not subjects or spec.subject not in subjects:
                known = ", ".join(sorted(subjects or {})[:8])
                raise SceneError(
                    f"face.subject: unknown subject {spec.subject!r} (known: {known}, ...)",
                    spec.loc,
                )
            given[row] = subjects[spec.subject]
        else:
            given[row] = spec.neutral
    identities = fid.CrowdIdentities(rng, n, mean, given)  # drawn now, made when read
    # each face has its own expressive style: how much each region moves (one person
    # smiles with the mouth, another with the eyes too)
    style = rng.uniform(1 - STYLE, 1 + STYLE, (n, len(regions))).astype(np.float32)
    looks = AppearanceTable(
        mean=mean,
        regions=region_slices(n_lm),
        amplitude=np.ones(n, np.float32),
        delay=np.zeros(n, np.float32),
        pose=np.empty((0, n_lm, 2), np.float32),  # composed when first read
        identities=identities,
        style=style,
    )
    table = LifeTable(n, life, rng, lambda: face_heights(looks.neutral), arousal_weights(emotions))
    return looks, table


def face_heights(neutral: np.ndarray) -> np.ndarray:
    """(N,) float32 height in pixels of each neutral face (N, L, 2)."""
    return np.ptp(neutral[:, :, 1], axis=1).astype(np.float32)
