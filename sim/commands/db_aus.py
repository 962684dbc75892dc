"""``crowdface db aus``: FACS action units (and ARKit weights) of a database's sequences.

::

    crowdface db aus [--db SPEC] [--db-seed N] [--out DIR] [--export KIND ...] [--json]

Every sequence is read as a tracker gives it (raw landmarks in pixels): head motion is
removed against its first frame, which is taken as the neutral, and the AUs are solved
per frame (``sim.rig``). Prints each sequence's peak AU intensities (0-5); with
``--out DIR`` writes the exports (default ``openface``: a complete OpenFace 2 CSV per
sequence).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

from sim.commands.common import print_json, progress
from sim.errors import InputError


def register(dbsub: argparse._SubParsersAction, db_args) -> None:
    p = dbsub.add_parser("aus", help="FACS action units and ARKit weights of every sequence")
    db_args(p)
    p.add_argument("--out", default=None, metavar="DIR", help="write exports into DIR")
    p.add_argument(
        "--export",
        action="append",
        default=None,
        metavar="KIND",
        help="openface (default), livelink, gltf or aus; repeat for several",
    )
    p.add_argument("--fps", type=float, default=30.0, help="frame rate of the sequences (30)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run_aus)


def _name(source: str, used: set[str]) -> str:
    """A file name for a sequence from where it came from (unique within the run)."""
    path = Path(source)
    text = path.stem if path.suffix else path.as_posix()  # a file's stem, or builtin/S005/001
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._")
    name, k = stem or "sequence", 1
    while name in used:
        k += 1
        name = f"{stem}_{k}"
    used.add(name)
    return name


def run_aus(args: argparse.Namespace) -> int:
    from sim.data.spec import load_db
    from sim.rig.aus import OPENFACE_AU_R, au_name
    from sim.rig.exports import check_kinds, write_exports
    from sim.rig.take import take_from_raw

    kinds = check_kinds(args.export or ["openface"])
    if not (np.isfinite(args.fps) and args.fps > 0):
        raise InputError(f"expected a frame rate > 0, got {args.fps:g}", "--fps")
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not out.is_dir():
        raise InputError("expected a folder, found a file", f"--out {out}")
    db = load_db(args.db, seed=args.db_seed)
    used: set[str] = set()
    takes = [
        take_from_raw(_name(s.source or f"seq{i}", used), s.frames, args.fps)
        for i, s in enumerate(progress(db.sequences, desc="aus"))
    ]
    rows = []
    for seq, take in zip(db.sequences, takes, strict=True):
        r, _ = take.openface()
        peak = r.max(axis=0)
        rows.append(
            {
                "name": take.name,
                "label": seq.label,
                "frames": take.n_frames,
                "peak": {
                    au_name(a): round(float(v), 2) for a, v in zip(OPENFACE_AU_R, peak, strict=True)
                },
            }
        )
    written: list[str] = []
    if out is not None:
        try:
            written = [str(p) for p in write_exports(out, kinds, takes, args.fps)]
        except OSError as exc:
            raise InputError(f"cannot write the exports: {exc}", f"--out {out}") from None
    summary = {"db": args.db, "sequences": rows, "files": written}
    if args.json:
        print_json(summary)
        return 0
    w = sys.stdout.write
    shown = [au_name(a) for a in OPENFACE_AU_R]
    w(f"{'sequence':<28} {'label':<10} " + " ".join(f"{a[2:]:>4}" for a in shown) + "\n")
    for r in rows:
        w(
            f"{r['name'][:28]:<28} {r['label']:<10} "
            + " ".join(f"{r['peak'][a]:4.1f}" for a in shown)
            + "\n"
        )
    if written:
        w(f"wrote {len(written)} files into {out}\n")
    return 0
