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


def test_peak_to_peak_npz_and_no_variation_is_deterministic(env, tmp_path):
    from sim.export import read_clip_npz

    clips = []
    for i in range(2):
        out = tmp_path / f"p{i}.npz"
        r = crowdface(
            env,
            "synth",
            "--from",
            "fear",
            "--to",
            "surprise",
            "--no-variation",
            "--seed",
            str(i),
            "--out",
            str(out),
        )
        assert r.returncode == 0, r.stderr
        clips.append(read_clip_npz(out))
    assert clips[0].kind == "peak-to-peak"
    assert np.array_equal(clips[0].frames, clips[1].frames)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--to", "joy"), "unknown label 'joy'"),
        (("--start", "mouth=99999", "--to", "anger"), "unknown node 99999 in region 'mouth'"),
        (("--to", "anger", "--graphs", "/nonexistent/g.npz"), "no such graph file"),
        (("--to", "anger", "--out", "x.txt"), "unknown output format"),
    ],
)
def test_bad_input_is_one_line_exit_2(env, tmp_path, args, message):
    if "--out" not in args:
        args = (*args, "--out", str(tmp_path / "c.csv"))
    r = crowdface(env, "synth", *args)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert message in r.stderr
