"""``crowdface db info|export``: summarise a motion database, or write it out.

::

    crowdface db info [--db SPEC] [--db-seed N] [--json]
    crowdface db export [--db SPEC] [--db-seed N] --format ckplus|npz --out DIR [--json]
    crowdface db segment|check ...   (sim.commands.db_recording)
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from sim.commands.common import print_json, progress
from sim.commands.options import add_db, add_db_seed, seed_arg
from sim.errors import InputError

__all__ = ["register", "seed_arg", "summary"]  # seed_arg: the shared one (options.py)

if TYPE_CHECKING:
    from sim.data.sequence import MotionDB

#: Why a sequence or file was skipped -> what to tell the user about it.
_SKIP_NOTES = {
    "unlabelled": "CK+ sequences without an emotion file (CK+ labels 327 of its 593)",
    "unlabelled tracks": "CSV tracks found in a folder with no label",
    "CSV files without landmark columns": "not OpenFace / py-feat tracks",
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("db", help="inspect or export a motion database")
    p.set_defaults(func=lambda args: _no_action(p))
    dbsub = p.add_subparsers(dest="db_command", metavar="ACTION", parser_class=type(p))

    info = dbsub.add_parser("info", help="counts of sequences, subjects, frames and labels")
    _db_args(info)
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    info.set_defaults(func=run_info)

    export = dbsub.add_parser(
        "export", help="write a database as a CK+ folder or a native npz file"
    )
    _db_args(export)
    export.add_argument(
        "--format",
        required=True,
        choices=("ckplus", "npz"),
        help="ckplus: Landmarks/ and Emotion/ folders as CK+ ships them; npz: one native file",
    )
    export.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="output folder (npz: a file name ending in .npz, or a folder for motiondb.npz)",
    )
    export.add_argument("--json", action="store_true", help="print what was written as JSON")
    export.set_defaults(func=run_export)

    from sim.commands import db_recording  # segment, check
    from sim.commands.db_aus import register as register_aus

    db_recording.register(dbsub, _db_args)
    register_aus(dbsub, _db_args)


def _db_args(p: argparse.ArgumentParser) -> None:
    add_db(p)
    add_db_seed(p)


def _no_action(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def _load(args: argparse.Namespace) -> MotionDB:
    from sim.data.spec import load_db

    return load_db(args.db, seed=args.db_seed)


def run_info(args: argparse.Namespace) -> int:
    db = _load(args)
    info = summary(db)
    if args.json:
        print_json(info)
    else:
        print(format_info(info))
    return 0


def summary(db: MotionDB) -> dict[str, Any]:
    """``MotionDB.info()`` plus where it came from and what was left out."""
    info = db.info()
    info["spec"] = db.meta.get("spec", "")
    if "seed" in db.meta:
        info["seed"] = db.meta["seed"]
    info["skipped"] = dict(db.meta.get("skipped", {}))
    for key in ("dropped_rows", "label_sources", "warnings"):
        if db.meta.get(key):
            info[key] = dict(db.meta[key])
    return info


def format_info(info: dict[str, Any]) -> str:
    """A small readable table of ``summary``."""
    length = info["length"]
    lines = [
        f"database   {info['spec']}" + (f" (seed {info['seed']})" if "seed" in info else ""),
        f"sequences  {info['sequences']} from {info['subjects']} subjects",
        f"frames     {info['frames']} ({info['landmarks']} landmarks each)",
        f"length     min {length['min']}, mean {length['mean']:.1f}, max {length['max']} frames",
        "",
        f"{'label':<12}{'sequences':>10}",
    ]
    lines += [f"{label:<12}{n:>10}" for label, n in info["labels"].items()]
    lines.append(f"{'total':<12}{info['sequences']:>10}")
    for why, n in info.get("skipped", {}).items():
        lines.append(
            f"skipped    {n} {why}" + (f" ({_SKIP_NOTES[why]})" if why in _SKIP_NOTES else "")
        )
    dropped = info.get("dropped_rows", {})
    if dropped:
        what = ", ".join(f"{n} {why}" for why, n in dropped.items())
        lines.append(f"dropped    rows: {what}")
    warned = info.get("warnings", {})
    if warned:
        lines.append("warnings   " + ", ".join(f"{n} {kind}" for kind, n in warned.items()))
    sources = info.get("label_sources", {})
    if sources:
        what = ", ".join(f"{n} from {how}" for how, n in sources.items())
        lines.append(f"labels     {what}")
    return "\n".join(lines)


def run_export(args: argparse.Namespace) -> int:
    from sim.data.export import export_db

    db = _load(args)
    try:
        path = export_db(db, args.format, args.out, lambda seqs: progress(seqs, desc="export"))
    except OSError as exc:  # unwritable place, disk full: nothing was replaced
        raise InputError(f"cannot write the export: {exc}", f"--out {args.out}") from None
    result = {
        "path": str(path),
        "format": args.format,
        "spec": db.meta.get("spec", args.db),
        "sequences": len(db),
        "frames": db.n_frames,
    }
    if args.json:
        print_json(result)
    else:
        layout = "CK+ layout" if args.format == "ckplus" else "npz"
        print(f"wrote {len(db)} sequences ({db.n_frames} frames) as {layout} to {path}")
    return 0
