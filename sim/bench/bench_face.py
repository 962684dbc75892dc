"""Benchmarks of a crowd's faces (issue 11): identity, life and variety.

``identity_spread_iod``: mean pairwise similarity-aligned RMS between the neutral
faces of 400 characters of a world, in interocular distances (real people: about
0.07). ``asymmetry_iod``: their median mirror asymmetry (real tracks: 0.037-0.055).
``distinct_tracks_1k``: 1,000 characters receive one stimulus (``gift``) in the same
tick; over the next 2 s their composed tracks, each minus its own neutral (identity
removed) and with head motion, blinks and eye motion switched off, are scaled to a
230 px face; the record is the number of characters whose nearest other track is at
least 0.3 px RMS away: 1,000 means no two characters move alike.
``blinks_per_min``: median blinks per minute over 1,000 idle characters in 20 s.
``expression_rms_iod_<label>``: RMS landmark displacement at the synthesised peak of
each emotion (builtin graphs, no variation), in IOD: how far the face moves.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sim.bench.bench_crowd import _graphs, _scene
from sim.bench.core import Bench, Record

FACE_PX = 230.0
DISTINCT_PX = 0.3


def _world(n: int, **life):
    from sim.assembly import build_world

    scene = _scene(n)
    if life:
        scene.life = dataclasses.replace(scene.life, **life)
    return build_world(scene, graphs=_graphs(scene))


def _identity(quick: bool) -> list[Record]:
    from sim.face import measure

    world = _world(400)
    try:
        faces = world.face.neutral
        spread = measure.pairwise_spread(faces)
        asym = measure.mirror_asymmetry(faces)
    finally:
        world.close()
    med = float(np.median(asym))
    detail = {"characters": 400, "p5": round(float(np.percentile(asym, 5)), 4)}
    detail |= {"p95": round(float(np.percentile(asym, 95)), 4), "range": [0.025, 0.06]}
    return [
        Record("identity_spread_iod", spread, "IOD", 0.06, "higher", {"characters": 400}),
        Record("asymmetry_iod", med, "IOD", 0.06, "lower", detail),
    ]


def nearest_rms(tracks: np.ndarray) -> np.ndarray:
    """Per track (n, D) of 2D points: RMS point distance to its nearest other track, (n,)."""
    from scipy.spatial.distance import pdist, squareform

    d = squareform(pdist(tracks.astype(np.float64))) / np.sqrt(tracks.shape[1] / 2)
    np.fill_diagonal(d, np.inf)
    return d.min(axis=1)


def _distinct(quick: bool) -> list[Record]:
    world = _world(1000, head=False, blink=False, eyes=False)
    try:
        for _ in range(world.ticks_for(1.0)):
            world.step()
        for row in range(len(world.names)):
            world.send_stimulus(row, "gift")
        frames = []
        for k in range(world.ticks_for(2.0)):
            world.step()
            if k % 2 == 0:
                frames.append(world.poses - world.face.neutral)
        reacted = int((world.tables.face.action >= 0).sum())
        scale = FACE_PX / np.ptp(world.face.neutral[:, :, 1], axis=1)  # (n,)
        synthesis = world.systems["synthesis"]
        made = {"clips": synthesis.clips_made, "versions": synthesis.clips_lagged}
    finally:
        world.close()
    tracks = np.stack(frames, 1) * scale[:, None, None, None]  # (n, T, L, 2)
    n = len(tracks)
    nearest = nearest_rms(tracks.reshape(n, -1))
    count = int((nearest >= DISTINCT_PX).sum())
    detail = {"characters": n, "reacting": reacted, "frames": len(frames), "px": DISTINCT_PX}
    detail |= made  # clips synthesised, and versions of them (``sim/motion/lags.py``)
    detail |= {"nearest_min_px": round(float(nearest.min()), 3)}
    detail |= {"nearest_median_px": round(float(np.median(nearest)), 3)}
    return [Record("distinct_tracks_1k", count, "tracks", 1000, "higher", detail)]


def _blinks(quick: bool) -> list[Record]:
    from sim.face.life import blink_count

    seconds = 10.0 if quick else 20.0
    world = _world(1000)
    try:
        closure = []
        for _ in range(world.ticks_for(seconds)):
            world.step()
            closure.append(world.life.blink.copy())
    finally:
        world.close()
    per_min = blink_count(np.stack(closure)) * 60.0 / seconds
    med = float(np.median(per_min))
    detail = {"characters": 1000, "seconds": seconds, "range": [8, 25]}
    detail |= {"p10": float(np.percentile(per_min, 10)), "p90": float(np.percentile(per_min, 90))}
    return [Record("blinks_per_min", med, "1/min", 25, "lower", detail)]


def _expressions(quick: bool) -> list[Record]:
    from sim.data.labels import EMOTIONS
    from sim.face.measure import iod
    from sim.motion.synth import Synthesizer

    graphs = _graphs(_scene(10))
    synth = Synthesizer(graphs, fps=30.0)
    neutral = np.asarray(graphs.neutral, np.float64)
    out = []
    for label in EMOTIONS:
        peak = synth.clip(label, np.random.default_rng(0), variation=False).frames[-1]
        rms = np.sqrt(((peak - neutral) ** 2).sum(-1).mean()) / iod(neutral)
        out.append(Record(f"expression_rms_iod_{label}", float(rms), "IOD", None, "higher"))
    return out


BENCHMARKS: list[Bench] = [
    Bench(("identity_spread_iod", "asymmetry_iod"), _identity),
    Bench(("distinct_tracks_1k",), _distinct),
    Bench(("blinks_per_min",), _blinks),
    Bench(
        tuple(
            f"expression_rms_iod_{e}"
            for e in ("anger", "contempt", "disgust", "fear", "happiness", "sadness", "surprise")
        ),
        _expressions,
    ),
]
