"""The benchmark modules ``crowdface bench`` runs, in order."""

MODULES = (
    "sim.bench.bench_data",
    "sim.bench.bench_segment",
    "sim.bench.bench_csv",
    "sim.bench.bench_graph",
    "sim.bench.bench_synth",
    "sim.bench.bench_mood",
    "sim.bench.bench_crowd",
    "sim.bench.bench_recording",
    "sim.bench.bench_blast",
    "sim.bench.bench_face",
    "sim.bench.bench_render",
    "sim.bench.bench_mindmap",
    "sim.bench.bench_rig",
    "sim.bench.bench_bake",
    "sim.bench.bench_demo",
)

#: ``crowdface bench --peers``: the peer frameworks (slow, Mesa optional); not in a plain run.
PEERS = ("sim.bench.bench_peers",)
