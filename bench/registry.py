"""The benchmark modules ``crowdface bench`` runs, in order."""

MODULES = (
    "bench.bench_data",
    "bench.bench_graph",
    "bench.bench_synth",
    "bench.bench_mood",
    "bench.bench_crowd",
    "bench.bench_face",
    "bench.bench_render",
)
