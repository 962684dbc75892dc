"""The paper's evaluation (sec. 7, table 1), reproduced on any database SPEC.

For every forward training sample, the neutral-to-peak motion of its label is
synthesised *without variation* towards the sample's own peak (per region, the peak
node of that label nearest in pose to the sample's last frame: at low compression the
node the sample's peak became, at high compression the node it merged into) and
compared with the sample:

- **length difference**: ``|T_synth - T_sample|`` in frames;
- **pose difference**: the mean, over frames and all landmarks, of the Euclidean
  distance (px) between the synthesised frame and the sample's frame, after the clip
  is linearly resampled in time to the sample's length. The sample is taken as the
  graphs saw it: aligned (``prepare``), sigmoid-cleaned, and re-based on the mean
  neutral face (``mean neutral + frame - frame 0``), because the graphs store motion as
  displacements from one mean neutral and synthesis never tries to reproduce a
  subject's face shape. The same distance against the *uncleaned* aligned sample
  (tracker jitter included, which no synthesis can reproduce) is reported as
  ``pose_diff_raw_px``, and against the uncleaned aligned sample in the subject's
  own face (not re-based: face-shape differences from the mean face count as error
  too, the strictest reading of "against the sample") as ``pose_diff_own_face_px``.
  On ``builtin`` all three beat the paper's pose rows.

Per compression the row also holds the compression really reached, ``label_accuracy``
(clips made the way the crowd makes them, variation on, three per sample, whose last
frame is classified by ``LabelClassifier``), the largest per-frame landmark speed of
those clips against the database's 99.9th percentile speed, and the largest spread of
region peak frames (``region_peak_frames``) over all clips made, with and without
variation.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from sim.data.labels import LABELS
from sim.motion.classify import LabelClassifier
from sim.motion.regions import DEFAULT_REGIONS
from sim.motion.synth import Synthesizer
from sim.motion.timing import peak_frame, resample

if TYPE_CHECKING:
    from sim.data.sequence import MotionDB
    from sim.motion.build import Progress
    from sim.motion.graph import MotionGraphs

#: Varied clips per training sample for ``label_accuracy`` and the speed check.
VARIED_PER_SAMPLE = 3


def _stats(x) -> dict[str, float]:
    a = np.asarray(x, dtype=np.float64)
    return {"mean": round(float(a.mean()), 4), "std": round(float(a.std()), 4)}


def pose_difference(clip_frames: np.ndarray, sample_frames: np.ndarray) -> float:
    """Mean per-landmark Euclidean distance (px) after resampling the clip to the sample.

    Parameters
    ----------
    clip_frames : ndarray, shape (T1, L, 2)
    sample_frames : ndarray, shape (T2, L, 2)
    """
    a = resample(np.asarray(clip_frames, np.float32), sample_frames.shape[0])
    return float(np.linalg.norm(a - sample_frames, axis=-1).mean())


def frame_speeds(frames: np.ndarray) -> np.ndarray:
    """Per-frame landmark speeds (px/frame) of (T, L, 2): shape (T - 1, L)."""
    return np.linalg.norm(np.diff(frames, axis=0), axis=-1)


def region_peak_frames(
    frames: np.ndarray, neutral: np.ndarray, regions: Mapping[str, np.ndarray]
) -> np.ndarray:
    """``timing.peak_frame`` of each region that moves (mean landmark displacement).

    Parameters
    ----------
    frames : ndarray, shape (T, L, 2)
    neutral : ndarray, shape (L, 2)
    regions : dict of str to landmark indices

    Returns
    -------
    ndarray, shape (R',), int
        One frame per region that moves (a region the expression leaves still has no
        peak to time).
    """
    out = []
    for idx in regions.values():
        f = peak_frame(np.linalg.norm(frames[:, idx] - neutral[idx], axis=-1).mean(axis=1))
        if f is not None:
            out.append(f)
    return np.array(out or [0])


def sample_targets(graphs: MotionGraphs, sample_disp: np.ndarray, label: int) -> dict[str, int]:
    """Per region, the ``label`` peak node nearest in pose to a sample's peak displacement.

    Parameters
    ----------
    sample_disp : ndarray, shape (L, 2)
        The sample's last frame minus its first (aligned face frame).
    """
    out = {}
    for name, g in graphs.regions.items():
        peaks = np.flatnonzero(g.peak[:, label])
        d = g.disp[peaks] - sample_disp[g.landmarks]
        out[name] = int(peaks[np.argmin((d * d).sum(axis=(1, 2)))])
    return out


def evaluate_graphs(
    graphs: MotionGraphs, prepared: MotionDB, raw: MotionDB | None = None, *, seed: int = 0
) -> dict[str, Any]:
    """One row of the table for built ``graphs`` of the ``prepared`` database.

    ``raw`` is the same database prepared with ``clean=False`` (for
    ``pose_diff_raw_px``); it must list the same sequences in the same order.
    """
    regions = {name: g.landmarks for name, g in graphs.regions.items()}
    neutral = np.asarray(graphs.neutral, np.float32)
    synth = Synthesizer(graphs)
    longest = Synthesizer(graphs, length_rule="longest")
    clf = LabelClassifier.from_db(prepared, regions, neutral)
    fwd = [i for i, s in enumerate(prepared.sequences) if not s.reversed and s.label in LABELS[1:]]
    lens, lens_longest, poses, raws, owns, spreads = [], [], [], [], [], []
    for i in fwd:
        s = prepared.sequences[i]
        k = LABELS.index(s.label)
        sample = neutral + (s.frames - s.frames[0])
        targets = sample_targets(graphs, s.frames[-1] - s.frames[0], k)
        clip = synth.clip_to(targets, s.label)
        lens.append(abs(clip.n_frames - s.n_frames))
        poses.append(pose_difference(clip.frames, sample))
        if raw is not None:
            r = raw.sequences[i].frames
            raws.append(pose_difference(clip.frames, neutral + (r - r[0])))
            owns.append(pose_difference(clip.frames, r))
        spreads.append(np.ptp(region_peak_frames(clip.frames, neutral, regions)))
        lens_longest.append(abs(longest.clip_to(targets, s.label).n_frames - s.n_frames))
    rng = np.random.default_rng(seed)
    want, ends, top_speed = [], [], 0.0
    for i in fwd:
        lab = prepared.sequences[i].label
        for _ in range(VARIED_PER_SAMPLE):
            clip = synth.clip(lab, rng)
            want.append(lab)
            ends.append(clip.frames[-1])
            spreads.append(np.ptp(region_peak_frames(clip.frames, neutral, regions)))
            top_speed = max(top_speed, float(frame_speeds(clip.frames).max()))
    got = clf.predict(np.stack(ends))
    db_speed = np.concatenate([frame_speeds(prepared.sequences[i].frames).ravel() for i in fwd])
    row: dict[str, Any] = {
        "target": graphs.params.compression,
        "compression": round(float(graphs.compression()), 4),
        "length_diff": _stats(lens),
        "pose_diff_px": _stats(poses),
        "label_accuracy": round(
            float(np.mean([a == b for a, b in zip(got, want, strict=True)])), 4
        ),
        "n_samples": len(fwd),
        "nodes": int(sum(g.n_nodes for g in graphs.regions.values())),
        "max_speed_px": round(top_speed, 3),
        "db_speed_p999_px": round(float(np.percentile(db_speed, 99.9)), 3),
        "region_peak_spread_frames": int(max(spreads)),
        "length_diff_longest_rule": _stats(lens_longest),
    }
    if raws:
        row["pose_diff_raw_px"] = _stats(raws)
        row["pose_diff_own_face_px"] = _stats(owns)
    return row


def evaluate(
    spec: str,
    compressions: list[float],
    seed: int = 0,
    *,
    db_seed: int = 0,
    progress: Progress | None = None,
) -> list[dict]:
    """The paper's table on database ``spec``: one row per target compression.

    Graphs are built (or read from the cache, reported to ``progress``) from ``spec``
    prepared with the default options; ``seed`` seeds the builds and the varied clips,
    ``db_seed`` a generated database. Rows: ``target,
    compression, length_diff {mean, std}, pose_diff_px {mean, std}, label_accuracy``
    plus the extras of the module doc.
    """
    from sim.data.prepare import prepare
    from sim.data.spec import load_db
    from sim.motion.cache import cached_build
    from sim.motion.graph import BuildParams

    db = load_db(spec, seed=db_seed)
    prepared = prepare(db, regions=DEFAULT_REGIONS)
    raw = prepare(db, regions=DEFAULT_REGIONS, clean=False)
    rows = []
    for c in compressions:
        graphs = cached_build(
            prepared, BuildParams(compression=float(c), seed=seed), progress=progress
        )
        rows.append(evaluate_graphs(graphs, prepared, raw, seed=seed))
    return rows
