"""Motion graph benchmarks: build time of all five region graphs, graph size.

``build_builtin_s`` / ``build_ckplus_s`` time ``build_graphs`` on the prepared
database (loading and preparation excluded; ``prepare_ckplus_s`` times that) with the
thresholds that give 90% compression (found once through the graph cache, not timed).
``graph_search_builtin_s`` times the threshold search for 0.9 on ``builtin`` (a handful
of builds). ``graph_bytes_ratio`` is graph bytes (the ``sim.motion.graph`` layout) over
the loaded database's landmark bytes.
"""

from __future__ import annotations

from sim.bench.core import Bench, Record, median_time


def _setup(spec: str):
    from sim.data.prepare import prepare
    from sim.data.spec import load_db
    from sim.motion.cache import cached_build
    from sim.motion.graph import BuildParams

    raw = load_db(spec)
    db = prepare(raw)
    graphs = cached_build(db, BuildParams(compression=0.9))
    return raw, db, graphs


def _build_record(name: str, spec: str, target: float, quick: bool, repeat: int) -> list[Record]:
    from dataclasses import replace

    from sim.motion.build import build_graphs

    raw, db, graphs = _setup(spec)
    params = replace(graphs.params, compression=None)
    t, times = median_time(lambda: build_graphs(db, params), repeat=repeat, warmup=1)
    g = build_graphs(db, params)
    detail = {
        "spec": spec,
        "frames": db.n_frames,
        "sequences": len(db),
        "nodes": {k: r.n_nodes for k, r in g.regions.items()},
        "compression": round(g.compression(), 4),
        "sample_threshold": round(params.sample_threshold, 4),
        "runs": [round(x, 4) for x in times],
        "quick": quick,
    }
    recs = [Record(name, t, "s", target, "lower", detail)]
    if spec == "builtin":
        recs.append(
            Record(
                "graph_bytes_ratio",
                g.nbytes() / raw.nbytes(),
                "ratio",
                None,
                "lower",
                {
                    "graph_bytes": g.nbytes(),
                    "db_bytes": raw.nbytes(),
                    "prepared_db_bytes": db.nbytes(),
                    "node_per_pose_bytes": g.baseline_nbytes(),
                    "compression": round(g.compression(), 4),
                },
            )
        )
    return recs


def bench_builtin(quick: bool) -> list[Record]:
    return _build_record("build_builtin_s", "builtin", 1.0, quick, 3 if quick else 7)


def bench_ckplus(quick: bool) -> list[Record]:
    return _build_record("build_ckplus_s", "builtin:ckplus", 10.0, quick, 1 if quick else 3)


def bench_search(quick: bool) -> list[Record]:
    from sim.motion.build import build_graphs
    from sim.motion.graph import BuildParams

    _, db, _ = _setup("builtin")
    result = {}

    def run():
        result["g"] = build_graphs(db, BuildParams(compression=0.9))

    t, times = median_time(run, repeat=1 if quick else 3, warmup=0 if quick else 1)
    g = result["g"]
    return [
        Record(
            "graph_search_builtin_s",
            t,
            "s",
            None,
            "lower",
            {
                "compression": round(g.compression(), 4),
                "builds": g.meta.get("search_evals"),
                "runs": [round(x, 4) for x in times],
            },
        )
    ]


BENCHMARKS: list[Bench] = [
    Bench(("build_builtin_s", "graph_bytes_ratio"), bench_builtin),
    Bench(("build_ckplus_s",), bench_ckplus),
    Bench(("graph_search_builtin_s",), bench_search),
]
