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
Changed deliberately by issue 13's AU23/AU24 fields (told apart so the AU solver can fit
AU24): the built-in database's anger mouths, and so its graphs and every clip, differ
(main with the lags alone pinned 09784940... / 89996344...; the fields alone gave
917fcbf6... / f7b7f89d...).
tracks.npz is stored, not deflated, since issue 15's demo work (deflate saved 11% for a
quarter of the demo's CPU): its bytes changed and its arrays did not
(``TRACKS_ARRAYS_SHA256`` pins them apart from the container; main's deflated
00b6150b6c... holds the same arrays).
Changed deliberately by issue 11's expression strength (session 4): a weak mood shows
0.6 of the expression, not 0.4, and a held expression's strength drifts per character
(``life.wobble``, drawn from a stream of its own): the poses change, the events do not
(the tracks before were 45f7ad56... / arrays 230f2b81...).
Changed deliberately by issue 15's synthesis policy (``systems/synthesis.py``): returns
to neutral made from stored frames (``face.returns``), follow-ups restarted from stand-in
peaks (``sim.motion.versions``), actions served when due and turns taken when asked.
Fewer clips are synthesised, so the world's rng draws move: against main with the
strength change (065be562... / 93888bbc..., arrays 571fbecd...) 22 of 405 events choose
another action and the tracks differ by 1.06 px per landmark on average; the amount of
motion is the same (2.24 px from the first frame, both).
Changed deliberately by issue 15's quick sigmoid fit in synthesis (session 7:
``fit_sigmoid_quick``, two Gauss-Newton steps where Levenberg-Marquardt took six, 3.6x
faster): the events, moods and heads are the same bytes; 14% of the pose values move, by
0.0001 px on average and 0.09 px at most (before: c0978dcc... / arrays 550c72b7...).
Changed deliberately by issue 15's returns from the neutral source (session 8): a
face asked to return to neutral from the source itself (after a hint, which ends
where it began) goes idle without a clip. Fewer clips are synthesised, so the world's
rng draws move: 22 of 405 events choose another action, the moods are the same bytes,
the tracks differ by 0.25 px per landmark on average, and the amount of motion is
the same (2.24 and 2.23 px from the first frame; before: 86dba402... / 5a655730...,
arrays 749f1495...).
Changed by issue 15's call cuts in the quick sigmoid fit (session 9: the same grid,
steps and acceptance in another float32 rounding): the events, moods and heads are
the same bytes; 2.2% of the pose values move, by 0.00007 px on average and 0.007 px at
most (before: 51308a8d... / arrays 5052dfd2...).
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
    "tracks.npz": "cfafa37146f0d25a96465a0d7c05cfa47fcdbaa03581683f7a5d8f80377e1306",
    "events.jsonl": "6feb539076a96cca7170055f326e3ca57b2b767166dcb979c9aa7e757eee8c09",
}

#: The arrays of tracks.npz (key, dtype, shape and bytes of each, in order): the same
#: for main's deflated file and the stored one since.
TRACKS_ARRAYS_SHA256 = "87146ad86eb103c2df8bbc0bea5f24e789ac9dc0952e4d4a623ab0e52ce50e76"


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
