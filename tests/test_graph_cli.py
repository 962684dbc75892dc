"""`crowdface graph build|info|eval` through a subprocess, as a user runs them."""

from __future__ import annotations

import fcntl
import json
import os
import pty
import re
import select
import struct
import subprocess
import sys
import termios
import time

import numpy as np
import pytest


@pytest.fixture()
def env(tmp_path):
    return {**os.environ, "CROWDFACE_CACHE": str(tmp_path / "cache")}


def crowdface(env, *args):
    return subprocess.run(
        [sys.executable, "-m", "sim", *map(str, args)], capture_output=True, text=True, env=env
    )


def one_line_error(r, *words):
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    for w in words:
        assert w in lines[0], lines[0]


def on_terminal(env, *args, timeout=120):
    """Run ``crowdface ARGS`` with stderr on a pseudo-terminal (100 columns), stdout
    piped; returns (exit code, stdout, everything written to the terminal)."""
    terminal, child_end = pty.openpty()
    fcntl.ioctl(child_end, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim", *map(str, args)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=child_end,
    )
    os.close(child_end)
    seen = b""
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if select.select([terminal], [], [], 0.5)[0]:
                try:
                    chunk = os.read(terminal, 4096)
                except OSError:  # the child closed the terminal: it ended
                    break
                if not chunk:
                    break
                seen += chunk
            elif proc.poll() is not None:
                break
        out, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
        os.close(terminal)
    return proc.returncode, out.decode(), seen.decode(errors="replace")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    env = {**os.environ, "CROWDFACE_CACHE": str(tmp / "cache")}
    out = tmp / "g.npz"
    r = crowdface(env, "graph", "build", "--db", "builtin", "--compression", "0.9", "--out", out)
    assert r.returncode == 0, r.stderr
    return out, r, env


def test_build_compression_and_info_json(built):
    out, r, env = built
    assert r.stderr == ""  # piped: no progress bar, nothing else either
    assert str(out) in r.stdout
    assert abs(float(re.search(r"compression (\S+) ", r.stdout).group(1)) - 0.9) <= 0.01
    info = crowdface(env, "graph", "info", out, "--json")
    assert info.returncode == 0, info.stderr
    d = json.loads(info.stdout)
    assert abs(d["compression"] - 0.9) <= 0.01
    assert set(d["regions"]) == {"eyebrows", "eyes", "nose", "mouth", "jaw"}
    for region in d["regions"].values():
        assert {"nodes", "edges", "peak_nodes", "bytes"} <= set(region)
        assert region["nodes"] > 1 and region["edges"] > 0 and region["bytes"] > 0
        assert set(region["peak_nodes"]) >= {"happiness", "sadness", "surprise", "anger"}
    assert d["bytes"] == sum(r["bytes"] for r in d["regions"].values())


def test_info_table(built):
    out, _, env = built
    r = crowdface(env, "graph", "info", out)
    assert r.returncode == 0, r.stderr
    assert "mouth" in r.stdout and "(target 0.9)" in r.stdout
    assert abs(float(re.search(r"compression (\S+) ", r.stdout).group(1)) - 0.9) <= 0.01


def test_second_build_uses_the_cache(built, tmp_path):
    out, _, env = built
    (files,) = [list((out.parent / "cache" / "graphs").glob("*.npz"))]
    assert len(files) == 1
    mtime = files[0].stat().st_mtime_ns
    out2 = tmp_path / "again.npz"
    r = crowdface(env, "graph", "build", "--db", "builtin", "--compression", "0.9", "--out", out2)
    assert r.returncode == 0, r.stderr
    assert files[0].stat().st_mtime_ns == mtime
    with np.load(out, allow_pickle=False) as a, np.load(out2, allow_pickle=False) as b:
        np.testing.assert_array_equal(a["r3_disp"], b["r3_disp"])


def test_build_with_thresholds_json(env, tmp_path):
    out = tmp_path / "t.npz"
    r = crowdface(
        env, "graph", "build", "--sample-threshold", "3", "--merge-threshold", "4",
        "--seed", "1", "--out", out, "--json", "--no-cache",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    d = json.loads(r.stdout)
    assert d["params"]["sample_threshold"] == 3.0 and d["params"]["merge_threshold"] == 4.0
    assert d["params"]["seed"] == 1 and d["params"]["compression"] is None
    assert not (tmp_path / "cache").exists()


def test_build_shows_progress_on_a_terminal(env, tmp_path):
    out = tmp_path / "g.npz"
    rc, stdout, seen = on_terminal(
        env, "graph", "build", "--sample-threshold", "3", "--merge-threshold", "4",
        "--out", out, "--no-cache",
    )  # fmt: skip
    assert rc == 0, seen[-500:]
    assert stdout.startswith(f"wrote {out}")  # stdout stays clean: the bar is on stderr
    assert "graph build:" in seen and "preparing builtin" in seen, seen[-500:]
    assert re.search(r"graph build: +\d+%\|.*\| 3/5 .*mouth", seen), seen[-500:]  # a bar
    assert out.is_file()


def test_synth_cache_miss_shows_the_build_bar(env, tmp_path):
    # synth (like run and demo) builds through sim.motion.cache.graphs_for without a
    # reporter of its own: the default the command line installs shows the build.
    clip = tmp_path / "clip.json"
    rc, _, seen = on_terminal(env, "synth", "--to", "happiness", "--out", clip)
    assert rc == 0, seen[-500:]
    assert "graph build:" in seen and "build 1 (target 0.9" in seen, seen[-500:]
    assert clip.is_file()


class Recorder:
    def __init__(self):
        self.calls = []

    def __call__(self, done, total, note):
        self.calls.append((done, total, note))


def test_a_threshold_search_reports_its_progress():
    from sim.motion.cache import graphs_for

    rec = Recorder()
    g = graphs_for("builtin", compression=0.9, use_cache=False, progress=rec)
    evals = g.meta["search_evals"]
    done = [c[0] for c in rec.calls]
    assert done == sorted(done) and done[0] == 0 and len(done) == 2 + 5 * evals
    assert rec.calls[0] == (0, None, "preparing builtin")
    assert rec.calls[1] == (0, None, "build 1 (target 0.9): eyebrows")
    assert all(total is None for _, total, _ in rec.calls[:-1])  # a search has no total
    assert rec.calls[-2][2].startswith(f"build {evals} (target 0.9, last ")
    assert rec.calls[-1] == (5 * evals, 5 * evals, f"compression {g.compression():.4f}")


def test_graphs_for_reports_to_the_reporter_it_is_given(tmp_path, monkeypatch):
    from sim.motion import cache
    from sim.motion.cache import graphs_for

    monkeypatch.setenv("CROWDFACE_CACHE", str(tmp_path))
    rec = Recorder()
    graphs_for("builtin", sample_threshold=3.0, merge_threshold=4.0, progress=rec)
    regions = ["eyebrows", "eyes", "nose", "mouth", "jaw"]
    assert rec.calls == [
        (0, None, "preparing builtin"),
        *[(k, 5, name) for k, name in enumerate(regions)],
        (5, 5, "built"),
    ]
    rec.calls.clear()
    graphs_for("builtin", sample_threshold=3.0, merge_threshold=4.0)  # none given: silent
    assert rec.calls == []
    graphs_for("builtin", sample_threshold=3.0, merge_threshold=4.0, progress=rec)  # a hit
    assert rec.calls == [(0, None, "preparing builtin"), (0, 0, "cached")]
    assert not hasattr(cache, "set_default_progress")  # no process-wide reporter


def test_a_failed_build_ends_its_report():
    from sim.errors import DatabaseError
    from sim.motion.cache import graphs_for

    rec = Recorder()
    with pytest.raises(DatabaseError, match="nonsense"):
        graphs_for("nonsense:thing", use_cache=False, progress=rec)
    assert rec.calls == [(0, None, "preparing nonsense:thing"), (0, 0, "stopped")]


def test_a_failed_run_on_a_terminal_clears_the_bar_first(env, tmp_path):
    # crowdface synth --db with a bad SPEC fails after the bar is up (in graphs_for).
    rc, _, seen = on_terminal(env, "synth", "--db", "nonsense:x", "--to", "happiness",
                              "--out", tmp_path / "c.json")  # fmt: skip
    assert rc == 2, seen
    assert "preparing nonsense:x" in seen
    last = seen.replace("\r\n", "\n").split("\n")[-2].split("\r")[-1]
    assert last.startswith("crowdface: error:") and "nonsense" in last, repr(seen[-300:])


@pytest.mark.parametrize(
    "args, words",
    [
        (["--compression", "1.5"], ["--compression", "(0, 1)", "1.5"]),
        (["--compression", "0"], ["--compression", "(0, 1)"]),
        (["--compression", "abc"], ["--compression", "(0, 1)"]),
        (
            ["--sample-threshold", "-1", "--merge-threshold", "1"],
            ["--sample-threshold", "positive"],
        ),
        (["--sample-threshold", "1", "--merge-threshold", "0"], ["--merge-threshold", "positive"]),
        (["--sample-threshold", "1"], ["--merge-threshold", "both thresholds"]),
        (["--merge-threshold", "1"], ["--sample-threshold", "both thresholds"]),
        (["--compression", "0.5", "--merge-threshold", "1"], ["--merge-threshold"]),
        (["--compression", "0.5", "--sample-threshold", "1"], ["not allowed"]),
        (["--db", "nonsense:thing"], ["nonsense"]),
        (["--seed", "-1"], ["--seed", "non-negative integer", "-1"]),
        (["--seed", "x"], ["--seed", "non-negative integer"]),
        (["--lam", "-0.5"], ["--lam", ">= 0"]),
    ],
)
def test_build_bad_input(env, tmp_path, args, words):
    out = tmp_path / "x.npz"
    one_line_error(crowdface(env, "graph", "build", *args, "--out", out), *words)
    assert not out.exists()


def test_build_out_that_cannot_be_written(env, tmp_path, built):
    _, _, cached_env = built
    folder = tmp_path / "graphs"
    folder.mkdir()
    (folder / "keep.txt").write_text("mine")
    one_line_error(crowdface(env, "graph", "build", "--out", folder), "--out", "folder")
    assert [p.name for p in folder.iterdir()] == ["keep.txt"]
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = crowdface(cached_env, "graph", "build", "--out", blocker / "g.npz")  # a cache hit
    one_line_error(r, "--out", "cannot write the graph file")
    assert blocker.read_text() == "x"


def test_build_from_a_database_of_another_layout(env, tmp_path):
    from sim.data.export import export_npz
    from sim.data.sequence import MotionDB, Sequence

    frames = np.random.default_rng(0).uniform(100, 400, (4, 20, 2)).astype(np.float32)
    db = export_npz(MotionDB([Sequence(frames, "fear", "S1", "t")]), tmp_path / "db20.npz")
    r = crowdface(env, "graph", "build", "--db", f"npz:{db}", "--out", tmp_path / "g.npz")
    one_line_error(r, str(db), "needs landmark 26", "has 20 landmarks")


def test_info_bad_files(env, tmp_path, built):
    out, _, _ = built
    one_line_error(crowdface(env, "graph", "info", tmp_path / "nope.npz"), "no such graph file")
    cut = tmp_path / "cut.npz"
    cut.write_bytes(out.read_bytes()[:5000])
    one_line_error(crowdface(env, "graph", "info", cut), "cut.npz")
    txt = tmp_path / "notes.txt"
    txt.write_text("hello\n")
    one_line_error(crowdface(env, "graph", "info", txt), "not an npz graph archive")
    with np.load(out, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["format_version"] = np.array(99)
    np.savez(tmp_path / "new.npz", **arrays)
    one_line_error(crowdface(env, "graph", "info", tmp_path / "new.npz"), "newer")
    arrays["format_version"] = np.array(0)
    np.savez(tmp_path / "old.npz", **arrays)
    one_line_error(crowdface(env, "graph", "info", tmp_path / "old.npz"), "older", "rebuild")
    evil = np.empty(1, dtype=object)
    evil[0] = ("os", "system")
    arrays["format_version"], arrays["meta"] = np.array(1), evil
    np.savez(tmp_path / "evil.npz", **arrays)
    one_line_error(crowdface(env, "graph", "info", tmp_path / "evil.npz"), "pickled")


def test_eval_arguments(env):
    one_line_error(crowdface(env, "graph", "eval", "--compression", "2"), "--compression")
    r = crowdface(env, "graph", "eval", "--help")
    assert r.returncode == 0 and "--compression" in r.stdout and "--seed" in r.stdout


def test_eval_calls_evaluate_and_prints_rows(monkeypatch, capsys):
    # In-process with a stand-in sim.motion.evaluate: this checks the wiring only (the
    # evaluation itself is issue 4's and tested there).
    import types

    from sim.cli import main

    calls = []

    def evaluate(spec, compressions, seed, db_seed=0, progress=None):
        calls.append((spec, compressions, seed, db_seed))
        return [
            {"target": c, "compression": c + 0.001, "length_diff": {"mean": 0.5, "std": 1.0},
             "pose_diff_px": {"mean": 2.0, "std": 1.5}, "label_accuracy": 1.0}
            for c in compressions
        ]  # fmt: skip

    fake = types.ModuleType("sim.motion.evaluate")
    fake.evaluate = evaluate
    monkeypatch.setitem(sys.modules, "sim.motion.evaluate", fake)
    args = ["graph", "eval", "--db", "builtin", "--compression", "0.9", "0.78", "--seed", "3"]
    args += ["--db-seed", "2"]  # the database's seed, apart from the builds' one
    assert main([*args, "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["target"] for r in rows] == [0.9, 0.78]
    assert calls == [("builtin", [0.9, 0.78], 3, 2)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "0.9010" in out and "2.000 +- 1.5" in out and "0.7810" in out
