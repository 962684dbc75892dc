"""``crowdface graph build|info|eval``: region motion graphs on the command line.

Graph builds report to ``sim.progress.BuildBar``, a bar on a terminal that stays quiet
when piped; ``run``, ``demo``, ``view`` and ``synth`` hand one down to the builds they
start on a cache miss.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sim.commands.common import print_json
from sim.commands.options import add_db, add_db_seed, add_seed
from sim.errors import CrowdfaceError, InputError
from sim.progress import BuildBar


def _number(expected: str, ok: Callable[[float], bool]) -> Callable[[str], float]:
    """An argparse ``type`` reading a float that must pass ``ok`` (else: ``expected``)."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not ok(v):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return v

    return parse


_positive = _number("a positive number", lambda v: math.isfinite(v) and v > 0)
_ratio = _number("a compression ratio in (0, 1)", lambda v: 0.0 < v < 1.0)
_non_negative = _number("a number >= 0", lambda v: math.isfinite(v) and v >= 0)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("graph", help="build, inspect and evaluate region motion graphs")
    gsub = p.add_subparsers(dest="graph_command", metavar="ACTION", parser_class=type(p))
    p.set_defaults(func=lambda args: _usage(p))

    b = gsub.add_parser("build", help="build the region graphs of a database into a file")
    add_db(b)
    add_db_seed(b)
    how = b.add_mutually_exclusive_group()
    how.add_argument(
        "--compression",
        type=_ratio,
        metavar="R",
        help="target compression ratio in (0, 1), thresholds searched (default 0.9)",
    )
    how.add_argument(
        "--sample-threshold", type=_positive, metavar="A", help="eq. 1 threshold within a sample"
    )
    b.add_argument(
        "--merge-threshold",
        type=_positive,
        metavar="B",
        help="eq. 1 threshold merging samples (with --sample-threshold)",
    )
    b.add_argument("--lam", type=_non_negative, default=None, help="velocity weight of eq. 1")
    add_seed(b, "the build (its first sample graph)")
    b.add_argument("--out", required=True, type=Path, metavar="FILE", help="graph file (.npz)")
    b.add_argument("--no-cache", action="store_true", help="build even if cached graphs exist")
    b.add_argument("--json", action="store_true", help="print the graph summary as JSON")
    b.set_defaults(func=run_build)

    i = gsub.add_parser("info", help="summarise a graph file")
    i.add_argument("file", type=Path, metavar="FILE")
    i.add_argument("--json", action="store_true", help="print JSON")
    i.set_defaults(func=run_info)

    e = gsub.add_parser("eval", help="the paper's evaluation: synthesis vs the samples")
    add_db(e)
    add_db_seed(e)
    e.add_argument(
        "--compression", type=_ratio, nargs="+", required=True, metavar="R", help="ratios"
    )
    add_seed(e, "the builds and the varied clips")
    e.add_argument("--json", action="store_true", help="print JSON rows")
    e.set_defaults(func=run_eval)


def _usage(p: argparse.ArgumentParser) -> int:
    p.print_help()
    return 2


def run_build(args: argparse.Namespace) -> int:
    from sim.motion.cache import graphs_for
    from sim.motion.graphfile import save_graphs

    if args.compression is not None and args.merge_threshold is not None:
        raise InputError(
            "not allowed with --compression (give R or both thresholds)", "--merge-threshold"
        )
    if (args.sample_threshold is None) != (args.merge_threshold is None):
        missing = "--merge-threshold" if args.merge_threshold is None else "--sample-threshold"
        raise InputError("needed too: give both thresholds or --compression", missing)
    if args.out.is_dir():  # found out before the build, not after it
        raise InputError("expected a graph file name, found a folder", f"--out {args.out}")
    compression = args.compression if args.compression is not None else 0.9
    bar = BuildBar()
    try:
        graphs = graphs_for(
            args.db,
            compression=compression,
            sample_threshold=args.sample_threshold,
            merge_threshold=args.merge_threshold,
            seed=args.seed,
            db_seed=args.db_seed,
            lam=args.lam,  # None: the default
            use_cache=not args.no_cache,
            progress=bar,
        )
    finally:  # a failed or interrupted build leaves no bar behind
        bar.close()
    try:
        save_graphs(graphs, args.out)
    except OSError as exc:  # unwritable place, disk full: an existing file is kept
        raise InputError(f"cannot write the graph file: {exc}", f"--out {args.out}") from None
    info = _info(graphs, args.out)
    if args.json:
        print_json(info)
    else:
        pr = graphs.params
        print(
            f"wrote {args.out}: {len(graphs.regions)} regions, "
            f"{sum(r['nodes'] for r in info['regions'].values())} nodes, compression "
            f"{info['compression']:.4f} (sample threshold {pr.sample_threshold:.4g}, "
            f"merge threshold {pr.merge_threshold:.4g})"
        )
    return 0


def _info(graphs: Any, path: Path) -> dict[str, Any]:
    from sim.motion.graphfile import FORMAT_VERSION

    return {"file": str(path), "format_version": FORMAT_VERSION, **graphs.info()}


def run_info(args: argparse.Namespace) -> int:
    from sim.motion.graphfile import load_graphs

    graphs = load_graphs(args.file)
    info = _info(graphs, args.file)
    if args.json:
        print_json(info)
        return 0
    print(f"{args.file}: {graphs.n_landmarks} landmarks, db {graphs.db_hash[:12]}")
    print(f"{'region':<10} {'nodes':>7} {'edges':>7} {'bytes':>10}  peak nodes")
    for name, r in info["regions"].items():
        peaks = ", ".join(f"{k} {v}" for k, v in r["peak_nodes"].items())
        print(f"{name:<10} {r['nodes']:>7} {r['edges']:>7} {r['bytes']:>10}  {peaks}")
    pr = graphs.params
    target = "" if pr.compression is None else f" (target {pr.compression:g})"
    print(
        f"total bytes {info['bytes']}, node-per-pose bytes {info['baseline_bytes']}, "
        f"compression {info['compression']:.4f}{target}; sample threshold "
        f"{pr.sample_threshold:.4g}, merge threshold {pr.merge_threshold:.4g}, "
        f"lambda {pr.lam:g}, seed {pr.seed}"
    )
    return 0


def run_eval(args: argparse.Namespace) -> int:
    try:
        from sim.motion.evaluate import evaluate
    except ModuleNotFoundError as exc:
        if exc.name != "sim.motion.evaluate":
            raise
        raise CrowdfaceError(
            "graph eval needs sim.motion.evaluate, missing in this build"
        ) from None
    rows = evaluate(
        args.db, list(args.compression), args.seed, db_seed=args.db_seed, progress=BuildBar()
    )
    if args.json:
        print_json(rows)
        return 0
    print(
        f"{'target':>7} {'compression':>11} {'length diff (frames)':>22} "
        f"{'pose diff (px)':>16} {'label acc':>9}"
    )
    for r in rows:
        ld, pd = r["length_diff"], r["pose_diff_px"]
        print(
            f"{r['target']:>7.4g} {r['compression']:>11.4f} "
            f"{ld['mean']:>10.3f} +- {ld['std']:<8.3f} {pd['mean']:>6.3f} +- {pd['std']:<6.3f} "
            f"{r.get('label_accuracy', float('nan')):>9.3f}"
        )
    return 0
