"""``crowdface bench [--quick] [--only NAME ...] [--repeat N] [--json]``: run the
benchmarks."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import subprocess
import sys

from sim.bench.core import Bench, Record, combine_runs
from sim.commands.common import print_json
from sim.errors import InputError

#: Most rounds ``--repeat`` takes (a 100k tick round is about ten seconds).
MAX_REPEAT = 100


def repeat_arg(text: str) -> int:
    """argparse ``type`` of ``--repeat``: rounds, 1 to ``MAX_REPEAT``."""
    try:
        v = int(text)
    except ValueError:
        v = 0
    if not 1 <= v <= MAX_REPEAT:
        raise argparse.ArgumentTypeError(f"expected rounds from 1 to {MAX_REPEAT}, got {text!r}")
    return v


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run the speed and memory benchmarks, print a table")
    p.add_argument("--quick", action="store_true", help="fewer repeats and smaller inputs")
    p.add_argument("--only", nargs="+", metavar="NAME", help="record names to run")
    p.add_argument(
        "--repeat",
        type=repeat_arg,
        default=1,
        metavar="N",
        help="run every benchmark N times, in rounds, and report each record's median "
        "(detail.runs: every round's value); default 1",
    )
    p.add_argument("--json", action="store_true", help="print records as JSON")
    p.add_argument(
        "--peers",
        action="store_true",
        help="only the peer benchmark: the same mood + contagion model in Mesa and esper",
    )
    p.set_defaults(func=run)


_ONE_THREAD = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
_CHILD = "CROWDFACE_BENCH_CHILD"


def _pin_one_core() -> None:
    # Targets are "on one core": keep BLAS and friends from spreading out.
    if hasattr(os, "sched_setaffinity"):
        cpus = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpus[0]})


def _rerun_single_threaded(argv: list[str]) -> tuple[int, str]:
    """BLAS sizes its thread pool when numpy is imported, so thread limits must be set
    before that: run benchmarks in a child process started with them. Returns its exit
    code and its stdout (its stderr passes through)."""
    env = dict(os.environ, **{k: "1" for k in _ONE_THREAD}, **{_CHILD: "1"})
    cmd = [sys.executable, "-m", "sim", "bench", *argv]
    done = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, text=True)
    return done.returncode, done.stdout


def run(args: argparse.Namespace) -> int:
    if os.environ.get(_CHILD) == "1":
        return _run_here(args)
    # Each benchmark (one ``Bench``: a group of records) runs in a fresh child process:
    # in one process a record read slower after others had run (the 100k tick 21.9 ms
    # after the synthesis benchmarks, 18.2-19.1 ms on its own), so a record must not
    # depend on which ran before it.
    groups = [tuple(n for n in b.names if not args.only or n in args.only) for b in _select(args)]
    stream = args.repeat == 1 and not args.json
    rounds = []
    for i in range(args.repeat):
        if args.repeat > 1:
            print(f"# round {i + 1} of {args.repeat}", file=sys.stderr, flush=True)
        records = []
        for names in groups:
            argv = (["--quick"] if args.quick else []) + ["--only", *names]
            code, out = _rerun_single_threaded(argv)
            if code != 0:
                return code
            got = [Record(**d) for d in json.loads(out)]
            records += got
            if stream:
                for r in got:
                    _print_row(r)
        rounds.append(records)
    records = rounds[0] if args.repeat == 1 else combine_runs(rounds)
    if args.json:
        print_json([r.as_dict() for r in records])
    else:
        if not stream:
            for r in records:
                _print_row(r)
        _print_footer(args, args.repeat)
    return 0


def _select(args: argparse.Namespace) -> list[Bench]:
    """The benchmarks a command line asks for (``InputError`` for an unknown name)."""
    from sim.bench.registry import MODULES, PEERS

    # a plain run leaves out the slow peer benchmark; --only may name its records
    modules = PEERS if args.peers else (MODULES + PEERS if args.only else MODULES)
    benches = [b for m in modules for b in importlib.import_module(m).BENCHMARKS]
    known = {n for b in benches for n in b.names}
    if args.only:
        unknown = sorted(set(args.only) - known)
        if unknown:
            raise InputError(
                f"unknown benchmark {', '.join(unknown)} (known: {', '.join(sorted(known))})",
                "--only",
            )
        benches = [b for b in benches if set(b.names) & set(args.only)]
    return benches


def _run_here(args: argparse.Namespace) -> int:
    """In the child: run the benchmarks asked for once, pinned to one core, and print
    their records as JSON for the parent (which prints the table)."""
    benches = _select(args)
    _pin_one_core()
    records = [r for b in benches for r in b.fn(args.quick) if not args.only or r.name in args.only]
    print_json([r.as_dict() for r in records])
    return 0


def _print_footer(args: argparse.Namespace, rounds: int) -> None:
    print(
        f"# {platform.python_implementation()} {platform.python_version()}, "
        f"{platform.machine()}, one core, quick={args.quick}, rounds={rounds}",
        file=sys.stderr,
    )


def _print_row(r) -> None:
    target = "" if r.target is None else f"{'<=' if r.better == 'lower' else '>='} {r.target:g}"
    mark = {True: "ok", False: "MISS", None: ""}[r.meets_target]
    print(f"{r.name:<24} {r.value:>12.4g} {r.unit:<10} {target:<12} {mark}", flush=True)
