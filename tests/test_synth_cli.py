"""``crowdface synth`` through a subprocess."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    return {**os.environ, "CROWDFACE_CACHE": str(tmp_path_factory.mktemp("cache"))}


@pytest.fixture(scope="module")
def graph_file(tmp_path_factory):
    """The 90% graphs of ``builtin`` as a file (subprocesses then skip the database)."""
    from sim.data.builtin import generate
    from sim.data.prepare import prepare
    from sim.motion.build import build_graphs
    from sim.motion.graph import BuildParams
    from sim.motion.graphfile import save_graphs

    graphs = build_graphs(prepare(generate("builtin", 0)), BuildParams(compression=0.9))
    return save_graphs(graphs, tmp_path_factory.mktemp("graphs") / "builtin.npz")


def crowdface(env, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sim", *args], capture_output=True, text=True, env=env
    )


def test_csv_out_loads_back_through_the_openface_loader(env, tmp_path):
    from sim.data.spec import load_db

    out = tmp_path / "smile.csv"
    r = crowdface(
        env,
        "synth",
        "--db",
        "builtin",
        "--to",
        "happiness",
        "--seed",
        "3",
        "--out",
        str(out),
        "--json",
    )
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["label"] == "happiness" and summary["kind"] == "neutral-to-peak"
    db = load_db(f"openface:{out}=happiness")
    assert db.sequences[0].frames.shape == (summary["frames"], 68, 2)


def test_peak_to_peak_npz_without_variation(env, tmp_path, graph_file):
    from sim.export import read_clip_npz
    from sim.motion.graphfile import load_graphs
    from sim.motion.synth import Synthesizer

    out = tmp_path / "p.npz"
    r = crowdface(
        env,
        "synth",
        "--graphs",
        str(graph_file),
        "--from",
        "fear",
        "--to",
        "surprise",
        "--no-variation",
        "--seed",
        "5",
        "--out",
        str(out),
    )
    assert r.returncode == 0, r.stderr
    clip = read_clip_npz(out)
    synth = Synthesizer(load_graphs(graph_file))
    fear = synth.clip("fear", None, variation=False)
    want = synth.clip("surprise", None, start=fear.end_nodes, variation=False)
    assert clip.kind == "peak-to-peak" and clip.label == "surprise"
    np.testing.assert_array_equal(clip.frames, want.frames)


@pytest.mark.parametrize(
    ("args", "message"),
    [  # one broken value for every flag
        (("--to", "joy"), "--to: unknown label 'joy'"),
        (("--from", "joy", "--to", "anger"), "--from: unknown label 'joy'"),
        (("--to", "neutral"), "nothing to synthesise"),
        (("--start", "mouth", "--to", "anger"), "--start: expected REGION=NODE, got 'mouth'"),
        (("--start", "lips=3", "--to", "anger"), "--start: unknown region(s) 'lips'"),
        (("--start", "mouth=99999", "--to", "anger"), "--start: unknown node 99999 in region"),
        (("--start", "mouth=1", "--from", "fear", "--to", "anger"), "not both"),
        (("--to", "anger", "--graphs", "/nonexistent/g.npz"), "no such graph file"),
        (("--to", "anger", "--db", "nosuch"), "unknown database SPEC 'nosuch'"),
        (("--to", "anger", "--db", "builtin", "--compression", "1.5"), "--compression: expected"),
        (("--to", "anger", "--compression", "0.8"), "--compression: not allowed with --graphs"),
        (("--to", "anger", "--seed", "-1"), "--seed: expected a non-negative integer"),
        (("--to", "anger", "--fps", "0"), "--fps: expected a positive number"),
        (("--to", "anger", "--out", "x.txt"), "unknown output format"),
        (("--to", "anger", "--out", "{tmp}/d.csv"), "is a folder"),
        (("--to", "anger", "--out", "/proc/no/c.csv"), "cannot write the clip"),
    ],
)
def test_bad_input_is_one_line_exit_2(env, tmp_path, graph_file, args, message):
    keep = tmp_path / "c.csv"
    keep.write_text("kept")
    (tmp_path / "d.csv").mkdir()
    args = tuple(a.replace("{tmp}", str(tmp_path)) for a in args)
    if "--graphs" not in args and "--db" not in args:
        args = (*args, "--graphs", str(graph_file))
    if "--out" not in args:
        args = (*args, "--out", str(keep))
    r = crowdface(env, "synth", *args)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert message in r.stderr
    assert keep.read_text() == "kept"  # nothing already written is lost
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.csv", "d.csv"]  # no temp files


@pytest.fixture(scope="module")
def reduced_graph_file(tmp_path_factory):
    """A graph file of a 51-landmark database (jaw line dropped)."""
    from sim.data.builtin import generate
    from sim.data.prepare import prepare
    from sim.motion.build import build_graphs
    from sim.motion.graph import BuildParams
    from sim.motion.graphfile import save_graphs

    db = generate("builtin", 0)
    db.sequences = db.sequences[:14]
    prepared = prepare(db, reduce=list(range(17, 68)))
    graphs = build_graphs(
        prepared,
        BuildParams(sample_threshold=5.0, merge_threshold=5.0),
        regions=prepared.meta["regions"],
    )
    return save_graphs(graphs, tmp_path_factory.mktemp("g") / "reduced.npz")


def test_graph_file_for_another_landmark_count_is_exit_2(env, tmp_path, reduced_graph_file):
    r = crowdface(
        env,
        "synth",
        "--graphs",
        str(reduced_graph_file),
        "--to",
        "happiness",
        "--out",
        str(tmp_path / "c.csv"),
    )
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "graphs are for 51 landmarks" in r.stderr and "reduced.npz" in r.stderr


def test_label_no_peak_carries_is_exit_2(env, tmp_path):
    from sim.data.builtin import generate
    from sim.data.prepare import prepare
    from sim.motion.build import build_graphs
    from sim.motion.graph import BuildParams
    from sim.motion.graphfile import save_graphs

    db = generate("builtin", 0)
    db.sequences = [s for s in db.sequences if s.label != "contempt"]
    graphs = build_graphs(prepare(db), BuildParams(sample_threshold=5.0, merge_threshold=5.0))
    path = save_graphs(graphs, tmp_path / "no_contempt.npz")
    r = crowdface(
        env, "synth", "--graphs", str(path), "--to", "contempt", "--out", str(tmp_path / "c.csv")
    )
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "no peak node of label 'contempt'" in r.stderr


@pytest.mark.gl
def test_png_contact_sheet(env, tmp_path, graph_file):
    out = tmp_path / "sheet.png"
    r = crowdface(env, "synth", "--graphs", str(graph_file), "--to", "surprise", "--out", str(out))
    if r.returncode == 2 and "EGL" in r.stderr:
        pytest.skip(f"no offscreen GL here: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.gl
def test_contact_sheet_of_all_emotions(env, tmp_path, graph_file):
    """--to all: eight cells (neutral + seven peaks), each a different face and tint."""
    from sim.viewer.png import read_png

    out = tmp_path / "all.png"
    r = crowdface(env, "synth", "--graphs", str(graph_file), "--to", "all", "--out", str(out))
    if r.returncode == 2 and "EGL" in r.stderr:
        pytest.skip(f"no offscreen GL here: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr
    img = read_png(out)
    assert img.shape[:2] == (600, 1200)
    cells = [img[y : y + 300, x : x + 300, :3] for y in (0, 300) for x in range(0, 1200, 300)]
    tints = {tuple(np.median(c[c.max(-1) > 120], axis=0).astype(int) // 16) for c in cells}
    assert len(tints) == 8  # one colour per label
    r = crowdface(env, "synth", "--graphs", str(graph_file), "--to", "all", "--out", "a.csv")
    assert r.returncode == 2 and "--out: --to all writes a contact sheet" in r.stderr
