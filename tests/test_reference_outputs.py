"""The shipped plaza gives the reference bytes: speed work changes no behaviour.

``crowdface run scenes/plaza.yaml --render none`` on graphs built fresh (an empty
``CROWDFACE_CACHE``, as on a new machine): the base of issue 15 (769ad58) and this
tree give these bytes. A deliberate change of behaviour (faces, database, synthesis)
updates them and says why in its note. (A long-lived cache can hold graphs prepared by
older code under the same key and give other bytes: the test owns its cache.)
Changed deliberately by issue 11's burst variants (faces served the same request in one
tick take the clip variants in turn, then burst variants); with main's
``systems/synthesis.py`` the tree gives main's bytes (7ea109e4... / b1e75f13...).
Changed deliberately again by issue 11's per-region lags (``face.region_lag``): faces
that share a clip in one tick play their own version of it (other peaks of the label,
regions setting off apart), so those faces end on other nodes, their next clips start
there and more clips are made from the world's rng, whose later draws (action
tie-breaks) move: the events change too. With ``face: {region_lag: 0}`` the tree gives
the bytes before it (6e3e1a20... / 5b05c7d8...).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

from fakes import graph_cache

ROOT = Path(__file__).resolve().parents[1]
PLAZA_SHA256 = {
    "tracks.npz": "097849407d9b4abbcbb32089313dd6c48db556c0cbf418b9b524af0b00cede4d",
    "events.jsonl": "899963440ca429517adcdbdeda8192863298a5407f6b2aac7b2d3b439480be30",
}


def test_plaza_run_gives_the_reference_bytes(tmp_path_factory):
    out = tmp_path_factory.mktemp("plaza-ref")
    env = {**os.environ, "CROWDFACE_CACHE": str(graph_cache(tmp_path_factory))}
    r = subprocess.run(
        [sys.executable, "-m", "sim", "run", "scenes/plaza.yaml", "--render", "none"]
        + ["--out", str(out)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    got = {name: hashlib.sha256((out / name).read_bytes()).hexdigest() for name in PLAZA_SHA256}
    assert got == PLAZA_SHA256
