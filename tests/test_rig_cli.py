"""Rig exports and streams through the CLI, as a user runs them."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fakes import graph_cache

ROOT = Path(__file__).resolve().parents[1]
SCENE = """\
name: duo
seed: 5
tick_rate: 20
duration: 3s
mindmaps:
  folk:
    stimuli: {gift: {happiness: 0.9}}
    actions: {smile: {label: happiness, emotion: happiness, weight: 0.4}}
characters:
  - {name: ann, position: [0, 0], mindmap: folk, personality: {happiness: 0.1}}
  - {name: ben, position: [3, 0], mindmap: folk, personality: {happiness: 0.1}}
events:
  - {at: 200ms, stimulus: gift, from: ann, to: ben}
"""


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    return {**os.environ, "CROWDFACE_CACHE": str(graph_cache(tmp_path_factory))}


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("scene") / "duo.yaml"
    path.write_text(SCENE)
    return path


def crowdface(env, *args) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sim", *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=300,
    )


def _one_line_exit_2(r: subprocess.CompletedProcess, *words: str) -> None:
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_run_exports_every_kind_and_streams(env, scene, tmp_path):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    port = rx.getsockname()[1]
    out = tmp_path / "out"
    args = ["run", scene, "--out", out, "--json", "--stream", f"osc://127.0.0.1:{port}"]
    for kind in ("openface", "livelink", "gltf", "aus"):
        args += ["--export", kind]
    r = crowdface(env, *args)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["stream"]["sent"] == 60 and summary["stream"]["dropped"] == 0
    rx.settimeout(1.0)
    assert rx.recv(65536).startswith(b"#bundle")
    rx.close()
    for rel in ("faces.glb", "aus.npz", "openface/ann.csv", "livelink/ben.csv", "tracks.npz"):
        assert (out / rel).is_file(), rel
    z = np.load(out / "aus.npz", allow_pickle=False)
    smile = z["arkit"][1, :, list(z["arkit_names"]).index("mouthSmileLeft")]
    assert z["au_r"].shape == (2, 60, 17) and smile.max() > 0.3  # ben smiles at the gift
    again = crowdface(env, "run", scene, "--out", tmp_path / "again", "--export", "gltf")
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "again" / "faces.glb").read_bytes() == (out / "faces.glb").read_bytes()


def test_synth_writes_rig_files_by_suffix(env, tmp_path):
    """.glb, .livelink.csv, .openface.csv and .aus.npz (the writers are tested in-process)."""
    r = crowdface(env, "synth", "--to", "happiness", "--out", tmp_path / "smile.aus.npz")
    assert r.returncode == 0, r.stderr
    z = np.load(tmp_path / "smile.aus.npz", allow_pickle=False)
    r12 = z["au_r"][0, :, list(z["au_r_names"]).index("AU12_r")]
    assert r12[0] < 0.5 and r12[-1] > 3.0  # neutral to a full smile
    r = crowdface(env, "synth", "--to", "happiness", "--out", tmp_path / "x.fbx")
    _one_line_exit_2(r, "--out", ".glb")


def test_db_aus_reads_tracker_csvs(env, tmp_path, real_data):
    csv = real_data / "openface1_neutral_100f.csv"
    r = crowdface(env, "db", "aus", "--db", f"openface:{csv}=neutral", "--out", tmp_path, "--json")
    assert r.returncode == 0, r.stderr
    (row,) = json.loads(r.stdout)["sequences"]
    assert row["name"] == "openface1_neutral_100f" and row["frames"] >= 90
    assert (tmp_path / "openface" / "openface1_neutral_100f.csv").is_file()


def test_bad_rig_inputs_are_one_line_exit_2(env, scene, tmp_path):
    r = crowdface(env, "run", scene, "--out", tmp_path, "--export", "fbx")
    _one_line_exit_2(r, "--export", "unknown export kind 'fbx'")
    r = crowdface(env, "run", scene, "--out", tmp_path, "--stream", "udp://127.0.0.1:9")
    _one_line_exit_2(r, "--stream", "unknown stream scheme 'udp'")
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        r = crowdface(env, "run", scene, "--out", tmp_path, "--stream", f"zmq://127.0.0.1:{port}")
    _one_line_exit_2(r, "--stream", "in use")
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    r = crowdface(env, "synth", "--to", "happiness", "--out", blocker / "x.glb")
    _one_line_exit_2(r, "--out")
