"""The benchmark modules ``crowdface bench`` runs, in order."""

MODULES = (
    "bench.bench_data",
    "bench.bench_graph",
    "bench.bench_synth",
    "bench.bench_mood",
    "bench.bench_crowd",
    "bench.bench_render",
    "bench.bench_demo",
)

#: ``crowdface bench --peers``: the peer frameworks (slow, Mesa optional); not in a plain run.
PEERS = ("bench.bench_peers",)
