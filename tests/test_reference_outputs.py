"""The shipped plaza gives the reference bytes: speed work changes no behaviour.

``crowdface run scenes/plaza.yaml --render none`` on graphs built fresh (an empty
``CROWDFACE_CACHE``, as on a new machine): the base of issue 15 (769ad58) and this tree
give these bytes. tracks.npz is stored since issue 15's demo work (deflate saved 11% for
a quarter of the demo's CPU): its bytes changed from 6e3e1a20... and its arrays did not,
which ``TRACKS_ARRAYS_SHA256`` pins apart from the container. A deliberate change of
behaviour (faces, database, synthesis) updates them and says why in its note. (A long-
lived cache can hold graphs prepared by older code under the same key and give other
bytes: the test owns its cache.) Changed deliberately by issue 11's burst variants
(faces served the same request in one tick take the clip variants in turn, then burst
variants); with main's ``systems/synthesis.py`` the tree gives main's bytes (7ea109e4...
/ b1e75f13...).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from fakes import graph_cache

ROOT = Path(__file__).resolve().parents[1]
PLAZA_SHA256 = {
    "tracks.npz": "6f64e32d55af86958d6eedce36dd659c6e68d6174b99bee40c4be39f5eb0901c",
    "events.jsonl": "5b05c7d8caac36561507cbcf7fdacdf7a0ddd01fa2bd19b45357a9885b7d9f9d",
}

#: The arrays of tracks.npz (key, dtype, shape and bytes of each, in order): the same
#: for the deflated files of 769ad58..f5858b9 and the stored ones since.
TRACKS_ARRAYS_SHA256 = "84d3f742975a61111bf674bcad1bd26ae246e693e466a8ae7856a793b586266a"


def arrays_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with np.load(path, allow_pickle=False) as z:
        for key in z.files:
            v = np.asarray(z[key])
            h.update(key.encode() + str(v.dtype).encode() + str(v.shape).encode())
            h.update(v.tobytes())
    return h.hexdigest()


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
    assert arrays_sha256(out / "tracks.npz") == TRACKS_ARRAYS_SHA256
    assert got == PLAZA_SHA256
