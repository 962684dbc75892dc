"""`crowdface run` / `demo` end to end through the CLI, on the real graphs."""

from __future__ import annotations

import fcntl
import json
import os
import pty
import select
import shutil
import signal
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import numpy as np
import pytest
from fakes import graph_cache

ROOT = Path(__file__).resolve().parents[1]
PLAZA = ROOT / "scenes" / "plaza.yaml"


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    return {**os.environ, "CROWDFACE_CACHE": str(graph_cache(tmp_path_factory))}


def crowdface(env, *args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sim", *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=300,
        **kw,
    )


@pytest.fixture(scope="module")
def plaza_run(env, tmp_path_factory):
    """plaza for 10 s: the gift, the insult, the news and the rumour."""
    out = tmp_path_factory.mktemp("plaza")
    r = crowdface(env, "run", PLAZA, "--seconds", 10, "--out", out, "--json")
    assert r.returncode == 0, r.stderr
    return out, json.loads(r.stdout)


def test_run_writes_tracks_events_and_a_summary(plaza_run):
    out, summary = plaza_run
    tracks = np.load(out / "tracks.npz", allow_pickle=False)
    assert list(tracks.keys()) == [
        "poses",
        "moods",
        "positions",
        "names",
        "emotions",
        "tick_rate",
        "times",
        "crowd",
        "head",
        "head_center",
        "depth",
    ]
    t, n = 300, 205
    assert tracks["poses"].shape == (t, n, 68, 2) and tracks["poses"].dtype == np.float32
    assert tracks["moods"].shape == (t, n, 7) and tracks["positions"].shape == (n, 2)
    assert tracks["names"][0] == "alice" and float(tracks["tick_rate"]) == 30.0
    np.testing.assert_allclose(np.diff(tracks["times"]), 1 / 30)
    assert np.isfinite(tracks["poses"]).all()
    assert summary["characters"] == n and summary["ticks"] == t
    assert summary["stimuli"] > 0 and summary["clips_synthesised"] > 0
    assert {r["name"] for r in summary["rows"]} >= {"alice", "bob", "townsfolk (200)"}
    assert not list(out.glob(".run-*"))  # the temp folder is gone


def test_events_log_every_stimulus_with_moods_and_copies(plaza_run):
    out, _ = plaza_run
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    gift = events[0]
    assert gift["target"] == "bob" and gift["source"] == "alice" and gift["stimulus"] == "gift"
    assert gift["mood_after"]["happiness"] > gift["mood_before"]["happiness"]
    assert gift["action"] is not None
    copied = [e for e in events if e.get("copied_from") == "gus"]
    assert {e["stimulus"] for e in copied} == {"whisper", "rumour"}
    assert len({e["target"] for e in copied if e["stimulus"] == "rumour"}) > 20
    assert all(e["how"] == "copied" and e["target"].startswith("townsfolk") for e in copied)


def test_same_seed_byte_identical_other_seed_differs(env, tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for out, seed in ((a, None), (b, None), (c, 8)):
        extra = () if seed is None else ("--seed", seed)
        r = crowdface(env, "run", PLAZA, "--seconds", 1.2, "--out", out, *extra)
        assert r.returncode == 0, r.stderr
    assert (a / "tracks.npz").read_bytes() == (b / "tracks.npz").read_bytes()
    assert (a / "events.jsonl").read_bytes() == (b / "events.jsonl").read_bytes()
    assert (a / "tracks.npz").read_bytes() != (c / "tracks.npz").read_bytes()


def scene_copy(tmp_path: Path, old: str, new: str) -> Path:
    shutil.copytree(ROOT / "scenes" / "mindmaps", tmp_path / "mindmaps", dirs_exist_ok=True)
    text = PLAZA.read_text()
    assert old in text, old
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace(old, new, 1))
    return path


BAD = [
    ("stimulus: gift, from: alice", "stimulus: gfit, from: alice", r"stimulus 'gfit' is not in"),
    ("mindmap: guard", "mindmap: gaurd", r"unknown mind map 'gaurd' \(known: "),
    ("{at: 4s,", "{at: -4s,", r"is in the past"),
    ("radius: 1.6,", "radius: -1.6,", r"radius: expected a number >= 0"),
    ("count: 200", "count: 0", r"count: expected an integer >= 1, got 0"),
    ("count: 200", "count: -1", r"count: expected an integer >= 1, got -1"),
    ("mindmaps/child.yaml", "mindmaps/chlid.yaml", r"include: file not found"),
]


@pytest.mark.parametrize(("old", "new", "message"), BAD)
def test_bad_scene_one_line_exit_2_previous_output_kept(env, tmp_path, old, new, message):
    out = tmp_path / "out"
    out.mkdir()
    (out / "tracks.npz").write_bytes(b"previous run")
    (out / "events.jsonl").write_text("previous\n")
    path = scene_copy(tmp_path, old, new)
    r = crowdface(env, "run", path, "--out", out)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert lines[0].startswith(f"crowdface: error: {path}:"), lines[0]
    loc = lines[0].removeprefix(f"crowdface: error: {path}:").split(":")[:2]
    assert all(part.strip().isdigit() for part in loc), lines[0]
    import re

    assert re.search(message, lines[0]), lines[0]
    assert (out / "tracks.npz").read_bytes() == b"previous run"
    assert sorted(p.name for p in out.iterdir()) == ["events.jsonl", "tracks.npz"]


def test_bad_flags(env, tmp_path):
    r = crowdface(env, "run", PLAZA, "--seconds", 0, "--out", tmp_path)
    assert r.returncode == 2 and "--seconds" in r.stderr
    r = crowdface(env, "run", tmp_path / "missing.yaml", "--out", tmp_path)
    assert r.returncode == 2 and "missing.yaml: file not found" in r.stderr


def test_interrupted_run_keeps_the_previous_files(env, tmp_path):
    """On a terminal the run shows a progress bar; Ctrl-C mid-run loses no old file."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "tracks.npz").write_bytes(b"previous run")
    terminal, child_end = pty.openpty()
    fcntl.ioctl(child_end, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 100 cols
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim", "run", str(PLAZA), "--seconds", "600", "--out", str(out)],
        env=env,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=child_end,
        # as on a user's terminal: a test run started in the background (CI, nohup, `&`)
        # ignores SIGINT, and a child would inherit that and never see the Ctrl-C
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    os.close(child_end)
    seen = b""
    try:
        deadline = time.monotonic() + 120
        while b"/18000" not in seen and time.monotonic() < deadline:  # the tick bar is up
            if select.select([terminal], [], [], 0.5)[0]:
                try:
                    seen += os.read(terminal, 4096)
                except OSError:  # the child closed the terminal: it ended early
                    break
        proc.send_signal(signal.SIGINT)
        sent, last = 1, time.monotonic()
        # keep reading like a terminal does: a child blocked on a full pty never exits
        deadline = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < deadline:
            if select.select([terminal], [], [], 0.2)[0]:
                try:
                    seen += os.read(terminal, 4096)
                except OSError:
                    break
            # Python drops a KeyboardInterrupt raised inside a finaliser ("Exception
            # ignored in ..."): like a user, press Ctrl-C again while nothing happens
            if b"interrupted" not in seen and time.monotonic() - last > 3.0:
                proc.send_signal(signal.SIGINT)
                sent, last = sent + 1, time.monotonic()
        proc.communicate(timeout=60)
    finally:
        proc.kill()
        os.close(terminal)
    assert b"plaza:" in seen and b"/18000" in seen, seen[-300:]
    assert proc.returncode == 130, (sent, seen[-600:])
    assert (out / "tracks.npz").read_bytes() == b"previous run"
    assert [p.name for p in out.iterdir()] == ["tracks.npz"]


def test_csv_per_character_and_png_poster(env, tmp_path):
    r = crowdface(
        env, "run", PLAZA, "--seconds", 0.5, "--out", tmp_path, "--csv", "--render", "png"
    )
    if r.returncode == 2 and "EGL" in r.stderr:
        pytest.skip(r.stderr.strip())
    assert r.returncode == 0, r.stderr
    files = sorted((tmp_path / "csv").glob("*.csv"))
    assert len(files) == 205
    table = np.loadtxt(tmp_path / "csv" / "bob.csv", delimiter=",", skiprows=1)
    tracks = np.load(tmp_path / "tracks.npz")
    bob = list(tracks["names"]).index("bob")
    assert table.shape == (15, 5 + 136)
    np.testing.assert_allclose(table[:, 5:73], tracks["poses"][:, bob, :, 0], atol=1e-3)
    assert (tmp_path / "plaza.png").stat().st_size > 1000


def test_demo_runs_the_plaza_into_out(env, tmp_path):
    r = crowdface(env, "demo", "--seconds", 0.5, "--render", "none", "--out", tmp_path / "out")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("plaza: 205 characters")
    assert (tmp_path / "out" / "tracks.npz").exists()
