"""Loaders, SPEC strings and writers on small hand-made databases and files."""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.data.ckplus import load_ckplus, read_emotion_file, read_landmark_file
from sim.data.export import export_ckplus, export_npz
from sim.data.labels import CKPLUS_CODES
from sim.data.npzdb import FORMAT_VERSION, load_npz, save_npz
from sim.data.sequence import MotionDB, Sequence
from sim.data.spec import load_db, split_spec
from sim.data.tracks_csv import read_header, read_label_map, read_tracks
from sim.errors import DatabaseError


def face(rng: np.random.Generator, t: int = 5, offset: float = 300.0) -> np.ndarray:
    """A (t, 68, 2) float32 track of plausible pixel coordinates."""
    base = rng.uniform(150.0, 450.0, size=(68, 2))
    drift = np.linspace(0.0, 6.0, t)[:, None, None]
    return (base + drift + rng.normal(0.0, 0.3, (t, 68, 2)) + offset - 300.0).astype(np.float32)


def small_db(seed: int = 1) -> MotionDB:
    rng = np.random.default_rng(seed)
    labels = ["happiness", "sadness", "surprise", "anger", "neutral"]
    seqs = [
        Sequence(face(rng, 3 + i), labels[i], f"S{100 + i // 2:03d}", f"test/{i}") for i in range(5)
    ]
    return MotionDB(seqs, {"spec": "test", "seed": seed, "image_size": (640, 490)})


# --------------------------------------------------------------------------- CK+


def write_landmarks(path: Path, frame: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(f"{x:16.7e}{y:16.7e}\n" for x, y in frame.tolist()))


def write_ckplus_seq(root: Path, subject: str, seq: str, frames, code=None, names=None):
    for k, frame in enumerate(frames, start=1):
        name = names[k - 1] if names else f"{k:08d}"
        write_landmarks(
            root / "Landmarks" / subject / seq / f"{subject}_{seq}_{name}_landmarks.txt", frame
        )
    if code is not None:
        em = root / "Emotion" / subject / seq
        em.mkdir(parents=True, exist_ok=True)
        (em / f"{subject}_{seq}_{len(frames):08d}_emotion.txt").write_text(f"   {code:.7e}\n")


def test_ckplus_reads_labels_subjects_and_frame_order(tmp_path):
    rng = np.random.default_rng(0)
    a, b, c = face(rng, 4), face(rng, 3), face(rng, 2)
    # Unpadded numbers: 9 must come before 10 (numeric, not lexicographic order).
    write_ckplus_seq(tmp_path, "S005", "001", a, code=5, names=["8", "9", "10", "11"])
    write_ckplus_seq(tmp_path, "S005", "002", b, code=6)
    write_ckplus_seq(tmp_path, "S010", "001", c, code=None)  # unlabelled: skipped
    db = load_ckplus(tmp_path)
    assert [(s.subject, s.label, s.n_frames) for s in db] == [
        ("S005", "happiness", 4),
        ("S005", "sadness", 3),
    ]
    np.testing.assert_allclose(db.sequences[0].frames, a, rtol=1e-7)
    assert db.meta["skipped"] == {"unlabelled": 1}
    assert db.meta["spec"] == f"ckplus:{tmp_path}"
    # Pointing at ROOT/Landmarks reads the same database.
    assert load_ckplus(tmp_path / "Landmarks").content_hash() == db.content_hash()


@pytest.mark.parametrize("code", sorted(CKPLUS_CODES))
def test_ckplus_emotion_codes(tmp_path, code):
    f = tmp_path / "S005_001_00000011_emotion.txt"
    f.write_text(f"   {float(code):.7e}\n")
    assert read_emotion_file(f) == CKPLUS_CODES[code]


@pytest.mark.parametrize("text", ["   8.0000000e+00\n", "2.5\n", "happy\n", "", "1 2\n"])
def test_ckplus_bad_emotion_file(tmp_path, text):
    f = tmp_path / "S005_001_00000011_emotion.txt"
    f.write_text(text)
    with pytest.raises(DatabaseError, match=r"_emotion\.txt.*(emotion code|fields)"):
        read_emotion_file(f)


def test_ckplus_landmark_file_with_67_points_names_file_and_line(tmp_path):
    f = tmp_path / "S005_001_00000001_landmarks.txt"
    write_landmarks(f, face(np.random.default_rng(0), 1)[0][:67])
    with pytest.raises(DatabaseError, match=r"S005_001_00000001_landmarks\.txt:67: .*68.* 67"):
        read_landmark_file(f)


def test_ckplus_landmark_file_with_nan_names_the_line(tmp_path):
    f = tmp_path / "S005_001_00000001_landmarks.txt"
    write_landmarks(f, face(np.random.default_rng(0), 1)[0])
    lines = f.read_text().splitlines()
    lines[11] = "   nan   2.0000000e+02"
    f.write_text("\n".join(lines) + "\n")
    with pytest.raises(DatabaseError, match=r"landmarks\.txt:12: landmark 11 is not finite"):
        read_landmark_file(f)


@pytest.mark.parametrize(
    ("line", "match"),
    [("1.0 2.0 3.0", "found 3 field"), ("1.0 abc", "expected two numbers"), ("5", "found 1")],
)
def test_ckplus_malformed_landmark_lines(tmp_path, line, match):
    f = tmp_path / "x_00000001_landmarks.txt"
    write_landmarks(f, face(np.random.default_rng(0), 1)[0])
    lines = f.read_text().splitlines()
    lines[3] = line
    f.write_text("\n".join(lines) + "\n")
    with pytest.raises(DatabaseError, match=rf"landmarks\.txt:4: .*{match}"):
        read_landmark_file(f)


def test_ckplus_too_many_lines(tmp_path):
    f = tmp_path / "x_00000001_landmarks.txt"
    write_landmarks(f, np.full((69, 2), 100.0))
    with pytest.raises(DatabaseError, match=r"landmarks\.txt:69: more than 68"):
        read_landmark_file(f)


def test_ckplus_missing_or_wrong_folder(tmp_path):
    with pytest.raises(DatabaseError, match="CK\\+ folder not found"):
        load_ckplus(tmp_path / "nope")
    with pytest.raises(DatabaseError, match="expected a Landmarks/ folder"):
        load_ckplus(tmp_path)
    write_ckplus_seq(tmp_path, "S005", "001", face(np.random.default_rng(0), 3), code=None)
    with pytest.raises(DatabaseError, match="no labelled sequences found \\(1 sequences"):
        load_ckplus(tmp_path)


def test_ckplus_single_frame_sequence_is_an_error(tmp_path):
    write_ckplus_seq(tmp_path, "S005", "001", face(np.random.default_rng(0), 1), code=3)
    with pytest.raises(DatabaseError, match="S005/001: expected at least 2 frames"):
        load_ckplus(tmp_path)


# --------------------------------------------------------------------------- export


def test_ckplus_round_trip_to_text_precision(tmp_path):
    db = small_db()
    out = export_ckplus(db, tmp_path / "ck")
    back = load_ckplus(out)
    assert [(s.label, s.subject, s.n_frames) for s in back] == [
        (s.label, s.subject, s.n_frames) for s in db
    ]
    for a, b in zip(db, back, strict=True):
        # %16.7e keeps 8 significant digits: relative error <= 5e-8 (+ float32 rounding).
        np.testing.assert_allclose(b.frames, a.frames, rtol=1.2e-7, atol=0)
    assert not list(tmp_path.glob(".ck.*")), "no temporary folder left behind"


def test_export_rejects_reversed_copies_in_ckplus(tmp_path):
    db = small_db()
    db.sequences[0].reversed = True
    with pytest.raises(DatabaseError, match="cannot mark reversed copies"):
        export_ckplus(db, tmp_path / "ck")
    assert not (tmp_path / "ck").exists()


def test_export_failure_keeps_the_existing_output(tmp_path, monkeypatch):
    out = export_ckplus(small_db(1), tmp_path / "ck")
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    before_db = load_ckplus(out)

    calls = {"n": 0}
    real = Path.write_text

    def failing_write(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 7:
            raise OSError("disk full")
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", failing_write)
    with pytest.raises(OSError, match="disk full"):
        export_ckplus(small_db(2), out)
    monkeypatch.undo()
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before
    assert load_ckplus(out).content_hash() == before_db.content_hash()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ck"]


def test_export_replaces_a_ckplus_folder_but_not_other_folders(tmp_path):
    out = export_ckplus(small_db(1), tmp_path / "ck")
    export_ckplus(small_db(2), out)
    assert load_ckplus(out).content_hash() != small_db(1).content_hash()
    other = tmp_path / "precious"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    with pytest.raises(DatabaseError, match="refusing to replace"):
        export_ckplus(small_db(), other)
    assert (other / "notes.txt").read_text() == "keep me"


def test_npz_round_trip_is_exact(tmp_path):
    db = small_db()
    db.sequences[1].reversed = True
    db.meta["mean_neutral"] = np.arange(136, dtype=np.float32).reshape(68, 2)
    path = export_npz(db, tmp_path / "db.npz")
    back = load_npz(path)
    assert back.content_hash() == db.content_hash()
    for a, b in zip(db, back, strict=True):
        assert a.frames.dtype == b.frames.dtype == np.float32
        assert np.array_equal(a.frames, b.frames)
        assert (a.label, a.subject, a.source, a.reversed) == (
            b.label,
            b.subject,
            b.source,
            b.reversed,
        )
    assert back.meta["image_size"] == (640, 490)
    assert back.meta["seed"] == 1
    assert back.meta["origin"] == "test"
    assert np.array_equal(back.meta["mean_neutral"], db.meta["mean_neutral"])
    # A folder as --out gets motiondb.npz, and npz:FOLDER reads it.
    export_npz(db, tmp_path / "dir")
    assert load_db(f"npz:{tmp_path / 'dir'}").content_hash() == db.content_hash()


def _save_raw(path: Path, **arrays) -> Path:
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


def _good_arrays(tmp_path: Path) -> dict:
    p = tmp_path / "good.npz"
    save_npz(small_db(), p)
    with np.load(p) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"labels": np.array([None] * 5, dtype=object)}, "pickled objects, which are never loaded"),
        ({"version": np.array(FORMAT_VERSION + 1)}, "version 2 is not supported"),
        ({"format": np.array("other")}, "expected format"),
        ({"lengths": np.array([3, 4, 5, 6, 8])}, "do not match the sequence lengths"),
        ({"labels": np.array(["joy"] * 5)}, "sequence 0 .*unknown label 'joy'"),
        ({"frames": None}, "missing key\\(s\\) frames"),
    ],
)
def test_npz_bad_contents_are_clean_errors(tmp_path, change, match):
    arrays = _good_arrays(tmp_path)
    for k, v in change.items():
        if v is None:
            del arrays[k]
        else:
            arrays[k] = v
    p = _save_raw(tmp_path / "bad.npz", **arrays)
    with pytest.raises(DatabaseError, match=rf"bad\.npz: .*{match}"):
        load_npz(p)


def test_npz_damaged_files_are_clean_errors(tmp_path):
    good = tmp_path / "good.npz"
    save_npz(small_db(), good)
    truncated = tmp_path / "trunc.npz"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"this is not a zip file at all" * 10)
    single = tmp_path / "single.npz"
    with open(single, "wb") as fh:
        np.save(fh, np.zeros(3))
    pickled = tmp_path / "pickled.npz"
    pickled.write_bytes(pickle.dumps({"frames": [1, 2, 3]}))
    for p in (truncated, garbage, single, pickled):
        with pytest.raises(DatabaseError, match=rf"{p.name}: "):
            load_npz(p)
    with pytest.raises(DatabaseError, match="pickled objects, which are never loaded"):
        load_npz(pickled)
    with pytest.raises(DatabaseError, match="npz database not found"):
        load_npz(tmp_path / "absent.npz")
    assert zipfile.is_zipfile(good)


# --------------------------------------------------------------------------- CSV


def openface_csv(
    path: Path, frames: np.ndarray, *, version: int = 2, success=None, faces=None, extra=None
) -> Path:
    """Write frames as OpenFace FeatureExtraction does (", "-separated header)."""
    t = len(frames)
    head = ["frame", "face_id", "timestamp", "confidence", "success"]
    if version == 1:
        head.remove("face_id")
    cols = head + ["pose_Tx"] + [f"x_{i}" for i in range(68)] + [f"y_{i}" for i in range(68)]
    cols += [f"X_{i}" for i in range(3)] + [f"eye_lmk_x_{i}" for i in range(2)]
    cols += list(extra or {})
    lines = [", ".join(cols)]
    for k in range(t):
        ok = 1 if success is None else success[k]
        fid = 0 if faces is None else faces[k]
        vals = [str(k + 1)] + ([] if version == 1 else [str(fid)])
        vals += [f"{k / 30:.3f}", "0.98", str(ok), "1.5"]
        vals += [f"{v:.3f}" for v in frames[k, :, 0]] + [f"{v:.3f}" for v in frames[k, :, 1]]
        vals += ["9.9"] * 5 + [str(v[k]) for v in (extra or {}).values()]
        lines.append(", ".join(vals))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_openface2_strips_header_spaces_and_drops_failed_frames(tmp_path):
    frames = face(np.random.default_rng(3), 6)
    frames_failed = frames.copy()
    frames_failed[2] = 0.0  # OpenFace writes zeros when tracking fails
    p = openface_csv(tmp_path / "clip.csv", frames_failed, success=[1, 1, 0, 1, 1, 1])
    (track,) = read_tracks(p)
    assert track.tool == "openface2"
    assert track.frames.shape == (5, 68, 2)
    np.testing.assert_allclose(track.frames, frames[[0, 1, 3, 4, 5]], atol=6e-4)
    assert track.dropped == {"success=0": 1}


def test_openface1_has_no_face_id(tmp_path):
    p = openface_csv(tmp_path / "of1.csv", face(np.random.default_rng(4), 4), version=1)
    (track,) = read_tracks(p)
    assert track.tool == "openface1"
    assert track.frames.shape == (4, 68, 2)


def test_openface2_multi_face_file_gives_one_track_per_face(tmp_path):
    rng = np.random.default_rng(5)
    frames = np.concatenate([face(rng, 3, 200.0), face(rng, 3, 400.0)])
    p = openface_csv(tmp_path / "multi.csv", frames, faces=[0, 1, 0, 1, 0, 1])
    tracks = read_tracks(p)
    assert [t.face for t in tracks] == ["0", "1"]
    np.testing.assert_allclose(tracks[1].frames, frames[[1, 3, 5]], atol=6e-4)
    db = load_db(f"openface:{p}=fear")
    assert [s.subject for s in db] == ["multi#face0", "multi#face1"]


def pyfeat_csv(path: Path, frames: np.ndarray, emotions: dict, nan_rows=(), order=None) -> Path:
    t = len(frames)
    cols = ["FaceRectX", "FaceScore"] + [f"x_{i}" for i in range(68)]
    cols += [f"y_{i}" for i in range(68)] + ["AU01"] + list(emotions) + ["input", "frame"]
    lines = [",".join(cols)]
    for k in order if order is not None else range(t):
        xy = ["" if k in nan_rows else f"{v!r}" for v in frames[k].T.ravel().tolist()]
        emo = ["" if v[k] is None else str(v[k]) for v in emotions.values()]
        lines.append(",".join(["10.0", "0.99", *xy, "0.5", *emo, "clip.mp4", str(2 * k)]))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_pyfeat_nan_rows_dropped_sorted_by_frame_and_labelled_by_emotions(tmp_path):
    frames = face(np.random.default_rng(6), 6)
    emotions = {
        "Anger": [0.1] * 6,
        "Happy": [0.1, 0.1, 0.2, 0.2, 0.1, 0.1],
        "Sad": [0.0, 0.0, 0.1, 0.6, None, 0.8],  # a missing score is ignored, not fatal
        "Neutral": [0.8, 0.8, 0.6, 0.1, 0.1, 0.1],
    }
    p = pyfeat_csv(tmp_path / "pf.csv", frames, emotions, nan_rows={1}, order=[3, 0, 1, 2, 5, 4])
    (track,) = read_tracks(p)
    assert track.tool == "py-feat"
    assert track.dropped == {"no face": 1}
    assert np.array_equal(track.frames, frames[[0, 2, 3, 4, 5]])
    assert track.emotion_label == "sadness"
    db = load_db(f"py-feat:{p}")
    assert db.sequences[0].label == "sadness"
    assert db.meta["label_sources"] == {"emotion columns": 1}
    # A label in the SPEC beats the emotion columns.
    assert load_db(f"openface:{p}=Happy").sequences[0].label == "happiness"


def test_csv_without_landmark_columns(tmp_path):
    p = tmp_path / "attrs.csv"
    p.write_text("clipN,class\n001,gn\n")
    with pytest.raises(DatabaseError, match=r"attrs\.csv:1: no landmark columns: expected x_0"):
        read_tracks(p)
    with pytest.raises(DatabaseError, match=r"attrs\.csv:1: no landmark columns"):
        load_db(f"openface:{p}=happiness")


def test_csv_missing_some_landmark_columns(tmp_path):
    p = openface_csv(tmp_path / "clip.csv", face(np.random.default_rng(0), 3))
    lines = p.read_text().splitlines()
    lines[0] = lines[0].replace(" x_67,", " xx_67,")
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(DatabaseError, match=r"clip\.csv:1: missing 1 landmark column\(s\): x_67"):
        read_tracks(p)


def test_csv_bad_value_and_bad_width_name_the_line(tmp_path):
    p = openface_csv(tmp_path / "clip.csv", face(np.random.default_rng(0), 4))
    lines = p.read_text().splitlines()
    fields = lines[2].split(", ")
    fields[10] = "oops"  # x_4 (5 OpenFace columns + pose_Tx come first)
    lines[2] = ", ".join(fields)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(DatabaseError, match=r"clip\.csv:3: column x_4: expected a number"):
        read_tracks(p)
    lines[2] = lines[1]
    lines[3] = lines[3] + ", 1.0"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(DatabaseError, match=r"clip\.csv:4: expected \d+ fields .*found \d+"):
        read_tracks(p)


def test_csv_with_too_few_usable_frames(tmp_path):
    p = openface_csv(tmp_path / "c.csv", face(np.random.default_rng(0), 3), success=[0, 1, 0])
    with pytest.raises(DatabaseError, match=r"c\.csv: fewer than 2 usable frames .*2 success=0"):
        read_tracks(p)


def test_unlabelled_openface_track_is_an_error(tmp_path):
    p = openface_csv(tmp_path / "clip.csv", face(np.random.default_rng(0), 3))
    with pytest.raises(DatabaseError, match=r"clip\.csv: no label .*clip\.csv=LABEL"):
        load_db(f"openface:{p}")


def test_per_file_labels_in_the_spec(tmp_path):
    rng = np.random.default_rng(7)
    a = openface_csv(tmp_path / "a.csv", face(rng, 3))
    b = openface_csv(tmp_path / "b.csv", face(rng, 4), version=1)
    db = load_db(f"openface:{a}=happiness, {b}=Sad")
    assert [(s.label, s.subject, s.n_frames) for s in db] == [
        ("happiness", "a", 3),
        ("sadness", "b", 4),
    ]
    assert db.meta["spec"].startswith("openface:")
    with pytest.raises(DatabaseError, match="unknown label 'joy' in .*=joy"):
        load_db(f"openface:{a}=joy")


def test_mapping_files_csv_and_yaml_relative_to_the_mapping(tmp_path):
    rng = np.random.default_rng(8)
    clips = tmp_path / "clips"
    clips.mkdir()
    openface_csv(clips / "a.csv", face(rng, 3))
    openface_csv(clips / "b.csv", face(rng, 3))
    (tmp_path / "labels.csv").write_text(
        "file,label,subject\nclips/a.csv,anger,P1\nclips/b.csv,fear,\n"
    )
    (tmp_path / "labels.yaml").write_text(
        "clips/a.csv: {label: disgust, subject: P2}\nclips/b.csv: surprise\n"
    )
    db = load_db(f"openface:{tmp_path / 'labels.csv'}")
    assert [(s.label, s.subject) for s in db] == [("anger", "P1"), ("fear", "b")]
    db = load_db(f"openface:{tmp_path / 'labels.yaml'}")
    assert [(s.label, s.subject) for s in db] == [("disgust", "P2"), ("surprise", "b")]
    assert db.meta["label_sources"] == {"mapping": 2}
    with pytest.raises(DatabaseError, match=r"labels\.yaml:1:.*conflicting labels for a\.csv"):
        load_db(f"openface:{tmp_path / 'labels.csv'},{tmp_path / 'labels.yaml'}")


@pytest.mark.parametrize(
    ("name", "text", "match"),
    [
        (
            "m.csv",
            "file,label\nclips/a.csv,happy\nclips/a.csv,joy\n",
            r"m\.csv:3: unknown label 'joy'",
        ),
        ("m.yaml", "clips/a.csv: joy\n", r"m\.yaml:1:14: unknown label 'joy'"),
        ("m.yaml", "clips/a.csv: {label: joy}\n", r"m\.yaml:1:22: unknown label 'joy'"),
        ("m.yaml", "clips/a.csv: {label: fear, mood: 3}\n", r"m\.yaml:1:28: .*unknown key 'mood'"),
        ("m.csv", "file,label\nclips/zz.csv,fear\n", r"m\.csv:2: listed file not found: clips/zz"),
        ("m.yaml", "- a\n", r"m\.yaml: expected a mapping of track files"),
    ],
)
def test_bad_mapping_files(tmp_path, name, text, match):
    (tmp_path / "clips").mkdir()
    openface_csv(tmp_path / "clips" / "a.csv", face(np.random.default_rng(0), 3))
    (tmp_path / name).write_text(text)
    with pytest.raises(DatabaseError, match=match):
        read_label_map(tmp_path / name)
    with pytest.raises(DatabaseError, match=match):
        load_db(f"openface:{tmp_path / name}")


def test_spreadsheet_byte_order_marks_are_skipped(tmp_path):
    rng = np.random.default_rng(10)
    track = openface_csv(tmp_path / "a.csv", face(rng, 3))
    track.write_bytes(b"\xef\xbb\xbf" + track.read_bytes())
    (tmp_path / "labels.csv").write_bytes(b"\xef\xbb\xbffile,label\na.csv,fear\n")
    db = load_db(f"openface:{tmp_path / 'labels.csv'}")
    assert [(s.label, s.n_frames) for s in db] == [("fear", 3)]
    assert read_header(track)[0] == "frame"  # not "\ufeffframe"


def test_folder_of_csvs_uses_its_mapping_and_skips_the_rest(tmp_path):
    rng = np.random.default_rng(9)
    openface_csv(tmp_path / "a.csv", face(rng, 3))
    openface_csv(tmp_path / "b.csv", face(rng, 3))  # unlabelled: skipped
    emo = {"Happy": [0.9] * 4, "Sad": [0.1] * 4}
    pyfeat_csv(tmp_path / "c.csv", face(rng, 4), emo)  # emotion columns
    (tmp_path / "notes.csv").write_text("clip,comment\na,fine\n")  # not a track
    (tmp_path / "labels.yaml").write_text("a.csv: contempt\n")
    db = load_db(f"openface:{tmp_path}")
    assert [(Path(s.source).name, s.label) for s in db] == [
        ("a.csv", "contempt"),
        ("c.csv", "happiness"),
    ]
    assert db.meta["skipped"] == {
        "CSV files without landmark columns": 1,
        "unlabelled tracks": 1,
    }
    # A label on the folder labels its unlabelled tracks; the mapping still counts less.
    db = load_db(f"openface:{tmp_path}=neutral")
    assert [s.label for s in db] == ["neutral", "neutral", "neutral"]


# --------------------------------------------------------------------------- SPEC


def test_spec_kinds_aliases_and_unknown_kinds(tmp_path):
    assert split_spec("builtin") == ("builtin", "")
    assert split_spec("builtin:ckplus") == ("builtin", "ckplus")
    assert split_spec("py-feat:a.csv") == ("openface", "a.csv")
    assert split_spec("PyFeat:a.csv") == ("openface", "a.csv")
    assert split_spec(" npz:/x/y.npz ") == ("npz", "/x/y.npz")
    for bad in ("ckplsu:/data", "frobnicate", ""):
        with pytest.raises(
            DatabaseError,
            match="unknown database SPEC .*builtin, builtin:ckplus, ckplus:PATH, openface:.*npz:",
        ):
            load_db(bad)
    with pytest.raises(DatabaseError, match="unknown built-in database 'builtin:huge'"):
        load_db("builtin:huge")
    for bare in ("ckplus:", "npz", "openface: "):
        with pytest.raises(DatabaseError, match="names no path"):
            load_db(bare)


def test_bare_paths_are_read_by_what_they_are(tmp_path):
    db = small_db()
    ck = export_ckplus(db, tmp_path / "ck")
    npz = export_npz(db, tmp_path / "db.npz")
    assert split_spec(str(ck)) == ("ckplus", str(ck))
    assert split_spec(str(npz)) == ("npz", str(npz))
    assert load_db(str(npz)).content_hash() == db.content_hash()


def test_builtin_specs_use_the_seed():
    a, b, c = load_db("builtin", seed=0), load_db("builtin", seed=0), load_db("builtin", seed=1)
    assert a.content_hash() == b.content_hash() != c.content_hash()
    assert a.meta["spec"] == "builtin"


def test_builtin_to_ckplus_folder_round_trip(tmp_path):
    db = load_db("builtin")
    back = load_db(f"ckplus:{export_ckplus(db, tmp_path / 'ck')}")
    assert len(back) == len(db)
    by_key = {}
    for s in back:
        by_key.setdefault(s.subject, []).append(s)
    seen: dict[str, int] = {}
    for s in db:
        i = seen[s.subject] = seen.get(s.subject, -1) + 1
        r = by_key[s.subject][i]
        assert (r.label, r.n_frames) == (s.label, s.n_frames)
        np.testing.assert_allclose(r.frames, s.frames, rtol=1.2e-7, atol=0)
    assert back.info()["labels"] == db.info()["labels"]


# --------------------------------------------------------------------------- properties

sequences_strategy = st.lists(
    st.tuples(
        st.integers(2, 5),
        st.sampled_from(sorted(CKPLUS_CODES.values())),
        st.sampled_from(["S005", "S010", "P1", "a-b"]),
        st.floats(-1e4, 1e4, width=32),
        st.integers(0, 2**32 - 1),
    ),
    min_size=1,
    max_size=4,
)


def _db_of(spec: list) -> MotionDB:
    seqs = []
    for t, label, subject, scale, seed in spec:
        rng = np.random.default_rng(seed)
        frames = (rng.standard_normal((t, 68, 2)) * scale).astype(np.float32)
        seqs.append(Sequence(frames, label, subject, "prop"))
    return MotionDB(seqs, {"spec": "prop"})


@settings(max_examples=25, deadline=None)
@given(sequences_strategy)
def test_round_trips_hold_for_any_database(tmp_path_factory, spec):
    db = _db_of(spec)
    tmp = tmp_path_factory.mktemp("rt")
    assert load_npz(export_npz(db, tmp / "db.npz")).content_hash() == db.content_hash()
    back = load_ckplus(export_ckplus(db, tmp / "ck"))
    # The CK+ loader orders by subject folder, then sequence number.
    expected = sorted(enumerate(db.sequences), key=lambda p: (p[1].subject, p[0]))
    assert [(s.subject, s.label) for s in back] == [(s.subject, s.label) for _, s in expected]
    for (_, a), b in zip(expected, back, strict=True):
        np.testing.assert_allclose(b.frames, a.frames, rtol=1.2e-7, atol=0)
