"""The CSV loaders on real tracker output (../shared/data/real; skipped when absent)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from sim.data.ckplus import load_ckplus
from sim.data.export import export_ckplus
from sim.data.spec import load_db
from sim.data.tracks_csv import read_tracks
from sim.errors import DatabaseError

#: file -> (tool, rows, label from py-feat's emotion columns), as ../shared/data/real/README.md
TRACKS = {
    "pyfeat_news_008.csv": ("py-feat", 18, "happiness"),
    "pyfeat_news_010.csv": ("py-feat", 27, "happiness"),
    "pyfeat_news_011.csv": ("py-feat", 18, "happiness"),
    "pyfeat_news_012.csv": ("py-feat", 24, "sadness"),
    "pyfeat_news_016.csv": ("py-feat", 39, "surprise"),
    "openface1_neutral_100f.csv": ("openface1", 100, None),
}
NOT_TRACKS = ("pyfeat_neutral_face_68.csv", "pyfeat_news_clip_attrs.csv")


def mouth_ratio(frames: np.ndarray) -> np.ndarray:
    """(T,) mouth width (48 to 54) over the outer eye corner distance (36 to 45)."""
    mouth = np.linalg.norm(frames[:, 54] - frames[:, 48], axis=1)
    eyes = np.linalg.norm(frames[:, 45] - frames[:, 36], axis=1)
    return mouth / eyes


def test_every_csv_in_the_folder_is_known(real_data):
    assert sorted(p.name for p in real_data.glob("*.csv")) == sorted([*TRACKS, *NOT_TRACKS])


@pytest.mark.parametrize("name", sorted(TRACKS))
def test_real_csv_loads(real_data, name):
    tool, rows, label = TRACKS[name]
    (track,) = read_tracks(real_data / name)
    assert track.tool == tool
    assert track.frames.shape == (rows, 68, 2)
    assert track.frames.dtype == np.float32
    assert track.dropped == {}
    assert track.emotion_label == label
    f = track.frames
    # Image coordinates, y down: brows above eyes above the nose tip above the mouth.
    brows, eyes, nose, mouth = (
        f[:, a:b, 1].mean(axis=1) for a, b in ((17, 27), (36, 48), (30, 31), (48, 68))
    )
    assert (brows < eyes).all() and (eyes < nose).all() and (nose < mouth).all()
    # Subject's right (image left) eye corner 36 lies left of 45.
    assert (f[:, 36, 0] < f[:, 45, 0]).all()


@pytest.mark.parametrize("name", [n for n in TRACKS if n.startswith("pyfeat")])
def test_pyfeat_landmarks_lie_inside_the_video_frame(real_data, name):
    with open(real_data / name, newline="") as fh:
        row = next(csv.DictReader(fh))
    width, height = float(row["FrameWidth"]), float(row["FrameHeight"])
    (track,) = read_tracks(real_data / name)
    xs, ys = track.frames[..., 0], track.frames[..., 1]
    assert xs.min() >= 0 and xs.max() <= width
    assert ys.min() >= 0 and ys.max() <= height


@pytest.mark.parametrize("name", ["pyfeat_news_008.csv", "pyfeat_news_010.csv"])
def test_smile_clips_widen_the_mouth(real_data, name):
    (track,) = read_tracks(real_data / name)
    r = mouth_ratio(track.frames)
    assert r[-3:].mean() >= 1.15 * r[:3].mean()


def test_neutral_openface_clip_keeps_its_mouth_width(real_data):
    (track,) = read_tracks(real_data / "openface1_neutral_100f.csv")
    r = mouth_ratio(track.frames)
    assert abs(r[-3:].mean() / r[:3].mean() - 1.0) < 0.05


@pytest.mark.parametrize("name", NOT_TRACKS)
def test_non_track_csv_is_a_clean_error(real_data, name):
    with pytest.raises(DatabaseError, match=rf"{name}:1: no landmark columns"):
        read_tracks(real_data / name)


def test_the_whole_folder_as_one_spec(real_data):
    of1 = real_data / "openface1_neutral_100f.csv"
    db = load_db(f"openface:{real_data},{of1}=neutral")
    assert sorted(s.n_frames for s in db) == sorted(rows for _, rows, _ in TRACKS.values())
    assert db.info()["labels"] == {"neutral": 1, "happiness": 3, "sadness": 1, "surprise": 1}
    assert db.meta["skipped"] == {"CSV files without landmark columns": 2}
    assert db.meta["label_sources"] == {"emotion columns": 5, "spec": 1}
    # Without a label, the OpenFace file found in the folder is skipped and counted.
    db = load_db(f"py-feat:{real_data}")
    assert len(db) == 5
    assert db.meta["skipped"]["unlabelled tracks"] == 1


def test_real_tracks_survive_the_ckplus_round_trip(real_data, tmp_path):
    db = load_db(
        f"openface:{real_data / 'pyfeat_news_008.csv'},{real_data / 'pyfeat_news_012.csv'}"
    )
    back = load_ckplus(export_ckplus(db, tmp_path / "ck"))
    assert [(s.label, s.subject) for s in back] == [(s.label, s.subject) for s in db]
    for a, b in zip(db, back, strict=True):
        np.testing.assert_allclose(b.frames, a.frames, rtol=1.2e-7, atol=0)
