"""The package as a user installs it: build the wheel, install it (not editable) into a
fresh venv outside the checkout, run ``crowdface demo`` there.

The fresh venv borrows this venv's installed dependencies (numpy, scipy, ...) through a
``.pth`` line instead of downloading them again; crowdface itself comes only from the
wheel (this venv's editable hook is not loaded there, and the checkout is not on the
path: the command runs from an empty folder).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from fakes import graph_cache

ROOT = Path(__file__).resolve().parents[1]
SKIP = (".venv", ".git", "*.egg-info", "__pycache__", "out", "build", "dist", ".*_cache")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"  # a copy: building never writes into the checkout
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(*SKIP, ".hypothesis"))
    cmd = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp), str(src)]
    subprocess.run(cmd, check=True, cwd=tmp, timeout=300)
    (whl,) = tmp.glob("crowdface-*.whl")
    return whl


def test_wheel_holds_the_three_packages_and_the_scenes(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert top == {"sim", "systems", "components"}  # no tests, no top-level bench
    for need in (
        "sim/scenes/plaza.yaml",
        "sim/scenes/mindmaps/villager.yaml",
        "sim/bench/registry.py",
        "sim/viewer/shaders/crowd.vert.glsl",
    ):
        assert need in names


def test_installed_wheel_runs_the_demo(wheel, tmp_path, tmp_path_factory):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = subprocess.run(
        [py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    (Path(site) / "borrowed-deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    pip = [sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps"]
    subprocess.run([*pip, str(wheel)], check=True, timeout=300)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = dict(os.environ, CROWDFACE_CACHE=str(graph_cache(tmp_path_factory)))
    env.pop("PYTHONPATH", None)
    where = subprocess.run(
        [py, "-c", "import sim; print(sim.__file__)"],
        cwd=elsewhere,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    assert where.startswith(site), where  # the wheel's sim, not the checkout's
    r = subprocess.run(
        [venv / "bin" / "crowdface", "demo", "--seconds", "1", "--render", "none", "--json"],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert (elsewhere / "out" / "tracks.npz").is_file()
    assert (elsewhere / "out" / "events.jsonl").is_file()
