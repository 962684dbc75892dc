"""The scene keys of issue 11: ``life:`` and a character's ``face:`` (file:line:col errors).

``life:`` switches and tunes blinks, head motion, eye motion, reaction timing and
mood-driven amplitude; each part is a mapping or ``false``. A character's ``face:``
names a database subject or a neutral face file inside the scene's folder.
"""

from __future__ import annotations

from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from sim.errors import DatabaseError, Location, SceneError
from sim.face.life import LifeConfig
from sim.scene.schema import FaceSpec
from sim.yamlio import Fields, type_name

#: Neutral face files larger than this are refused (a face is a few kilobytes).
MAX_NEUTRAL_BYTES = 8 * 1024 * 1024


def read_life(top: Fields, tick_rate: float) -> LifeConfig:
    """The ``life:`` section (``life: false`` switches every part off)."""
    d = LifeConfig()
    if not top.has("life"):
        top.raw("life", None)
        return d
    if top.raw("life") is False:
        return LifeConfig(
            blink=False, head=False, eyes=False, timing=False, amplitude=False, wobble=0.0
        )
    f = top.sub("life")
    values: dict[str, Any] = {}

    def part(key: str) -> Fields | None:
        raw = f.raw(key, None)
        if raw is None or raw is True:
            return None
        if raw is False:
            values[key] = False
            return None
        return f.sub(key)

    if (b := part("blink")) is not None:
        values["blink_rate"] = b.float("rate", d.blink_rate, min=2.0, max=60.0)
        values["blink_duration"] = _time(b, "duration", d.blink_duration, tick_rate, 0.05, 0.6)
        b.done()
    if (h := part("head")) is not None:
        values["head_amplitude"] = h.float("amplitude", d.head_amplitude, min=0.0, max=3.0)
        h.done()
    if (e := part("eyes")) is not None:
        values["saccade_interval"] = _time(e, "interval", d.saccade_interval, tick_rate, 0.1, 10.0)
        e.done()
    if (t := part("timing")) is not None:
        values["latency"] = _time(t, "latency", d.latency, tick_rate, 0.0, 2.0)
        values["latency_per_metre"] = _time(t, "per_metre", d.latency_per_metre, tick_rate, 0, 1)
        values["warp"] = t.float("warp", d.warp, min=0.0, max=0.5)
        t.done()
    amp = f.raw("amplitude", True)
    if not isinstance(amp, bool):
        raise f.fail("amplitude", f"amplitude: expected true or false, got {type_name(amp)}")
    values["amplitude"] = amp
    values["wobble"] = f.float("wobble", d.wobble, min=0.0, max=0.3)
    f.done()
    return LifeConfig(**{**_asdict(d), **values})


def _asdict(c: LifeConfig) -> dict[str, Any]:
    return {k: getattr(c, k) for k in c.__slots__}


def _time(f: Fields, key: str, default: float, tick_rate: float, lo: float, hi: float) -> float:
    value = f.time(key, default, tick_rate=tick_rate)
    if not lo <= value <= hi:
        raise f.fail(key, f"{key}: expected a time in [{lo:g}s, {hi:g}s], got {value:g}s")
    return value


def read_face(f: Fields, scene_dir: Path) -> FaceSpec | None:
    """A character's ``face: {subject: ID}`` or ``face: {neutral: FILE}``, or None."""
    if not f.has("face"):
        f.raw("face", None)
        return None
    g = f.sub("face")
    subject = g.str("subject", None)
    rel = g.str("neutral", None)
    g.done()
    if (subject is None) == (rel is None):
        raise SceneError("face: expected exactly one of 'subject' or 'neutral'", g.loc)
    if subject is not None:
        return FaceSpec(subject=subject, loc=g.value_loc("subject"))
    where = g.value_loc("neutral")
    return FaceSpec(neutral=_neutral_file(rel, scene_dir, where), loc=where)


def _neutral_file(rel: str, scene_dir: Path, where: Location | None) -> np.ndarray:
    """Landmarks (68, 2) of a neutral face file inside the scene's folder."""
    pure = PurePosixPath(rel.replace("\\", "/"))
    if pure.is_absolute() or ".." in pure.parts or Path(rel).is_absolute() or ":" in rel:
        raise SceneError(
            f"face.neutral: {rel!r} must be a path inside the scene's folder (no '..', "
            "not absolute)",
            where,
        )
    path = scene_dir / Path(*pure.parts)
    base = scene_dir.resolve()
    if not path.resolve().is_relative_to(base):
        raise SceneError(f"face.neutral: {rel!r} leads outside the scene's folder", where)
    if not path.is_file():
        raise SceneError(f"face.neutral: no file {rel!r} beside the scene", where)
    if path.stat().st_size > MAX_NEUTRAL_BYTES:
        raise SceneError(f"face.neutral: {rel!r} is over {MAX_NEUTRAL_BYTES} bytes", where)
    with open(path, encoding="utf-8-sig", errors="replace") as fh:
        header = [c.strip().lower() for c in fh.readline().split(",")]
    if header == ["x", "y"]:
        try:
            pts = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except ValueError as exc:
            raise SceneError(f"face.neutral: {rel!r}: {exc}", where) from None
        if pts.shape != (68, 2):
            raise SceneError(
                f"face.neutral: {rel!r} has {len(pts)} landmarks, expected 68 (iBUG layout)",
                where,
            )
    else:
        from sim.data.tracks_csv import read_tracks

        try:
            track = read_tracks(path)[0]
        except DatabaseError as exc:
            raise SceneError(f"face.neutral: {exc}", where) from None
        pts = np.median(track.frames[: min(len(track.frames), 10)], axis=0)
    if not np.isfinite(pts).all():
        raise SceneError(f"face.neutral: {rel!r} has non-finite coordinates", where)
    return pts.astype(np.float64)
