"""``crowdface synth``: one synthesised clip from the region graphs, to a file."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from sim.commands.common import print_json
from sim.commands.graph import _positive, _ratio  # the CLI's one argparse number type
from sim.commands.options import add_db_seed, add_seed
from sim.data.spec import SPEC_HELP
from sim.errors import DatabaseError, GraphFileError, InputError, SynthesisError
from sim.progress import BuildBar

if TYPE_CHECKING:
    from sim.motion.graph import MotionGraphs

SUFFIXES = (".csv", ".npz", ".json", ".png")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "synth",
        help="synthesise one expression clip (neutral-to-peak, peak-to-peak, to neutral)",
        description="Walk the region motion graphs from one expression to another and "
        "write the clip as OpenFace-style CSV, npz, JSON or a PNG contact sheet.",
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--db", metavar="SPEC", help=f"database to build graphs of ({SPEC_HELP}); default builtin"
    )
    src.add_argument(
        "--graphs", type=Path, metavar="FILE", help="graph file (crowdface graph build)"
    )
    p.add_argument(
        "--compression",
        type=_ratio,
        help="target compression of graphs built from --db (default 0.9)",
    )
    p.add_argument(
        "--from",
        dest="from_label",
        default="neutral",
        metavar="LABEL",
        help="start expression: neutral (the source node) or a label's peak",
    )
    p.add_argument(
        "--start",
        metavar="REGION=NODE[,..]",
        help="start at these graph nodes instead (unlisted regions: the source)",
    )
    p.add_argument(
        "--to",
        dest="to_label",
        required=True,
        metavar="LABEL",
        help="target expression (neutral = return to neutral)",
    )
    add_db_seed(p)
    add_seed(p, "the clip's variation")
    p.add_argument("--no-variation", action="store_true", help="the deterministic base clip")
    p.add_argument("--fps", type=_positive, default=30.0, help="frame rate (default 30)")
    p.add_argument(
        "--out",
        required=True,
        type=Path,
        metavar="FILE",
        help="output: .csv (OpenFace-style), .npz, .json, .png, or for rigs .openface.csv "
        "(complete OpenFace 2), .livelink.csv, .glb, .aus.npz",
    )
    p.add_argument("--json", action="store_true", help="print a summary as JSON")
    p.set_defaults(func=run)


def _parse_start(text: str) -> dict[str, int]:
    out: dict[str, int] = {}
    for part in text.split(","):
        name, eq, node = part.partition("=")
        try:
            if not eq:
                raise ValueError
            out[name.strip()] = int(node)
        except ValueError:
            raise InputError(f"expected REGION=NODE, got {part.strip()!r}", "--start") from None
    return out


@contextmanager
def _flags(label_flag: str) -> Iterator[None]:
    """Locate a synthesiser error about ``start`` or ``label`` at its flag."""
    try:
        yield
    except SynthesisError as exc:
        flag = {"start": "--start", "label": label_flag}.get(exc.param or "")
        if exc.where is not None or flag is None:
            raise
        raise exc.at_flag(flag) from None


def load_graphs_arg(args: argparse.Namespace) -> MotionGraphs:
    """The graphs of ``--graphs FILE`` or ``--db SPEC`` (built or cached)."""
    if args.graphs is not None:
        from sim.motion.graphfile import load_graphs

        if args.compression is not None:  # a graph file has its own compression
            raise InputError(
                "not allowed with --graphs (the file's graphs are used)", "--compression"
            )

        graphs = load_graphs(args.graphs)
        where = str(args.graphs)
    else:
        from sim.motion.cache import graphs_for

        spec = args.db or "builtin"
        compression = 0.9 if args.compression is None else args.compression
        try:
            graphs = graphs_for(
                spec, compression=compression, db_seed=args.db_seed, progress=BuildBar()
            )
        except DatabaseError as exc:
            if exc.where is not None:  # already names its file
                raise
            raise DatabaseError(exc.message, "--db") from None
        where = spec
    from sim.data.sequence import N_LANDMARKS  # the exporters and viewers speak iBUG 68

    if graphs.n_landmarks != N_LANDMARKS:
        raise GraphFileError(
            f"graphs are for {graphs.n_landmarks} landmarks; synth writes the "
            f"{N_LANDMARKS}-point iBUG layout",
            where,
        )
    return graphs


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from sim.data.labels import NEUTRAL, normalise_label
    from sim.export import write_clip
    from sim.motion.synth import Synthesizer
    from sim.rig.exports import FILE_SUFFIXES, kind_of_file

    suffix = args.out.suffix.lower()
    rig_kind = kind_of_file(args.out)
    if suffix not in SUFFIXES and rig_kind is None:
        known = ", ".join([*SUFFIXES, *FILE_SUFFIXES])
        raise InputError(
            f"unknown output format {suffix or '(none)'!r} (expected {known})", "--out"
        )
    if args.out.is_dir():  # found out before the synthesis, not after it
        raise InputError("is a folder; expected a file name", f"--out {args.out}")
    labels = {}
    for flag, text in (("--from", args.from_label), ("--to", args.to_label)):
        labels[flag] = normalise_label(text)
        if labels[flag] is None:
            raise SynthesisError(f"unknown label {text!r}", flag)
    start = _parse_start(args.start) if args.start else None
    if start is not None and labels["--from"] != NEUTRAL:
        raise InputError("give --from LABEL or --start NODES, not both", "--start")
    if start is None and labels["--from"] == labels["--to"] == NEUTRAL:
        raise SynthesisError("--from neutral --to neutral: nothing to synthesise", "--to")
    graphs = load_graphs_arg(args)
    synth = Synthesizer(graphs, fps=args.fps)
    rng = np.random.default_rng(args.seed)
    variation = not args.no_variation
    if labels["--from"] != NEUTRAL:
        with _flags("--from"):
            start = synth.clip(labels["--from"], rng, variation=variation).end_nodes
    with _flags("--to"):
        if labels["--to"] == NEUTRAL:
            clip = synth.to_neutral(start, rng, variation=variation)
        else:
            clip = synth.clip(labels["--to"], rng, start=start, variation=variation)
    try:
        if rig_kind is not None:
            from sim.rig.exports import write_file
            from sim.rig.take import takes_from_aligned

            times = np.arange(clip.n_frames) / clip.fps
            take = takes_from_aligned([clip.label], clip.frames[:, None], synth.neutral, times)
            write_file(args.out, rig_kind, take, clip.fps)
        elif suffix == ".png":
            from sim.viewer.offscreen import render_contact_sheet  # lazy: GL only here

            render_contact_sheet(clip.frames, args.out, label=clip.label, fps=clip.fps)
        else:
            write_clip(args.out, clip)
    except OSError as exc:  # unwritable place, disk full: an existing file is kept
        raise InputError(f"cannot write the clip: {exc}", f"--out {args.out}") from None
    summary = {
        "out": str(args.out),
        "label": clip.label,
        "kind": clip.kind,
        "frames": clip.n_frames,
        "fps": clip.fps,
        "end_nodes": clip.end_nodes,
    }
    if args.json:
        print_json(summary)
    else:
        print(f"{args.out}: {clip.kind} {clip.label}, {clip.n_frames} frames at {clip.fps:g} fps")
    return 0
