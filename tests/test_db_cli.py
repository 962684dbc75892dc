"""``crowdface db info`` and ``crowdface db export`` as a user meets them (subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sim.data.labels import EMOTIONS

INFO_KEYS = {"sequences", "subjects", "frames", "landmarks", "labels", "length"}


def crowdface(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sim", *args], capture_output=True, text=True, cwd=cwd
    )


def info_json(spec: str, *extra: str) -> dict:
    r = crowdface("db", "info", "--db", spec, "--json", *extra)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def assert_bad_input(r: subprocess.CompletedProcess, *fragments: str) -> str:
    """Exit 2, one line on stderr naming what is wrong, no traceback."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


def write_ckplus(root: Path, frames: np.ndarray, code: int = 5) -> Path:
    """One CK+ sequence S005/001 with ``len(frames)`` frames and emotion ``code``."""
    lm = root / "Landmarks" / "S005" / "001"
    lm.mkdir(parents=True)
    for k, frame in enumerate(frames, start=1):
        text = "".join(f"{x:16.7e}{y:16.7e}\n" for x, y in frame.tolist())
        (lm / f"S005_001_{k:08d}_landmarks.txt").write_text(text)
    em = root / "Emotion" / "S005" / "001"
    em.mkdir(parents=True)
    (em / f"S005_001_{len(frames):08d}_emotion.txt").write_text(f"{float(code):16.7e}\n")
    return root


def frames(t: int = 3) -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.uniform(100, 500, (t, 68, 2)).astype(np.float32)


# --------------------------------------------------------------------------- info


def test_info_builtin_json_counts():
    info = info_json("builtin")
    assert set(info) >= INFO_KEYS
    assert info["sequences"] == 70 and info["landmarks"] == 68
    assert info["subjects"] == 20
    assert info["labels"] == {e: 10 for e in EMOTIONS}
    length = info["length"]
    assert 10 <= length["min"] <= length["mean"] <= length["max"] <= 60
    assert info["frames"] == pytest.approx(length["mean"] * 70, abs=0.05)
    assert info["spec"] == "builtin"


def test_info_builtin_ckplus_json_counts():
    info = info_json("builtin:ckplus")
    assert (info["sequences"], info["subjects"]) == (593, 123)
    # CK+'s 327 labelled sequences (anger 45, contempt 18, ...) scaled to 593.
    assert info["labels"] == {
        "anger": 82, "contempt": 33, "disgust": 107, "fear": 45,
        "happiness": 125, "sadness": 51, "surprise": 150,
    }  # fmt: skip
    assert info["length"]["min"] >= 10 and info["length"]["max"] <= 60


def test_info_default_is_builtin_and_seed_is_used():
    r = crowdface("db", "info", "--json")
    assert r.returncode == 0
    seed0 = info_json("builtin")
    assert json.loads(r.stdout) == seed0
    seed3 = info_json("builtin", "--db-seed", "3")
    assert seed3 == info_json("builtin", "--db-seed", "3")
    # Same plan (counts), other draws: the sequence lengths differ.
    assert seed3["seed"] == 3 and seed3["labels"] == seed0["labels"]
    assert (seed3["frames"], seed3["length"]) != (seed0["frames"], seed0["length"])


def test_info_text_is_a_small_table():
    r = crowdface("db", "info")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].split() == ["database", "builtin", "(seed", "0)"]
    assert lines[1].split()[:2] == ["sequences", "70"]
    assert any(line.split()[:1] == ["happiness"] for line in lines)
    assert lines[-1].split() == ["total", "70"]


def test_info_text_reports_skipped_unlabelled_ckplus_sequences(tmp_path):
    root = write_ckplus(tmp_path / "ck", frames())
    lm = root / "Landmarks" / "S006" / "001"
    lm.mkdir(parents=True)
    for k in (1, 2):
        src = root / "Landmarks" / "S005" / "001" / f"S005_001_{k:08d}_landmarks.txt"
        (lm / f"S006_001_{k:08d}_landmarks.txt").write_text(src.read_text())
    r = crowdface("db", "info", "--db", f"ckplus:{root}")
    assert r.returncode == 0, r.stderr
    assert "skipped    1 unlabelled (CK+ sequences without an emotion file" in r.stdout
    assert info_json(f"ckplus:{root}")["skipped"] == {"unlabelled": 1}


def test_info_on_the_real_tracks_folder(real_data):
    info = info_json(f"py-feat:{real_data}")
    assert info["sequences"] == 5 and info["frames"] == 18 + 27 + 18 + 24 + 39
    assert info["labels"] == {"happiness": 3, "sadness": 1, "surprise": 1}
    assert info["label_sources"] == {"emotion columns": 5}
    r = crowdface("db", "info", "--db", f"py-feat:{real_data}")
    assert "skipped    1 unlabelled tracks" in r.stdout
    assert "labels     5 from emotion columns" in r.stdout


def test_db_without_action_prints_help_and_exits_2():
    r = crowdface("db")
    assert r.returncode == 2
    assert "info" in r.stdout and "export" in r.stdout


# --------------------------------------------------------------------------- export


def test_export_ckplus_and_npz_read_back(tmp_path):
    original = info_json("builtin")
    r = crowdface(
        "db",
        "export",
        "--db",
        "builtin",
        "--format",
        "ckplus",
        "--out",
        str(tmp_path / "ck"),
        "--json",
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["sequences"] == 70 and out["format"] == "ckplus"
    assert (tmp_path / "ck" / "Landmarks").is_dir() and (tmp_path / "ck" / "Emotion").is_dir()
    back = info_json(f"ckplus:{tmp_path / 'ck'}")
    assert {k: back[k] for k in INFO_KEYS} == {k: original[k] for k in INFO_KEYS}

    r = crowdface(
        "db",
        "export",
        "--db",
        f"ckplus:{tmp_path / 'ck'}",
        "--format",
        "npz",
        "--out",
        str(tmp_path / "db.npz"),
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("wrote 70 sequences")
    back = info_json(f"npz:{tmp_path / 'db.npz'}")
    assert {k: back[k] for k in INFO_KEYS} == {k: original[k] for k in INFO_KEYS}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ck", "db.npz"], "no temporaries left"


def test_export_refuses_to_replace_a_foreign_folder(tmp_path):
    keep = tmp_path / "mine"
    keep.mkdir()
    (keep / "thesis.tex").write_text("do not lose")
    r = crowdface("db", "export", "--format", "ckplus", "--out", str(keep))
    assert_bad_input(r, str(keep), "refusing to replace")
    assert (keep / "thesis.tex").read_text() == "do not lose"


def test_export_to_an_unwritable_place_is_bad_input(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = crowdface("db", "export", "--format", "ckplus", "--out", str(blocker / "ck"))
    assert_bad_input(r, "--out", "cannot write the export")
    assert blocker.read_text() == "x"


def test_export_needs_format_and_out():
    r = crowdface("db", "export", "--format", "png", "--out", "x")
    assert_bad_input(r, "--format")
    r = crowdface("db", "export", "--format", "npz")
    assert_bad_input(r, "--out")


# --------------------------------------------------------------------------- bad input


def test_bad_missing_folder(tmp_path):
    missing = tmp_path / "no_such_ck"
    assert_bad_input(
        crowdface("db", "info", "--db", f"ckplus:{missing}"), str(missing), "not found"
    )
    assert_bad_input(
        crowdface("db", "info", "--db", f"openface:{missing}"), str(missing), "not found"
    )


def test_bad_landmark_file_with_67_points(tmp_path):
    root = write_ckplus(tmp_path / "ck", frames())
    bad = root / "Landmarks" / "S005" / "001" / "S005_001_00000002_landmarks.txt"
    bad.write_text("".join(bad.read_text().splitlines(keepends=True)[:67]))
    line = assert_bad_input(crowdface("db", "info", "--db", f"ckplus:{root}"), f"{bad}:67:")
    assert "expected 68 landmark lines" in line and "has 67" in line


def test_bad_nan_in_ckplus_landmark_file(tmp_path):
    root = write_ckplus(tmp_path / "ck", frames())
    bad = root / "Landmarks" / "S005" / "001" / "S005_001_00000003_landmarks.txt"
    lines = bad.read_text().splitlines()
    lines[29] = "   3.0000000e+02             nan"
    bad.write_text("\n".join(lines) + "\n")
    line = assert_bad_input(crowdface("db", "info", "--db", f"ckplus:{root}"), f"{bad}:30:")
    assert "landmark 29 is not finite" in line


def test_bad_csv_without_x_columns(tmp_path):
    bad = tmp_path / "attrs.csv"
    bad.write_text("frame, timestamp, confidence\n1, 0.0, 0.9\n")
    line = assert_bad_input(
        crowdface("db", "info", "--db", f"openface:{bad}=happiness"), f"{bad}:1:"
    )
    assert "no landmark columns: expected x_0..x_67" in line


def test_bad_unknown_label_in_a_mapping(tmp_path):
    track = tmp_path / "clip.csv"
    cols = [f"x_{i}" for i in range(68)] + [f"y_{i}" for i in range(68)]
    rows = [",".join(f"{v:.2f}" for v in f.T.ravel()) for f in frames(3)]
    track.write_text(",".join(cols) + "\n" + "\n".join(rows) + "\n")
    mapping = tmp_path / "labels.csv"
    mapping.write_text("file,label\nclip.csv,elation\n")
    line = assert_bad_input(crowdface("db", "info", "--db", f"openface:{mapping}"), f"{mapping}:2:")
    assert "unknown label 'elation'" in line and "happiness" in line
    ymap = tmp_path / "labels.yaml"
    ymap.write_text("clip.csv: elation\n")
    assert_bad_input(
        crowdface("db", "info", "--db", f"openface:{ymap}"), f"{ymap}:1:11:", "elation"
    )
    # The same track with a good mapping loads.
    mapping.write_text("file,label\nclip.csv,Happy\n")
    assert info_json(f"openface:{mapping}")["labels"] == {"happiness": 1}


def test_bad_unknown_spec():
    line = assert_bad_input(crowdface("db", "info", "--db", "ckplsu:/data/ck"), "'ckplsu:/data/ck'")
    for kind in ("builtin", "builtin:ckplus", "ckplus:PATH", "openface:PATH", "npz:PATH"):
        assert kind in line


@pytest.mark.parametrize("seed", ["-1", "x", "1.5"])
def test_bad_seed_names_the_flag(seed):
    r = crowdface("db", "info", "--db-seed", seed)
    assert_bad_input(r, "--db-seed", "non-negative integer")


def test_bad_npz_that_is_text_is_not_called_pickled(tmp_path):
    bad = tmp_path / "db.npz"
    bad.write_text("frame,x_0\n1,2\n")
    line = assert_bad_input(crowdface("db", "info", "--db", f"npz:{bad}"), str(bad))
    assert "not an npz archive (starts with b'frame,')" in line and "pickle" not in line


def test_bad_damaged_npz(tmp_path):
    bad = tmp_path / "db.npz"
    bad.write_bytes(b"PK\x03\x04 broken")
    assert_bad_input(crowdface("db", "info", "--db", f"npz:{bad}"), str(bad))
