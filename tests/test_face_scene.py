"""Faces of a running scene: identity, life, amplitude, latency; scene keys and errors."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fakes import graph_cache

from sim.assembly import build_world
from sim.errors import SceneError
from sim.face import measure
from sim.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]

SCENE = """\
seed: 4
tick_rate: 30
duration: 10s
perception: {enabled: false}
world_stimuli:
  fireworks: {happiness: 0.9}
mindmaps:
  folk:
    stimuli:
      gift: {happiness: 0.9}
    actions:
      smile: {label: happiness, emotion: happiness, weight: 0.2}
    mood: {alpha: 0.8, beta: 0.7, lambda: 0.2}
    decay: {duration: 20s, curve: linear}
characters:
  - {name: ann, position: [0, 0], mindmap: folk, personality: {happiness: 0.1}}
crowds:
  - {name: line, count: 30, mindmap: folk, layout: grid, center: [15, 0], size: [30, 0],
     personality: {happiness: [0.1, 0.3]}}
"""


@pytest.fixture
def graphs(builtin_graphs):
    return builtin_graphs


def _scene(tmp_path: Path, extra: str = "", character: str = "") -> Path:
    text = textwrap.dedent(SCENE)
    if character:
        text = text.replace(
            "personality: {happiness: 0.1}}", f"personality: {{happiness: 0.1}}, {character}}}"
        )
    path = tmp_path / "scene.yaml"
    path.write_text(text + extra)
    return path


def _poses(path: Path, graphs, seed: int | None = None, ticks: int = 45) -> np.ndarray:
    with build_world(load_scene(path), graphs=graphs, seed=seed) as w:
        w.world_stimulus("fireworks", (0.0, 0.0), 100.0)
        out = []
        for _ in range(ticks):
            w.step()
            out.append(w.poses.copy())
    return np.stack(out)


def test_every_character_has_its_own_face_and_life(tmp_path, graphs):
    path = _scene(tmp_path)
    with build_world(load_scene(path), graphs=graphs) as w:
        neutral = w.face.neutral
        assert measure.pairwise_spread(neutral) >= 0.05
        first = w.poses.copy()
        blinked = np.zeros(len(w.names), bool)
        for _ in range(w.ticks_for(6.0)):
            w.step()
            blinked |= w.life.blink > 0.5
        assert blinked.mean() > 0.6  # most blink within 6 s
        assert np.abs(w.life.head[:, 0]).max() > 0.001  # heads roll a little
        assert np.abs(w.poses - first).max() > 1.0


def test_same_seed_same_faces_other_seed_others(tmp_path, graphs):
    path = _scene(tmp_path)
    a, b = _poses(path, graphs), _poses(path, graphs)
    assert a.tobytes() == b.tobytes()
    c = _poses(path, graphs, seed=99)
    assert np.abs(c - a).max() > 1.0


def test_reactions_to_one_stimulus_are_not_clones(tmp_path, graphs):
    """One world stimulus reaches everyone in the same tick: timing and motion differ."""
    path = _scene(tmp_path)
    with build_world(load_scene(path), graphs=graphs) as w:
        w.world_stimulus("fireworks", (0.0, 0.0), 100.0)
        start = np.full(len(w.names), -1)
        tracks = []
        for k in range(w.ticks_for(3.0)):
            w.step()
            moving = (w.tables.face.cursor > 0) & (start < 0)
            start[moving] = k
            tracks.append(w.poses - w.face.neutral)
        dist = np.hypot(*w.positions.T)
    assert (start >= 0).all() and len(np.unique(start)) > 5  # latency per character
    # further from the source, later on average
    assert np.corrcoef(dist, start)[0, 1] > 0.3
    t = np.stack(tracks, 1).reshape(len(start), -1)
    d = np.sqrt(((t[:, None] - t[None]) ** 2).mean(-1) * 2)
    np.fill_diagonal(d, np.inf)
    assert d.min() > 0.3


def test_amplitude_follows_mood(tmp_path, graphs):
    low = _scene(tmp_path, "life: {timing: false, wobble: 0}\n")
    with build_world(load_scene(low), graphs=graphs) as w:
        ann = w.row_of("ann")
        w.tables.mood.mood[ann] = 0.3
        for _ in range(40):  # 1.3 s: settled (AMPLITUDE_TAU 0.3 s)
            w.step()
        weak = float(w.face.amplitude[ann])
        w.tables.mood.mood[ann] = 0.9
        for _ in range(40):
            w.step()
        assert w.face.amplitude[ann] > 1.35 * weak  # mood 0.9 shows more than mood 0.3


def test_life_switches_off(tmp_path, graphs):
    path = _scene(tmp_path, "life: {blink: false, head: false, eyes: false}\n")
    with build_world(load_scene(path), graphs=graphs) as w:
        for _ in range(w.ticks_for(3.0)):
            w.step()
        assert w.life.blink.max() == 0 and np.abs(w.life.head).max() == 0
    assert load_scene(_scene(tmp_path, "life: false\n")).life.blink is False


def test_face_from_a_subject_and_from_a_neutral_file(tmp_path, graphs, real_data):
    (tmp_path / "faces").mkdir()
    src = real_data / "pyfeat_neutral_face_68.csv"
    (tmp_path / "faces" / "me.csv").write_text(src.read_text())
    path = _scene(tmp_path, character="face: {neutral: faces/me.csv}")
    with build_world(load_scene(path), graphs=graphs) as w:
        mine = w.face.neutral[w.row_of("ann")]
        ref = np.loadtxt(src, delimiter=",", skiprows=1)
        assert measure.aligned_rms(ref, mine) < 1e-3  # the same shape, placed on the mean
    path = _scene(tmp_path, character="face: {subject: S007}")
    with build_world(load_scene(path), graphs=graphs) as w:
        from sim.assembly import database_subjects

        subject = database_subjects("builtin", 0)["S007"]
        assert measure.aligned_rms(subject, w.face.neutral[w.row_of("ann")]) < 1e-3


@pytest.mark.parametrize(
    ("extra", "character", "message"),
    [
        ("life: {blink: {rate: 200}}\n", "", r"scene.yaml:\d+:\d+: rate: expected a number <= 60"),
        ("life: {blink: {duration: 2s}}\n", "", r"scene.yaml:\d+:\d+: duration: expected a time"),
        ("life: {head: {amplitude: -1}}\n", "", r"scene.yaml:\d+:\d+: amplitude"),
        ("life: {tails: true}\n", "", r"scene.yaml:\d+:\d+: .*unknown key 'tails'"),
        ("life: {wobble: 0.5}\n", "", r"scene.yaml:\d+:\d+: wobble: expected a number <= 0.3"),
        ("", "face: {neutral: ../x.csv}", r"scene.yaml:\d+:\d+: face.neutral: .*inside"),
        ("", "face: {neutral: /etc/passwd}", r"scene.yaml:\d+:\d+: face.neutral: .*inside"),
        ("", "face: {neutral: short.csv}", r"scene.yaml:\d+:\d+: face.neutral: .*49 landmarks"),
    ],
)
def test_bad_life_and_face_values_name_the_place(tmp_path, extra, character, message):
    (tmp_path / "short.csv").write_text("x,y\n" + "1,2\n" * 49)
    with pytest.raises(SceneError, match=message):
        load_scene(_scene(tmp_path, extra, character))


def test_cli_bad_values_exit_2_with_one_line(tmp_path, tmp_path_factory):
    env = {**os.environ, "CROWDFACE_CACHE": str(graph_cache(tmp_path_factory))}
    (tmp_path / "short.csv").write_text("x,y\n" + "1,2\n" * 49)
    cases = {
        "rate": ("life: {blink: {rate: 0.5}}\n", "", "rate: expected a number >= 2"),
        "subject": ("", "face: {subject: S999}", "unknown subject 'S999'"),
        "landmarks": ("", "face: {neutral: short.csv}", "49 landmarks, expected 68"),
    }
    for extra, character, message in cases.values():
        path = _scene(tmp_path, extra, character)
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "sim",
                "run",
                str(path),
                "--seconds",
                "1",
                "--out",
                str(tmp_path / "out"),
                "--render",
                "none",
            ],
            capture_output=True,
            text=True,
            env=env,
            cwd=ROOT,
            timeout=300,
        )
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], r.stderr
        assert re.search(r"scene\.yaml:\d+:\d+: ", lines[0]), lines[0]
        assert "Traceback" not in r.stderr


def test_tracks_carry_head_motion_apart(tmp_path, graphs):
    from sim.face.compose import remove_head

    path = _scene(tmp_path)
    with build_world(load_scene(path), graphs=graphs, record=True) as w:
        for _ in range(30):
            w.step()
        t = w.tracks.arrays(w)
        life = w.life
    assert t["head"].shape == (30, len(w.names), 4) and np.abs(t["head"]).max() > 0
    still = remove_head(t["poses"], t["head"], t["head_center"])
    # without the head motion, a face's eye corners stay put (only life and expression)
    corners = still[:, :, [36, 39, 42, 45]]
    moved = t["poses"][:, :, [36, 39, 42, 45]]
    assert np.ptp(corners, axis=0).max() < np.ptp(moved, axis=0).max()
    assert life.head.shape == (len(w.names), 4)
