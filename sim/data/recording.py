"""Tracker recordings -> learnable sequences.

- An **unlabelled track with AU columns** (or any track given ``segment.*`` options)
  is segmented (``sim.data.segment``): each labelled episode becomes one sequence from
  its start (the last near-neutral frame) to its apex. Unlabelled episodes are skipped
  and counted.
- A **labelled clip** is checked from its first frames (a cut clip starts neutral):
  one that goes neutral -> apex -> neutral is cut at its apex and the return is
  dropped (preparation appends the reversed, apex-to-neutral copy, which is the
  return the graphs learn); a clip that never leaves neutral, or whose apex the
  prototypes label differently (AU columns only), is kept whole and raises a
  ``DataWarning``.
- Frames turned out of the image plane by more than ``max_rotation`` degrees
  (``sim.data.headpose``) are dropped from every sequence and counted.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from sim.data.headpose import head_rotation
from sim.data.segment import (
    MIN_TRACK_FRAMES,
    SegmentOptions,
    label_at,
    profile,
    segment_arrays,
)
from sim.data.tracks_csv import Track

#: A clip "returns" when its last frames fall below this share of its apex activation.
RETURN_SHARE = 0.5
#: A given label disagrees when its prototype scores below this share of the best one.
AGREEMENT_SHARE = 0.5
OUT_OF_PLANE = "out-of-plane head rotation"


@dataclass(slots=True)
class Learned:
    """What one track gives to a database.

    pieces : (frames (T, 68, 2), label, name suffix) per sequence.
    notes : per piece, what the quality report shows (prototype label at the apex and
        its scores, frames dropped and why, warnings).
    dropped : frames left out, by reason.
    skipped : episodes or clips left out, by reason.
    warnings : (kind, one-line message) pairs.
    """

    pieces: list[tuple[np.ndarray, str, str]] = field(default_factory=list)
    notes: list[dict] = field(default_factory=list)
    dropped: Counter = field(default_factory=Counter)
    skipped: Counter = field(default_factory=Counter)
    warnings: list[tuple[str, str]] = field(default_factory=list)


def _keep_in_plane(
    frames: np.ndarray, rotation: np.ndarray, options: SegmentOptions, out: Learned
) -> tuple[np.ndarray, int]:
    ok = rotation <= options.max_rotation
    out.dropped[OUT_OF_PLANE] += int((~ok).sum())
    return frames[ok], int((~ok).sum())


def _note(label: str | None, scores: dict, dropped: dict, warnings: list) -> dict:
    return {
        "prototype": label,
        "scores": {k: round(v, 3) for k, v in scores.items()},
        "dropped": {k: v for k, v in dropped.items() if v},
        "warnings": [m for _, m in warnings],
    }


def from_recording(track: Track, options: SegmentOptions, where: str) -> Learned:
    """Segment a long track into one sequence per labelled episode (start to apex)."""
    seg = segment_arrays(track.frames, track.columns, options, where)
    rotation, _ = head_rotation(track.frames, track.columns, seg.profile.calm)
    out = Learned()
    for k, ep in enumerate(seg.episodes):
        if ep.label is None:
            out.skipped["unlabelled episodes"] += 1
            continue
        span = slice(ep.start, ep.apex + 1)
        frames, off = _keep_in_plane(track.frames[span], rotation[span], options, out)
        if len(frames) < 2:
            out.skipped["episodes too short once out-of-plane frames are dropped"] += 1
            continue
        out.pieces.append((frames, ep.label, f"#ep{k + 1}"))
        dropped = {OUT_OF_PLANE: off, "return to neutral after the apex": ep.end - ep.apex}
        out.notes.append(_note(ep.label, ep.scores, dropped, []))
    if not seg.episodes:
        out.skipped["tracks without expression episodes"] += 1
    return out


def from_clip(track: Track, label: str, options: SegmentOptions, where: str) -> Learned:
    """Check a labelled clip: cut a return to neutral at the apex, warn about doubts."""
    out = Learned()
    frames = track.frames
    if len(frames) < MIN_TRACK_FRAMES:  # too short to show an apex and a return
        out.pieces.append((frames, label, ""))
        out.notes.append(_note(None, {}, {}, []))
        return out
    prof = profile(frames, track.columns, options.mode, options.neutral, starts_neutral=True)
    first = np.zeros(len(frames), dtype=bool)
    first[:2] = True  # a cut clip's head pose is measured from its first frames
    act = prof.activation
    apex = int(np.argmax(act))
    best, _, scores = label_at(prof, apex)
    returned = 0
    if act[apex] < options.on:
        if label == "neutral":
            out.pieces.append((frames, label, ""))
            out.notes.append(_note(best, scores, {}, []))
            return out
        out.warnings.append(
            (
                "never leaves neutral",
                f"{where}: clip labelled {label} never leaves neutral "
                f"(peak activation {act[apex]:.2f} < on={options.on:g}); learned as it is",
            )
        )
    else:
        if (
            label != "neutral"
            and best not in (None, label)
            and scores.get(label, 0.0) < AGREEMENT_SHARE * scores[best]
        ):
            out.warnings.append(
                (
                    "apex disagrees with label",
                    f"{where}: clip labelled {label} peaks (frame {apex}) as "
                    f"{best} by its AUs ({label} {scores.get(label, 0.0):.2f}, "
                    f"{best} {scores[best]:.2f}); kept whole",
                )
            )
            # our apex is not the label's: keep the clip whole rather than cut it there
            return _whole(out, track, frames, label, options, first, best, scores)
        tail = act[apex + 1 :]
        if len(tail) and tail.min() <= options.neutral + RETURN_SHARE * (
            act[apex] - options.neutral
        ):
            returned = len(frames) - apex - 1
            out.dropped["return to neutral after the apex"] += returned
            frames = frames[: apex + 1]
    return _whole(out, track, frames, label, options, first, best, scores, returned)


def _whole(
    out: Learned,
    track: Track,
    frames: np.ndarray,
    label: str,
    options: SegmentOptions,
    reference: np.ndarray,
    best: str | None,
    scores: dict,
    returned: int = 0,
) -> Learned:
    """Add ``frames`` (the clip, maybe cut) without its out-of-plane frames."""
    rotation, _ = head_rotation(track.frames, track.columns, reference)
    kept, off = _keep_in_plane(frames, rotation[: len(frames)], options, out)
    if len(kept) < 2:
        out.skipped["clips too short once out-of-plane frames are dropped"] += 1
        return out
    out.pieces.append((kept, label, ""))
    dropped = {OUT_OF_PLANE: off, "return to neutral after the apex": returned}
    out.notes.append(_note(best, scores, dropped, out.warnings))
    return out
