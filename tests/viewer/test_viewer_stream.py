"""``crowdface view --stream``: the live window publishes every tick it runs."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from viewer_helpers import SCENE

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.window
@pytest.mark.slow
def test_view_streams_osc_bundles(tmp_path, display, graph_cache):
    pytest.importorskip("pythonosc")
    from pythonosc.osc_bundle import OscBundle

    scene = tmp_path / "s.yaml"
    scene.write_text(SCENE)
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5.0)
    url = f"osc://127.0.0.1:{rx.getsockname()[1]}"
    args = ["view", str(scene), "--frames", "30", "--size", "320x240", "--json", "--stream", url]
    r = subprocess.run(
        [sys.executable, "-m", "sim", *args],
        capture_output=True,
        text=True,
        env={**os.environ, "CROWDFACE_CACHE": graph_cache, "DISPLAY": display},
        cwd=ROOT,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["stream"]["sent"] == summary["ticks"] > 0
    msgs = list(OscBundle(rx.recv(65536)))
    rx.close()
    assert msgs[0].address == "/crowdface/tick"
    assert [m.address for m in msgs[1:4]] == [
        "/crowdface/ann/aus",
        "/crowdface/ann/arkit",
        "/crowdface/ann/head",
    ]


def test_view_bad_stream_url_is_one_line_exit_2(tmp_path):
    scene = tmp_path / "s.yaml"
    scene.write_text(SCENE)
    r = subprocess.run(
        [sys.executable, "-m", "sim", "view", str(scene), "--stream", "tcp://127.0.0.1:1"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "--stream" in r.stderr and "unknown stream scheme 'tcp'" in r.stderr
