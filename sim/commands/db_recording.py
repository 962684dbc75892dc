"""``crowdface db segment|check``: cut a recording into expressions; check a database.

::

    crowdface db segment TRACK.csv [--json] [--write DIR] [--on X] [--neutral X]
                         [--min-frames N] [--max-rotation DEG] [--mode M] [--labels A,B]
    crowdface db check [--db SPEC] [--db-seed N] [--json]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sim.commands.common import print_json
from sim.errors import InputError


def register(
    dbsub: argparse._SubParsersAction, db_args: Callable[[argparse.ArgumentParser], None]
) -> None:
    """Add ``segment`` and ``check`` to ``crowdface db``; ``db_args`` adds --db/--db-seed."""
    seg = dbsub.add_parser(
        "segment", help="find expression episodes in a long OpenFace / py-feat track"
    )
    seg.add_argument("track", metavar="TRACK.csv", help="OpenFace 2 / 1.x or py-feat CSV")
    seg.add_argument("--json", action="store_true", help="print the episodes as JSON")
    seg.add_argument(
        "--write",
        metavar="DIR",
        help="write one CSV per labelled episode (original header and rows) and labels.csv "
        "into DIR (new or empty)",
    )
    seg.add_argument("--on", type=float, default=0.3, help="activation of an episode (0-1]")
    seg.add_argument("--neutral", type=float, default=0.12, help="near-neutral activation")
    seg.add_argument("--min-frames", type=int, default=3, help="frames above --on, at least")
    seg.add_argument(
        "--max-rotation", type=float, default=20.0, help="out-of-plane degrees learned from"
    )
    seg.add_argument("--mode", default="auto", help="auto, aus or landmarks")
    seg.add_argument(
        "--labels", default="", help="landmark mode: one label per episode, comma-separated"
    )
    seg.set_defaults(func=run_segment)

    check = dbsub.add_parser(
        "check", help="quality report of a database before building graphs from it"
    )
    db_args(check)
    check.add_argument("--json", action="store_true", help="print the report as JSON")
    check.set_defaults(func=run_check)


def _options(args: argparse.Namespace):
    from sim.data.labels import normalise_label
    from sim.data.segment import SegmentOptions

    labels = []
    for text in filter(None, (t.strip() for t in args.labels.split(","))):
        label = normalise_label(text)
        if label is None:
            raise InputError(f"unknown label {text!r}", "--labels")
        labels.append(label)
    opts = SegmentOptions(
        on=args.on,
        neutral=args.neutral,
        min_frames=args.min_frames,
        max_rotation=args.max_rotation,
        mode=args.mode.strip().lower(),
        labels=tuple(labels),
    )
    opts.check(None, flags=True)
    return opts


def run_segment(args: argparse.Namespace) -> int:
    from sim.data.headpose import head_rotation
    from sim.data.segment import segment_arrays
    from sim.data.tracks_csv import read_tracks

    opts = _options(args)
    path = Path(args.track).expanduser()
    results = []
    for track in read_tracks(path):
        where = f"{path}#face{track.face}" if track.face is not None else str(path)
        seg = segment_arrays(track.frames, track.columns, opts, where)
        rotation, source = head_rotation(track.frames, track.columns, seg.profile.calm)
        results.append((track, seg, rotation, source))
    written = _write(path, results, Path(args.write).expanduser()) if args.write else []
    report = [
        {
            "track": str(path),
            "face": track.face,
            "tool": track.tool,
            "frames": len(track.frames),
            "mode": seg.mode,
            "rotation_source": source,
            "out_of_plane_frames": int((rotation > opts.max_rotation).sum()),
            "episodes": [ep.as_dict() for ep in seg.episodes],
        }
        for track, seg, rotation, source in results
    ]
    if args.json:
        print_json({"tracks": report, "written": [str(p) for p in written]})
        return 0
    for r in report:
        face = f" face {r['face']}" if r["face"] is not None else ""
        print(
            f"{r['track']}{face}: {r['frames']} frames ({r['tool']}), {r['mode']} mode, "
            f"{len(r['episodes'])} episode(s), {r['out_of_plane_frames']} frame(s) out of plane"
        )
        print(f"{'#':>3} {'start':>7} {'apex':>7} {'end':>7}  {'label':<10} {'conf':>5}")
        for k, ep in enumerate(r["episodes"], 1):
            print(
                f"{k:>3} {ep['start']:>7} {ep['apex']:>7} {ep['end']:>7}  "
                f"{ep['label'] or '-':<10} {ep['confidence']:>5.2f}"
            )
    if written:
        print(f"wrote {len(written) - 1} episode file(s) and labels.csv to {args.write}")
    return 0


def _safe(name: str) -> str:
    """A file name part from anything (a track's stem may hold any character)."""
    return re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_")[:60] or "track"


def _write(path: Path, results: list, out: Path) -> list[Path]:
    """Episode CSVs (the original header line and rows, byte for byte) and labels.csv,
    written into a temporary folder renamed onto ``out``: a failure leaves nothing."""
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(
            "exists and is not an empty folder (nothing was written)", f"--write {out}"
        )
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            lines = fh.read().splitlines(keepends=True)
    except OSError as exc:
        raise InputError(f"cannot read: {exc}", str(path)) from None
    stem = _safe(path.stem)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        rows = ["file,label,subject\n"]
        names = []
        for track, seg, _, _ in results:
            face = f"_face{_safe(track.face)}" if track.face is not None else ""
            for k, ep in enumerate(seg.episodes, 1):
                if ep.label is None:
                    continue
                name = f"{stem}{face}_ep{k:03d}_{ep.label}.csv"
                picked = track.lines[ep.start : ep.end + 1]
                text = lines[0] + "".join(lines[i - 1] for i in picked)
                (tmp / name).write_text(text, encoding="utf-8", newline="")
                rows.append(f"{name},{ep.label},{stem}{face}\n")
                names.append(name)
        (tmp / "labels.csv").write_text("".join(rows), encoding="utf-8")
        os.chmod(tmp, 0o777 & ~_umask())
        if out.exists():
            out.rmdir()
        os.replace(tmp, out)
    except OSError as exc:
        raise InputError(f"cannot write: {exc}", f"--write {out}") from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return [out / n for n in names] + [out / "labels.csv"]


def _umask() -> int:
    from sim.atomic import current_umask

    return current_umask()


def run_check(args: argparse.Namespace) -> int:
    from sim.data.quality import check_db, format_report
    from sim.data.spec import load_db

    report: dict[str, Any] = check_db(load_db(args.db, seed=args.db_seed))
    if args.json:
        print_json(report)
    else:
        print(format_report(report))
    return 0
