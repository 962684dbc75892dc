"""Expression episodes in a long tracker recording.

A recording of an actor is mostly neutral with expressions in between. Each frame gets
an *activation* (how far the face is from the actor's own neutral):

- **AU mode** (the track has AU intensity columns: OpenFace ``AUxx_r`` on 0-5, py-feat
  ``AUxx`` on 0-1; both scaled to 0-1): every AU is measured from its baseline, the
  actor's neutral: a first pass measures from the ``BASELINE_PERCENTILE`` of each AU,
  the baseline is then each AU's median over the calmest ``CALM_SHARE`` of the frames
  (so a recording must be near neutral that much of the time; trackers' neutral AU
  values are rarely 0). An AU whose baseline is above ``SATURATED`` carries no
  evidence and is left out. Each EMFACS prototype (``sim.data.prototypes``) scores the
  mean over its AU groups of the group's strongest activation; the activation is the
  best score.
- **landmark mode** (no AUs): frames are rigidly aligned, the neutral is the median of
  the quieter half, and the activation is the larger of the brows' and the mouth's mean
  landmark displacement in units of ``LANDMARK_UNIT`` IOD (eyes left out: blinks).

The activation is median-filtered over 3 frames. An episode is a stretch of at least
``min_frames`` frames above ``on`` together with its way in and out: ``start`` is the
last frame at or below ``neutral`` before it, ``apex`` its highest frame, ``end`` the
first frame at or below ``neutral`` after the apex (stretches between the same two
neutral frames are one episode). AU mode labels an episode by the prototype that best
explains the AUs active at the apex (score times the share of active prototype AUs it
covers); ``confidence`` is the margin over the runner-up, (best - second) / best.
Landmark mode takes labels from a list (``labels``, in episode order) or leaves them
unlabelled.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from sim.data.faceframe import (
    align,
    corner_asymmetry,
    median_frame,
    neutral_of,
    region_displacement,
)
from sim.data.labels import LABELS
from sim.data.prototypes import PROTOTYPES, UNILATERAL
from sim.errors import DatabaseError

BASELINE_PERCENTILE = 5.0
CALM_SHARE = 0.3
SATURATED = 0.75
#: Landmark-mode activation 1.0 = this mean displacement of a region (IOD).
LANDMARK_UNIT = 0.1
#: Lip-corner asymmetry (IOD) at which a unilateral prototype counts fully.
ASYMMETRY_FULL = 0.05
MIN_TRACK_FRAMES = 10
AU_COLUMN = re.compile(r"AU(\d\d)(_r)?")
MODES = ("auto", "aus", "landmarks")


@dataclass(frozen=True, slots=True)
class SegmentOptions:
    """Thresholds of segmentation (``segment.KEY=VALUE`` in a SPEC, flags on the CLI).

    on : activation an episode must reach, (0, 1].
    neutral : activation at or below which a frame is near-neutral, [0, on).
    min_frames : frames above ``on`` that make an episode, >= 1.
    max_rotation : degrees of out-of-plane head rotation above which a frame is not
        learned from, (0, 90].
    mode : ``auto`` (AUs when the track has them), ``aus`` or ``landmarks``.
    labels : landmark mode: one label per episode, in order.
    """

    on: float = 0.3
    neutral: float = 0.12
    min_frames: int = 3
    max_rotation: float = 20.0
    mode: str = "auto"
    labels: tuple[str, ...] = ()

    def check(self, where: str | None, flags: bool = False) -> None:
        """Raise ``DatabaseError`` naming the field (``flags``: the ``--flag``) when out
        of range."""
        rules = [
            ("on", 0.0 < self.on <= 1.0, "in (0, 1]"),
            ("neutral", 0.0 <= self.neutral < self.on, f"in [0, on={self.on:g})"),
            ("min_frames", self.min_frames >= 1, "an integer >= 1"),
            ("max_rotation", 0.0 < self.max_rotation <= 90.0, "in (0, 90] degrees"),
            ("mode", self.mode in MODES, f"one of {', '.join(MODES)}"),
        ]
        for name, ok, expected in rules:
            if not ok:
                what = "--" + name.replace("_", "-") if flags else f"segment option {name}"
                raise DatabaseError(
                    f"{what}: expected {expected}, got {getattr(self, name)!r}", where
                )
        bad = [lab for lab in self.labels if lab not in LABELS]
        if bad:
            raise DatabaseError(
                f"segment option labels: unknown label {bad[0]!r} (expected {', '.join(LABELS)})",
                where,
            )

    @classmethod
    def parse(cls, pairs: dict[str, str], where: str) -> SegmentOptions:
        """Options from text ``{"on": "0.4", "labels": "happiness/sadness"}``."""
        kinds = {f.name: f.type for f in fields(cls)}
        values: dict[str, Any] = {}
        for key, text in pairs.items():
            if key not in kinds:
                raise DatabaseError(
                    f"unknown segment option {key!r} (known: {', '.join(kinds)})", where
                )
            try:
                if key == "labels":
                    values[key] = tuple(t.strip().lower() for t in text.split("/") if t.strip())
                elif key == "mode":
                    values[key] = text.strip().lower()
                elif key == "min_frames":
                    values[key] = int(text)
                else:
                    values[key] = float(text)
            except ValueError:
                raise DatabaseError(
                    f"segment option {key}: expected a number, got {text!r}", where
                ) from None
        opts = cls(**values)
        opts.check(where)
        return opts


@dataclass(slots=True)
class Episode:
    """One expression in a recording; frame indices into the track (0-based)."""

    start: int
    apex: int
    end: int
    label: str | None
    confidence: float
    activation: float
    scores: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["confidence"] = round(self.confidence, 3)
        d["activation"] = round(self.activation, 3)
        d["scores"] = {k: round(v, 3) for k, v in self.scores.items()}
        return d


@dataclass(slots=True)
class Segmentation:
    """What segmentation found in one track.

    mode : ``aus`` or ``landmarks``.
    activation : ndarray, shape (T,): the smoothed activation.
    scores : ndarray, shape (T, E): prototype scores (AU mode; E = len(PROTOTYPES)),
        or shape (T, 0).
    episodes : in time order, not overlapping.
    """

    mode: str
    activation: np.ndarray
    scores: np.ndarray
    episodes: list[Episode]
    profile: Profile


def au_table(columns: dict[str, np.ndarray]) -> tuple[list[int], np.ndarray]:
    """AU numbers and their intensities scaled to 0-1, (T, K); missing values are 0."""
    aus, cols = [], []
    for name, values in columns.items():
        m = AU_COLUMN.fullmatch(name)
        if m and int(m.group(1)) not in aus:
            aus.append(int(m.group(1)))
            cols.append(np.clip(np.nan_to_num(values) / (5.0 if m.group(2) else 1.0), 0, 1))
    n = len(next(iter(columns.values()))) if columns else 0
    return aus, (np.stack(cols, axis=1) if cols else np.zeros((n, 0)))


def prototype_scores(
    intensity: np.ndarray,
    aus: list[int],
    baseline: np.ndarray,
    asymmetry: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame prototype scores and label scores.

    Parameters
    ----------
    intensity : ndarray, shape (T, K), AU intensities on 0-1
    aus : the K AU numbers
    baseline : ndarray, shape (K,), the actor's neutral intensities
    asymmetry : ndarray, shape (T,), lip-corner asymmetry in IOD (unilateral prototypes)

    Returns
    -------
    scores : ndarray, shape (T, E): mean over groups of the strongest rise, E =
        len(PROTOTYPES); 0 where fewer than half a prototype's groups are measurable.
    label_scores : ndarray, shape (T, E): scores times the share of the active
        prototype AUs each prototype covers (what labelling compares).
    """
    rise = np.clip(intensity - baseline, 0.0, None)
    usable = baseline <= SATURATED
    col = {au: k for k, au in enumerate(aus) if usable[k]}
    proto_cols = sorted({col[a] for gs in PROTOTYPES.values() for g in gs for a in g if a in col})
    total = rise[:, proto_cols].sum(axis=1) if proto_cols else np.zeros(len(rise))
    t = len(rise)
    scores = np.zeros((t, len(PROTOTYPES)))
    label_scores = np.zeros_like(scores)
    for e, (label, groups) in enumerate(PROTOTYPES.items()):
        acts, covered = [], set()
        for g in groups:
            ks = [col[a] for a in g if a in col]
            if ks:
                acts.append(rise[:, ks].max(axis=1))
                covered.update(ks)
        if 2 * len(acts) < len(groups):
            continue
        s = np.mean(acts, axis=0)
        if label in UNILATERAL:
            side = np.zeros(t) if asymmetry is None else asymmetry / ASYMMETRY_FULL
            s = s * np.clip(side, 0.0, 1.0)
        scores[:, e] = s
        share = rise[:, sorted(covered)].sum(axis=1) / np.maximum(total, 1e-9)
        label_scores[:, e] = s * share
    return scores, label_scores


def _smooth(x: np.ndarray) -> np.ndarray:
    from scipy.ndimage import median_filter

    return median_filter(x, size=3, mode="nearest") if len(x) >= 3 else x


def find_episodes(
    activation: np.ndarray, on: float, neutral: float, min_frames: int
) -> list[tuple[int, int, int]]:
    """(start, apex, end) triples of the episodes in a (T,) activation (see module doc)."""
    t = len(activation)
    idx = np.arange(t)
    calm = activation <= neutral
    last_calm = np.maximum.accumulate(np.where(calm, idx, -1))  # at or before i
    next_calm = np.minimum.accumulate(np.where(calm, idx, t)[::-1])[::-1]  # at or after i
    active = np.concatenate([[False], activation > on, [False]])
    edges = np.flatnonzero(np.diff(active.astype(np.int8)))
    runs = [(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= min_frames]
    out: list[tuple[int, int, int]] = []
    for a, b in runs:
        start = max(int(last_calm[a]), 0)
        end = min(int(next_calm[b - 1]), t - 1)
        apex = a + int(np.argmax(activation[a:b]))
        if out and start < out[-1][2]:  # no neutral frame in between: the same episode
            s0, p0, _ = out[-1]
            apex = p0 if activation[p0] >= activation[apex] else apex
            out[-1] = (s0, apex, max(end, out[-1][2]))
        else:
            out.append((start, apex, end))
    return out


@dataclass(slots=True)
class Profile:
    """Per-frame measures of one track against the actor's neutral.

    mode : ``aus`` or ``landmarks``.
    activation : ndarray, shape (T,), smoothed.
    scores, label_scores : ndarray, shape (T, E) (AU mode) or (T, 0); see
        ``prototype_scores``.
    aligned : ndarray, shape (T, 68, 2): frames rigidly aligned to the neutral.
    neutral : ndarray, shape (68, 2): the actor's neutral, aligned.
    calm : ndarray of bool, shape (T,): near-neutral frames.
    """

    mode: str
    activation: np.ndarray
    scores: np.ndarray
    label_scores: np.ndarray
    aligned: np.ndarray
    neutral: np.ndarray
    calm: np.ndarray


def profile(
    frames: np.ndarray,
    columns: dict[str, np.ndarray],
    mode: str = "auto",
    neutral_level: float = 0.12,
    starts_neutral: bool = False,
    where: str = "track",
) -> Profile:
    """Activation and prototype scores of every frame (module docstring).

    ``starts_neutral``: a cut clip; its first two frames are the neutral (instead of
    the calm frames of a long recording).
    """
    aus, intensity = au_table(columns)
    if mode == "auto":
        mode = "aus" if aus else "landmarks"
    if mode == "aus" and not aus:
        raise DatabaseError("segment mode aus: the track has no AU intensity columns", where)
    t = len(frames)
    head = np.zeros(t, dtype=bool)
    head[:2] = True
    aligned = align(
        frames, np.median(frames[head], axis=0) if starts_neutral else median_frame(frames)
    )
    if mode == "aus":
        if starts_neutral:
            calmest = head
        else:
            first = np.percentile(intensity, BASELINE_PERCENTILE, axis=0)
            rough_act = prototype_scores(intensity, aus, first)[0].max(axis=1)
            calmest = rough_act <= np.percentile(rough_act, 100 * CALM_SHARE)
        baseline = np.median(intensity[calmest], axis=0)
        scores0, _ = prototype_scores(intensity, aus, baseline)
        calm = _smooth(scores0.max(axis=1)) <= neutral_level
        neutral = neutral_of(aligned, head if starts_neutral else calm)
        scores, label_scores = prototype_scores(
            intensity, aus, baseline, corner_asymmetry(aligned, neutral)
        )
        activation = _smooth(scores.max(axis=1))
    else:
        if starts_neutral:
            neutral = neutral_of(aligned, head)
        else:
            disp = region_displacement(aligned, neutral_of(aligned))
            quiet = np.max(list(disp.values()), axis=0)
            neutral = neutral_of(aligned, quiet <= np.percentile(quiet, 100 * CALM_SHARE))
        disp = region_displacement(aligned, neutral)
        activation = _smooth(np.max(list(disp.values()), axis=0) / LANDMARK_UNIT)
        scores = label_scores = np.zeros((t, 0))
    calm = activation <= neutral_level
    return Profile(mode, activation, scores, label_scores, aligned, neutral, calm)


def label_at(prof: Profile, apex: int) -> tuple[str | None, float, dict[str, float]]:
    """AU mode: (label, confidence, scores) of the prototype best explaining ``apex``."""
    if prof.mode != "aus":
        return None, 0.0, {}
    names = list(PROTOTYPES)
    near = prof.label_scores[max(apex - 1, 0) : apex + 2].mean(axis=0)
    order = np.argsort(near)[::-1]
    best, second = near[order[0]], near[order[1]]
    confidence = float((best - second) / best) if best > 0 else 0.0
    at = {n: float(v) for n, v in zip(names, prof.scores[apex], strict=True)}
    return (names[order[0]] if best > 0 else None), confidence, at


def segment_arrays(
    frames: np.ndarray,
    columns: dict[str, np.ndarray],
    options: SegmentOptions = SegmentOptions(),  # noqa: B008 - frozen, immutable
    where: str = "track",
) -> Segmentation:
    """Find the expression episodes of one track.

    Parameters
    ----------
    frames : ndarray, shape (T, 68, 2), image pixels
    columns : AU (and other) columns, name -> (T,) values (``Track.columns``)
    options : thresholds (checked here)
    where : the file, for error messages

    Raises ``DatabaseError`` for a track shorter than ``MIN_TRACK_FRAMES``, ``mode:
    aus`` on a track without AU columns, or a label list that does not match the
    episodes found.
    """
    options.check(where)
    t = len(frames)
    if t < MIN_TRACK_FRAMES:
        raise DatabaseError(
            f"too few frames to segment: {t} (need at least {MIN_TRACK_FRAMES})", where
        )
    prof = profile(frames, columns, options.mode, options.neutral, where=where)
    episodes = []
    for start, apex, end in find_episodes(
        prof.activation, options.on, options.neutral, options.min_frames
    ):
        label, confidence, at = label_at(prof, apex)
        episodes.append(
            Episode(
                int(start),
                int(apex),
                int(end),
                label,
                confidence,
                float(prof.activation[apex]),
                at,
            )
        )
    if prof.mode == "landmarks" and options.labels:
        if len(options.labels) != len(episodes):
            raise DatabaseError(
                f"segment option labels: {len(options.labels)} label(s) given for "
                f"{len(episodes)} episode(s) found",
                where,
            )
        for ep, label in zip(episodes, options.labels, strict=True):
            ep.label, ep.confidence = label, 1.0
    return Segmentation(prof.mode, prof.activation, prof.scores, episodes, prof)
