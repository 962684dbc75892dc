"""SIGKILL during ``run --render mp4`` and ``db export``: the output folder is always the
whole old output or the whole new one, and the next run succeeds and leaves nothing stale.

How the kills are injected: (1) at random times, ``proc.kill()`` (SIGKILL) after a delay
drawn from a seeded generator over the length of an undisturbed run; (2) at the two
instants that matter, which a timer almost never hits, through ``CROWDFACE_KILL_AT``
(``sim.staged``: the process SIGKILLs itself with every file staged but before the
swap, and just after the swap before the old output is deleted). The fallback path
(no atomic exchange) is killed between its two renames in a child process.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from fakes import graph_cache
from test_hostile_inputs import scene

ROOT = Path(__file__).resolve().parents[1]


def state(folder: Path) -> dict[str, str] | None:
    """File -> content hash of everything under ``folder`` (None when it is missing)."""
    if not folder.exists():
        return None
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def leftovers(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}."))


def start(env, *args: str, kill_at: str | None = None) -> subprocess.Popen:
    env = dict(env)
    if kill_at:
        env["CROWDFACE_KILL_AT"] = kill_at
    return subprocess.Popen(
        [sys.executable, "-m", "sim", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
        cwd=ROOT,
    )


def finish(proc: subprocess.Popen, delay: float | None = None) -> int:
    if delay is not None:
        try:
            proc.wait(timeout=delay)
        except subprocess.TimeoutExpired:
            proc.kill()
    proc.wait(timeout=300)
    proc.stderr.close()
    return proc.returncode


def kill_sequence(env, args_old, args_new, out: Path, seed: int, random_kills: int) -> None:
    """Old output; kills of the new one at random times and at the named points; then a
    clean new run. Every state seen must be the whole old or the whole new output."""
    t0 = time.perf_counter()
    assert finish(start(env, *args_old)) == 0
    length = time.perf_counter() - t0
    old = state(out)
    rng = np.random.default_rng(seed)
    seen = []
    for delay in rng.uniform(0.2, 1.0, random_kills) * length:
        finish(start(env, *args_new), delay=float(delay))
        seen.append(("random", state(out)))
    before = state(out)  # old, or new when a random kill came after the end
    assert finish(start(env, *args_new, kill_at="staged")) == -9
    assert state(out) == before  # everything staged, nothing swapped: unchanged
    assert leftovers(out)  # the killed run's stage is still there...
    assert finish(start(env, *args_new, kill_at="swapped")) == -9
    seen.append(("swapped", state(out)))
    assert finish(start(env, *args_new)) == 0
    new = state(out)
    assert new != old and leftovers(out) == []  # ...and the next run removed it
    assert seen[-1][1] == new  # killed after the swap: the whole new output
    for how, s in seen:
        assert s in (old, new), how


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    return {**os.environ, "CROWDFACE_CACHE": str(graph_cache(tmp_path_factory))}


def test_kill_run_render_mp4(env, tmp_path):
    pytest.importorskip("moderngl")
    from sim.viewer.context import check_offscreen

    try:
        check_offscreen()
    except Exception as exc:  # noqa: BLE001 (any reason there is no EGL)
        pytest.skip(f"no EGL: {exc}")
    path = tmp_path / "s.yaml"
    path.write_text(scene())
    out = tmp_path / "out"
    common = ["run", str(path), "--out", str(out), "--render", "mp4", "--seconds", "0.3"]
    kill_sequence(env, [*common, "--seed", "1"], [*common, "--seed", "2"], out, 14, 1)
    assert {"s.mp4", "s.png", "tracks.npz", "events.jsonl"} <= set(state(out))


def test_kill_db_export(env, tmp_path):
    out = tmp_path / "ck"
    common = ["db", "export", "--db", "builtin", "--format", "ckplus", "--out", str(out)]
    kill_sequence(env, [*common, "--db-seed", "1"], [*common, "--db-seed", "2"], out, 15, 3)


def test_kill_between_the_fallback_renames_is_recovered(tmp_path):
    """Without an atomic exchange the old folder is renamed aside first; a kill before
    the new one is renamed in leaves no output, and the next staging puts the old back."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    code = (
        "import sys, sim.staged as s\n"
        "s._exchange = lambda a, b: False\n"
        "with s.staged_folder(sys.argv[1]) as d:\n"
        "    (d / 'new.txt').write_text('new')\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code, str(out)],
        env={**os.environ, "CROWDFACE_KILL_AT": "aside"},
        timeout=60,
    )
    assert r.returncode == -9 and not out.exists()
    from sim.staged import recover, staged_folder

    recover(out)
    assert state(out) == {"old.txt": hashlib.sha256(b"old").hexdigest()}
    with staged_folder(out) as d:
        (d / "new.txt").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == ["new.txt"] and leftovers(out) == []
