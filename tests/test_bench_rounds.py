"""``crowdface bench --repeat N``: rounds of the benchmarks, each record's median."""

from __future__ import annotations

import json
import statistics
import subprocess
import sys

from sim.bench.core import Record, combine_runs


def crowdface(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sim", *args], capture_output=True, text=True)


def test_rounds_give_each_record_its_median_and_every_value():
    runs = [
        [Record("tick", 3.0, "ms", 16.7, detail={"cpu": 3.0}), Record("n", 1000, "tracks")],
        [Record("tick", 9.0, "ms", 16.7, detail={"cpu": 9.0}), Record("n", 1000, "tracks")],
        [Record("tick", 4.0, "ms", 16.7, detail={"cpu": 4.0}), Record("n", 1000, "tracks")],
    ]
    tick, n = combine_runs(runs)
    assert (tick.name, tick.value, tick.unit, tick.target) == ("tick", 4.0, "ms", 16.7)
    # the detail is the median run's own, not a mix of runs
    assert tick.detail == {"cpu": 4.0, "runs": [3.0, 9.0, 4.0]}
    assert tick.meets_target
    assert (n.name, n.value, n.detail["runs"]) == ("n", 1000, [1000, 1000, 1000])


def test_an_even_number_of_rounds_takes_the_mean_of_the_middle_two():
    runs = [[Record("fps", v, "frames/s", 10.0, "higher")] for v in (8.0, 12.0, 11.0, 30.0)]
    (r,) = combine_runs(runs)
    assert r.value == statistics.median([8.0, 12.0, 11.0, 30.0]) == 11.5
    assert r.better == "higher" and r.meets_target
    assert r.detail["runs"] == [8.0, 12.0, 11.0, 30.0]


def test_a_record_missing_from_a_round_combines_the_rounds_it_is_in():
    runs = [[Record("a", 1.0, "s"), Record("b", 5.0, "s")], [Record("a", 3.0, "s")]]
    a, b = combine_runs(runs)
    assert (a.value, a.detail["runs"]) == (2.0, [1.0, 3.0])
    assert (b.value, b.detail["runs"]) == (5.0, [5.0])


def test_bench_repeat_reports_the_median_of_its_rounds():
    # two benchmarks (each in its own child process), three rounds of each
    only = ("segment_track_s", "build_builtin_s")
    r = crowdface("bench", "--only", *only, "--quick", "--repeat", "3", "--json")
    assert r.returncode == 0, r.stderr
    recs = json.loads(r.stdout)
    assert sorted(rec["name"] for rec in recs) == sorted(only)
    for rec in recs:
        assert len(rec["detail"]["runs"]) == 3
        assert rec["value"] == statistics.median(rec["detail"]["runs"])
    assert r.stderr.count("# round") == 3


def test_bench_repeat_out_of_range_is_one_line_exit_2():
    for bad in ("0", "101", "two"):
        r = crowdface("bench", "--repeat", bad)
        assert r.returncode == 2
        assert "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "--repeat" in r.stderr
