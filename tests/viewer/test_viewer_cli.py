"""``crowdface view`` and the viewer's one-line errors (no display, no EGL, bad input)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from viewer_helpers import SCENE

ROOT = Path(__file__).resolve().parents[2]


def _run(args, env_update=None, drop=(), timeout=60):
    env = {k: v for k, v in os.environ.items() if k not in drop}
    env.update(env_update or {})
    return subprocess.run(
        [sys.executable, "-m", "sim", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=timeout,
    )


def test_view_without_display_is_one_line_exit_2(tmp_path):
    scene = tmp_path / "s.yaml"
    scene.write_text(SCENE)
    r = _run(["view", str(scene)], drop=("DISPLAY", "WAYLAND_DISPLAY"))
    assert r.returncode == 2
    assert r.stderr == (
        "crowdface: error: no display: DISPLAY is not set; "
        "use crowdface run --render mp4 for offscreen video\n"
    )
    assert r.stdout == ""


def test_view_with_unreachable_display_is_one_line_exit_2(tmp_path):
    scene = tmp_path / "s.yaml"
    scene.write_text(SCENE)
    env = {"DISPLAY": ":4321", "CROWDFACE_CACHE": str(tmp_path / "cache")}
    r = _run(["view", str(scene)], env, drop=("WAYLAND_DISPLAY",))
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.startswith("crowdface: error: no display: cannot open display ':4321'")
    assert not (tmp_path / "cache").exists()  # said before any world was built


def test_offscreen_without_egl_is_one_line_viewer_error(tmp_path):
    """No usable EGL driver (glvnd pointed at no vendor): 'no EGL: ...', exit code 2."""
    code = (
        "import sys, numpy as np\n"
        "from sim.errors import ViewerError\n"
        "from sim.viewer.offscreen import render_contact_sheet\n"
        "try:\n"
        "    render_contact_sheet(np.zeros((2, 68, 2)), sys.argv[1])\n"
        "except ViewerError as e:\n"
        "    print(e); sys.exit(e.exit_code)\n"
    )
    env = {**os.environ, "__EGL_VENDOR_LIBRARY_FILENAMES": str(tmp_path / "none.json")}
    r = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "x.png")],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=60,
    )
    assert r.returncode == 2, r.stderr
    assert r.stdout.startswith("no EGL: cannot create an OpenGL 4.3 context through EGL (")
    assert r.stdout.count("\n") == 1
    assert not (tmp_path / "x.png").exists()


@pytest.mark.window
def test_view_bad_scene_and_bad_flags_exit_2(tmp_path, display):
    bad = tmp_path / "bad.yaml"
    bad.write_text(SCENE.replace("tick_rate: 20", "tick_rate: fast"))
    r = _run(["view", str(bad)])
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert f"{bad}:3" in r.stderr and "Traceback" not in r.stderr
    r = _run(["view", str(tmp_path / "missing.yaml")])
    assert r.returncode == 2 and "missing.yaml" in r.stderr and r.stderr.count("\n") == 1
    r = _run(["view", str(bad), "--size", "big"])
    assert r.returncode == 2
    assert r.stderr == (
        "crowdface: error: --size: expected WIDTHxHEIGHT such as 1280x720, got 'big'\n"
    )
    r = _run(["view", str(bad), "--speed", "3"])
    assert r.returncode == 2 and "--speed: expected one of 0.125, 0.25" in r.stderr


@pytest.mark.window
@pytest.mark.slow
def test_view_runs_frames_and_exits_0(tmp_path, display, graph_cache):
    scene = tmp_path / "s.yaml"
    scene.write_text(SCENE)
    args = ["view", str(scene), "--frames", "5", "--size", "320x240", "--paused", "--json"]
    r = _run(args, {"CROWDFACE_CACHE": graph_cache})
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["name"] == "square" and summary["characters"] == 4
    assert (summary["frames"], summary["ticks"], summary["sent"]) == (5, 0, [])


@pytest.mark.parametrize("mode", ["png", "mp4"])
def test_run_render_without_egl_is_one_line_exit_2(tmp_path, graph_cache, mode):
    """Through ``crowdface run --render png|mp4`` (mp4: said by the video's child
    process, before the simulation): the CLI prints the ViewerError, exit 2."""
    scene = tmp_path / "s.yaml"
    scene.write_text(SCENE)
    env = {"CROWDFACE_CACHE": graph_cache}
    env["__EGL_VENDOR_LIBRARY_FILENAMES"] = str(tmp_path / "none.json")
    out = tmp_path / "out"
    r = _run(["run", str(scene), "--seconds", "0.2", "--render", mode, "--out", str(out)], env)
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("crowdface: error: no EGL: cannot create an OpenGL 4.3 context")
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert not out.exists()


def test_check_offscreen(tmp_path, egl_context):
    code = "from sim.viewer.context import check_offscreen; check_offscreen()"
    env = {**os.environ, "__EGL_VENDOR_LIBRARY_FILENAMES": str(tmp_path / "none.json")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 1 and "ViewerError: no EGL" in r.stderr
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_simulation_never_imports_gl(tmp_path, graph_cache):
    """Every module outside sim/viewer imported, the CLI built and a real headless run:
    no moderngl, glfw or glcontext, and no sim.viewer module, gets loaded."""
    scene = tmp_path / "s.yaml"
    scene.write_text(SCENE)
    code = (
        "import importlib, sys\n"
        "from pathlib import Path\n"
        "for pkg in ('sim', 'components', 'systems'):\n"
        "    for f in sorted(Path(pkg).rglob('*.py')):\n"
        "        name = '.'.join(f.with_suffix('').parts).removesuffix('.__init__')\n"
        "        if not name.startswith(('sim.viewer', 'sim.__main__')):\n"
        "            importlib.import_module(name)\n"
        "from sim.cli import main\n"
        "rc = main(['run', sys.argv[1], '--seconds', '0.5', '--out', sys.argv[2], '--json'])\n"
        "gl = ('moderngl', 'glfw', 'glcontext', 'sim.viewer')\n"
        "print(rc, sorted(m for m in sys.modules if m.split('.')[0] in gl or m.startswith(gl)))\n"
    )
    env = {**os.environ, "CROWDFACE_CACHE": graph_cache}
    r = subprocess.run(
        [sys.executable, "-c", code, str(scene), str(tmp_path / "out")],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[-1] == "0 []"
    assert (tmp_path / "out" / "tracks.npz").exists()
