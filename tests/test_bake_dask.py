"""Bakes on Dask: the same bytes for 1, 2 and 3 workers and two chunk shapes, a worker
killed mid-bake, an unreachable scheduler and a missing extra (``crowdface bake``)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from bake_helpers import SECONDS, run_poses, store_files, write_scene
from fakes import graph_cache

zarr = pytest.importorskip("zarr", reason="the [bake] extra is not installed")
distributed = pytest.importorskip("distributed", reason="the [bake] extra is not installed")

from sim.bake.runner import BakeOptions, bake  # noqa: E402


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    return {**os.environ, "CROWDFACE_CACHE": str(graph_cache(tmp_path_factory))}


@pytest.fixture(scope="module")
def scene(tmp_path_factory, env):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CROWDFACE_CACHE", env["CROWDFACE_CACHE"])
        yield write_scene(tmp_path_factory.mktemp("bake-scene"))


@pytest.fixture(scope="module")
def reference(scene, env):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CROWDFACE_CACHE", env["CROWDFACE_CACHE"])
        return run_poses(scene)


@pytest.fixture(scope="module")
def cluster3():
    """Three worker processes, one thread each, started and closed by this module."""
    import logging

    cluster = distributed.LocalCluster(
        n_workers=3, threads_per_worker=1, processes=True, dashboard_address=None,
        silence_logs=logging.ERROR,
    )  # fmt: skip
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def _cli(args, env, timeout=120):
    return subprocess.run(
        [sys.executable, "-m", "sim", *args], capture_output=True, text=True, env=env,
        timeout=timeout,
    )  # fmt: skip


def _bake(scene, out, client, chunk, monkeypatch, env):
    monkeypatch.setenv("CROWDFACE_CACHE", env["CROWDFACE_CACHE"])
    return bake(BakeOptions(str(scene), str(out), seconds=SECONDS, chunk=chunk), client=client)


def test_cli_bake_on_two_workers_equals_run_and_one_or_three_workers_give_the_same_bytes(
    scene, reference, cluster3, tmp_path, env, monkeypatch
):
    two = tmp_path / "two.zarr"
    r = _cli(
        ["bake", str(scene), "--out", str(two), "--workers", "2", "--chunk", "16,20",
         "--seconds", str(SECONDS), "--json"],
        env,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["chunks_written"] == 12 and summary["frames"] == 60 * 49
    g = zarr.open_group(str(two), mode="r")
    assert np.array_equal(g["landmarks"][:], reference["poses"])
    # three workers of a running cluster, by address: the same files, byte for byte
    three = tmp_path / "three.zarr"
    address = cluster3.scheduler.address
    r = _cli(
        ["bake", str(scene), "--out", str(three), "--scheduler", address, "--chunk", "16,20",
         "--seconds", str(SECONDS)],
        env,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "12 written" in r.stdout
    assert store_files(three) == store_files(two)
    # one worker of bake's own LocalCluster, another chunk shape: the same landmarks
    one = tmp_path / "one.zarr"
    monkeypatch.setenv("CROWDFACE_CACHE", env["CROWDFACE_CACHE"])
    bake(BakeOptions(str(scene), str(one), seconds=SECONDS, chunk=(5, 13), workers=1))
    g1 = zarr.open_group(str(one), mode="r")
    assert g1["landmarks"].chunks == (13, 5, 68, 2)
    assert np.array_equal(g1["landmarks"][:], reference["poses"])


def test_a_worker_killed_mid_bake_loses_nothing(
    scene, reference, cluster3, tmp_path, env, monkeypatch
):
    out = tmp_path / "killed.zarr"
    client = cluster3
    client.wait_for_workers(3)
    pids = client.run(os.getpid)
    killed: dict = {}

    def kill_when_running():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                sums = zarr.open_group(str(out), mode="r")["chunk_checksum"][:]
            except Exception:  # noqa: BLE001  (the store is not there yet)
                time.sleep(0.02)
                continue
            busy = {w: k for w, k in client.processing().items() if k}
            if (sums != 0).sum() >= 2 and busy:
                worker = sorted(busy)[0]
                killed.update(worker=worker, tasks=list(busy[worker]), done=int((sums != 0).sum()))
                os.kill(pids[worker], signal.SIGKILL)
                return
            time.sleep(0.005)

    watcher = threading.Thread(target=kill_when_running, daemon=True)
    watcher.start()
    summary = _bake(scene, out, client, (4, 10), monkeypatch, env)
    watcher.join(5)
    assert killed and killed["tasks"], "no worker was killed while it ran a chunk"
    assert killed["done"] < summary["chunks"]
    g = zarr.open_group(str(out), mode="r")
    assert g.attrs["complete"] and (g["chunk_checksum"][:] != 0).all()
    assert np.array_equal(g["landmarks"][:], reference["poses"])


def test_an_unreachable_scheduler_is_one_line_exit_2(scene, tmp_path, env):
    r = _cli(
        ["bake", str(scene), "--out", str(tmp_path / "x.zarr"), "--scheduler",
         "tcp://127.0.0.1:9", "--connect-timeout", "1"],
        env,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("crowdface: error: --scheduler: cannot reach the Dask scheduler")
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "x.zarr").exists()


def test_without_the_bake_extra_bake_names_it(scene, tmp_path, env):
    blocker = tmp_path / "blocked"
    (blocker / "zarr").mkdir(parents=True)
    (blocker / "zarr" / "__init__.py").write_text("raise ImportError('No module named zarr')\n")
    path = os.pathsep.join([str(blocker), env.get("PYTHONPATH", "")])
    r = _cli(["bake", str(scene), "--out", str(tmp_path / "x.zarr")], {**env, "PYTHONPATH": path})
    assert r.returncode == 2
    assert "bake needs the optional [bake] extra" in r.stderr
    assert "pip install 'crowdface[bake]'" in r.stderr and r.stderr.count("\n") == 1
