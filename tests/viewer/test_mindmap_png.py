"""``crowdface mindmap show --format png`` as a user meets it: subprocess, EGL, PNG."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage
from viewer_helpers import ink_mask

from sim.behaviour.mindmap_yaml import load_mindmap_file
from sim.viewer.mindmap_draw import map_square
from sim.viewer.mindmap_png import CELL
from sim.viewer.palette import emotion_colors
from sim.viewer.png import read_png

ROOT = Path(__file__).resolve().parents[2]
VILLAGER = ROOT / "scenes" / "mindmaps" / "villager.yaml"
PLAZA = ROOT / "scenes" / "plaza.yaml"


def _show(*args, env=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sim", "mindmap", "show", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=120,
    )


def _blobs(image: np.ndarray, rgb) -> int:
    want = np.round(np.asarray(rgb[:3]) * 255).astype(np.int16)
    labels, _ = ndimage.label(np.abs(image.astype(np.int16) - want).max(axis=-1) <= 2)
    return int((np.bincount(labels.ravel())[1:] >= 20).sum())


@pytest.mark.gl
def test_png_of_the_villager_shows_every_node_and_is_deterministic(tmp_path, egl_context):
    out = tmp_path / "map.png"
    r = _show(VILLAGER, "--format", "png", "--out", out)
    assert r.returncode == 0, r.stderr
    assert r.stdout == f"wrote {out}\n"
    image = read_png(out)[..., :3]
    assert image.shape == (CELL[1], CELL[0], 3)
    assert 0.03 < ink_mask(image).mean() < 0.5
    cx, cy, half = map_square((0, 0, *CELL), 2)
    square = image[int(cy - half) : int(cy + half)]
    mm = load_mindmap_file(VILLAGER)
    for e, col in zip(mm.emotions, emotion_colors(mm.emotions), strict=True):
        assert _blobs(square, col) == 1 + len(mm.actions_of(e)), e
    assert _blobs(square, (0.85, 0.86, 0.9)) == len(mm.stimuli) + 1  # diamonds + centre
    assert _blobs(square, (1.0, 0.80, 0.25)) >= len(mm.representative)  # gold rings
    again = tmp_path / "again.png"
    assert _show(VILLAGER, "--format", "png", "--out", again).returncode == 0
    assert again.read_bytes() == out.read_bytes()


@pytest.mark.gl
def test_png_of_a_scene_map_by_name(tmp_path, egl_context):
    out = tmp_path / "gossip.png"
    r = _show(PLAZA, "--format", "png", "--name", "gossip", "--out", out)
    assert r.returncode == 0, r.stderr
    assert read_png(out).shape[:2] == (CELL[1], CELL[0])


def test_png_without_egl_is_the_run_render_one_line_error(tmp_path):
    env = {**os.environ, "__EGL_VENDOR_LIBRARY_FILENAMES": str(tmp_path / "none.json")}
    out = tmp_path / "map.png"
    r = _show(VILLAGER, "--format", "png", "--out", out, env=env)
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("crowdface: error: no EGL: cannot create an OpenGL 4.3 context")
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert not out.exists()


def test_png_needs_out():
    r = _show(VILLAGER, "--format", "png")
    assert r.returncode == 2
    assert r.stderr == "crowdface: error: --format: png writes a file: add --out map.png\n"


@pytest.mark.gl
def test_png_to_an_unwritable_place_is_one_line(tmp_path, egl_context):
    (tmp_path / "file").write_text("x")
    r = _show(VILLAGER, "--format", "png", "--out", tmp_path / "file" / "map.png")
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.startswith(
        f"crowdface: error: --out {tmp_path / 'file' / 'map.png'}: cannot write"
    )
