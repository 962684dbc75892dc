"""Clip writers: OpenFace-style CSV, npz and JSON; atomic; readable by the CSV loader."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from sim.errors import InputError
from sim.export import (
    openface_header,
    read_clip_npz,
    write_clip,
    write_clip_json,
    write_clip_npz,
    write_openface_csv,
)
from sim.motion.clip import Clip


def _clip(t: int = 12, seed: int = 0) -> Clip:
    rng = np.random.default_rng(seed)
    base = rng.uniform(100, 400, size=(1, 68, 2))
    frames = base + np.linspace(0, 5, t)[:, None, None] * rng.normal(size=(1, 68, 2))
    return Clip(
        frames=frames.astype(np.float32),
        paths={"mouth": np.array([0, 3, 7]), "eyes": np.array([0, 2])},
        end_nodes={"mouth": 7, "eyes": 2},
        label="happiness",
        fps=30.0,
    )


def test_csv_columns_and_values(tmp_path):
    clip = _clip()
    path = write_openface_csv(tmp_path / "c.csv", clip.frames, fps=25.0)
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header == openface_header(68)
    assert header[:5] == ["frame", "face_id", "timestamp", "confidence", "success"]
    assert header[5] == "x_0" and header[5 + 68] == "y_0" and header[-1] == "y_67"
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (12, 5 + 136)
    np.testing.assert_array_equal(data[:, 0], np.arange(1, 13))
    np.testing.assert_allclose(data[:, 2], np.arange(12) / 25.0, atol=1e-4)
    np.testing.assert_allclose(data[:, 5:73], clip.frames[:, :, 0], atol=6e-4)
    np.testing.assert_allclose(data[:, 73:], clip.frames[:, :, 1], atol=6e-4)


def test_csv_reads_back_through_the_openface_loader(tmp_path):
    from sim.data.spec import load_db
    from sim.data.tracks_csv import read_tracks

    clip = _clip(20)
    path = write_clip(tmp_path / "clip.csv", clip)
    (track,) = read_tracks(path)
    np.testing.assert_allclose(track.frames, clip.frames, atol=6e-4)
    db = load_db(f"openface:{path}=happiness")
    assert len(db) == 1 and db.sequences[0].label == "happiness"
    np.testing.assert_allclose(db.sequences[0].frames, clip.frames, atol=6e-4)


def test_npz_round_trip(tmp_path):
    clip = _clip()
    back = read_clip_npz(write_clip_npz(tmp_path / "c.npz", clip))
    np.testing.assert_array_equal(back.frames, clip.frames)
    assert back.label == clip.label and back.fps == clip.fps and back.kind == clip.kind
    assert back.end_nodes == clip.end_nodes
    for r in clip.paths:
        np.testing.assert_array_equal(back.paths[r], clip.paths[r])
    with np.load(tmp_path / "c.npz", allow_pickle=False) as z:  # no pickled objects
        assert z["frames"].dtype == np.float32


def test_json(tmp_path):
    clip = _clip()
    d = json.loads(write_clip_json(tmp_path / "c.json", clip).read_text())
    assert d["label"] == "happiness" and d["n_frames"] == 12 and d["n_landmarks"] == 68
    assert d["paths"]["mouth"] == [0, 3, 7] and d["end_nodes"] == {"mouth": 7, "eyes": 2}
    np.testing.assert_allclose(np.array(d["frames"]), clip.frames, atol=6e-4)


def test_writes_are_atomic_and_leave_no_temp_files(tmp_path):
    target = tmp_path / "c.csv"
    target.write_text("old")
    bad = _clip()
    bad.frames[3, 5, 0] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        write_clip(target, bad)
    assert target.read_text() == "old"
    write_clip(target, _clip())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.csv"]


def test_bad_inputs(tmp_path):
    with pytest.raises(InputError, match=r"unknown clip format '\.txt'"):
        write_clip(tmp_path / "c.txt", _clip())
    with pytest.raises(InputError, match=r"shape \(T, L, 2\)"):
        write_openface_csv(tmp_path / "c.csv", np.zeros((4, 68)), 30)
    with pytest.raises(InputError, match="fps"):
        write_openface_csv(tmp_path / "c.csv", np.zeros((4, 68, 2)), 0)
    (tmp_path / "x.npz").write_bytes(b"not a zip")
    with pytest.raises(InputError, match="x.npz"):
        read_clip_npz(tmp_path / "x.npz")
