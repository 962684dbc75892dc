"""Rig exports: complete OpenFace 2 CSV, Live Link Face CSV, glTF (Khronos validator)."""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

from sim.data.tracks_csv import read_tracks
from sim.errors import InputError
from sim.rig import exports, gltf, livelink, openface_csv, truth
from sim.rig.arkit import ARKIT_52
from sim.rig.take import take_from_raw

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def takes():
    seqs = truth.au_sequences(3, seed=1)
    return [take_from_raw(f"face{i}", s.frames, 30.0) for i, s in enumerate(seqs)]


def _openface_documented() -> list[str]:
    """OpenFace 2.2 FeatureExtraction's columns, written out group by group as its wiki
    (Output-Format) and RecorderCSV list them."""
    cols = ["frame", "face_id", "timestamp", "confidence", "success"]
    cols += [
        "gaze_0_x",
        "gaze_0_y",
        "gaze_0_z",
        "gaze_1_x",
        "gaze_1_y",
        "gaze_1_z",
        "gaze_angle_x",
        "gaze_angle_y",
    ]
    for a in ["x", "y", "X", "Y", "Z"]:
        cols += [f"eye_lmk_{a}_{i}" for i in range(56)]
    cols += ["pose_Tx", "pose_Ty", "pose_Tz", "pose_Rx", "pose_Ry", "pose_Rz"]
    for a in ["x", "y", "X", "Y", "Z"]:
        cols += [f"{a}_{i}" for i in range(68)]
    cols += ["p_scale", "p_rx", "p_ry", "p_rz", "p_tx", "p_ty"] + [f"p_{i}" for i in range(34)]
    r = [
        "01",
        "02",
        "04",
        "05",
        "06",
        "07",
        "09",
        "10",
        "12",
        "14",
        "15",
        "17",
        "20",
        "23",
        "25",
        "26",
        "45",
    ]
    c = [
        "01",
        "02",
        "04",
        "05",
        "06",
        "07",
        "09",
        "10",
        "12",
        "14",
        "15",
        "17",
        "20",
        "23",
        "25",
        "26",
        "28",
        "45",
    ]
    return cols + [f"AU{a}_r" for a in r] + [f"AU{a}_c" for a in c]


def test_openface2_header_is_openfaces_documented_list(takes, tmp_path):
    path = openface_csv.write_openface2_csv(tmp_path / "f.csv", takes[0])
    lines = path.read_text().splitlines()
    assert lines[0].split(", ") == _openface_documented()
    assert len(_openface_documented()) == 714
    assert all(len(line.split(", ")) == 714 for line in lines[1:])
    assert len(lines) == 1 + takes[0].n_frames


def test_openface2_csv_reads_back_through_the_loader(takes, tmp_path):
    path = openface_csv.write_openface2_csv(tmp_path / "f.csv", takes[0])
    (track,) = read_tracks(path)
    assert track.tool == "openface2"
    np.testing.assert_allclose(track.frames, takes[0].frames, atol=0.051)
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    header = path.read_text().splitlines()[0].split(", ")
    r, c = takes[0].openface()
    start = header.index("AU01_r")
    np.testing.assert_allclose(table[:, start : start + 17], r, atol=0.0051)
    np.testing.assert_array_equal(table[:, start + 17 :], c)
    assert np.abs(table[:, header.index("pose_Rz")] - takes[0].head[:, 0]).max() < 6e-4


def test_livelink_csv_has_live_link_faces_columns(takes, tmp_path):
    path = livelink.write_livelink_csv(tmp_path / "l.csv", takes[0], fps=30.0)
    lines = path.read_text().splitlines()
    head = lines[0].split(",")
    expected = [
        "Timecode",
        "BlendShapeCount",
        "EyeBlinkLeft",
        "EyeLookDownLeft",
        "EyeLookInLeft",
        "EyeLookOutLeft",
        "EyeLookUpLeft",
        "EyeSquintLeft",
        "EyeWideLeft",
        "EyeBlinkRight",
        "EyeLookDownRight",
        "EyeLookInRight",
        "EyeLookOutRight",
        "EyeLookUpRight",
        "EyeSquintRight",
        "EyeWideRight",
        "JawForward",
        "JawRight",
        "JawLeft",
        "JawOpen",
        "MouthClose",
        "MouthFunnel",
        "MouthPucker",
        "MouthRight",
        "MouthLeft",
        "MouthSmileLeft",
        "MouthSmileRight",
        "MouthFrownLeft",
        "MouthFrownRight",
        "MouthDimpleLeft",
        "MouthDimpleRight",
        "MouthStretchLeft",
        "MouthStretchRight",
        "MouthRollLower",
        "MouthRollUpper",
        "MouthShrugLower",
        "MouthShrugUpper",
        "MouthPressLeft",
        "MouthPressRight",
        "MouthLowerDownLeft",
        "MouthLowerDownRight",
        "MouthUpperUpLeft",
        "MouthUpperUpRight",
        "BrowDownLeft",
        "BrowDownRight",
        "BrowInnerUp",
        "BrowOuterUpLeft",
        "BrowOuterUpRight",
        "CheekPuff",
        "CheekSquintLeft",
        "CheekSquintRight",
        "NoseSneerLeft",
        "NoseSneerRight",
        "TongueOut",
        "HeadYaw",
        "HeadPitch",
        "HeadRoll",
        "LeftEyeYaw",
        "LeftEyePitch",
        "LeftEyeRoll",
        "RightEyeYaw",
        "RightEyePitch",
        "RightEyeRoll",
    ]
    assert head == expected
    rows = [line.split(",") for line in lines[1:]]
    assert [r[0] for r in rows[:3]] == ["00:00:00:00.000", "00:00:00:01.000", "00:00:00:02.000"]
    assert {r[1] for r in rows} == {"61"}
    values = np.array([[float(v) for v in r[2:]] for r in rows])
    assert values.shape == (takes[0].n_frames, 61)
    assert values[:, :52].min() >= 0 and values[:, :52].max() <= 1
    smile = head.index("MouthSmileLeft") - 2
    shapes = takes[0].arkit()
    np.testing.assert_allclose(
        values[:, smile], shapes[:, ARKIT_52.index("mouthSmileLeft")], atol=1e-7
    )


def test_timecode_counts_frames_within_seconds():
    assert livelink.timecode(np.array([0.0, 1.5, 3661.0 + 7.5 / 30]), 30.0) == [
        "00:00:00:00.000",
        "00:00:01:15.000",
        "01:01:01:07.500",
    ]


def _chunks(data: bytes) -> tuple[dict, bytes]:
    magic, version, total = struct.unpack_from("<4sII", data)
    assert (magic, version, total) == (b"glTF", 2, len(data))
    n, kind = struct.unpack_from("<I4s", data, 12)
    assert kind == b"JSON" and n % 4 == 0
    doc = json.loads(data[20 : 20 + n])
    m, kind2 = struct.unpack_from("<I4s", data, 20 + n)
    assert kind2 == b"BIN\x00"
    return doc, data[28 + n : 28 + n + m]


def test_glb_has_a_mesh_per_character_with_52_named_targets_and_weight_animation(takes):
    data = gltf.glb_bytes(takes)
    doc, binary = _chunks(data)
    assert len(doc["nodes"]) == len(doc["meshes"]) == len(doc["animations"]) == 3
    mesh = doc["meshes"][0]
    assert mesh["extras"]["targetNames"] == list(ARKIT_52)
    assert len(mesh["primitives"][0]["targets"]) == 52
    ch = doc["animations"][1]["channels"][0]
    assert ch["target"] == {"node": 1, "path": "weights"}
    out = doc["accessors"][doc["animations"][1]["samplers"][0]["output"]]
    assert out["count"] == takes[1].n_frames * 52
    assert gltf.glb_bytes(takes) == data  # byte-identical for equal input


def _validator() -> Path | None:
    """A node_modules folder with gltf-validator, installed into a cache if needed."""
    if shutil.which("node") is None:
        return None
    for folder in (
        os.environ.get("GLTF_VALIDATOR_PATH"),
        ROOT / ".ci" / "node_modules",
        Path.home() / ".cache" / "crowdface-node" / "node_modules",
    ):
        if folder and (Path(folder) / "gltf-validator").is_dir():
            return Path(folder)
    if shutil.which("npm") is None:
        return None
    prefix = Path.home() / ".cache" / "crowdface-node"
    prefix.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(
        [
            "npm",
            "install",
            "--silent",
            "--no-audit",
            "--no-fund",
            "--prefix",
            str(prefix),
            "gltf-validator",
        ],
        capture_output=True,
        timeout=240,
    )
    folder = prefix / "node_modules"
    return folder if r.returncode == 0 and (folder / "gltf-validator").is_dir() else None


def test_glb_passes_the_khronos_validator(takes, tmp_path):
    modules = _validator()
    if modules is None:
        pytest.skip("node or the gltf-validator npm package is not available")
    path = gltf.write_glb(tmp_path / "faces.glb", takes)
    r = subprocess.run(
        ["node", str(ROOT / "tests" / "gltf_validate.js"), str(path)],
        capture_output=True,
        text=True,
        env={**os.environ, "NODE_PATH": str(modules)},
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    issues = json.loads(r.stdout)["issues"]
    assert issues["numErrors"] == 0, issues["messages"]
    assert issues["numWarnings"] == 0, issues["messages"]


def test_glb_morph_targets_redraw_the_solved_face(takes):
    """neutral + sum(ARKit weight * target) = the AU re-synthesis (weights <= 1)."""
    from sim.rig import basis as rb
    from sim.rig.aus import resynthesise
    from sim.rig.take import FaceTake

    rng = np.random.default_rng(0)
    w = rng.random((40, rb.K)) * (rng.random((40, rb.K)) < 0.4)
    from sim.rig.arkit import TABLE

    w[:, TABLE.sum(axis=1) == 0] = 0  # AUs ARKit has no shape for (AU25; AU23 beside AU24)
    t0 = takes[0]
    t = FaceTake(
        "x",
        t0.frames[:1].repeat(40, 0),
        t0.neutral,
        w,
        np.zeros(40),
        t0.head[:1].repeat(40, 0),
        np.arange(40) / 30,
    )
    got = t.neutral + np.einsum(
        "ts,sld->tld", t.arkit().astype(np.float64), gltf.shape_targets(t.neutral)
    )
    np.testing.assert_allclose(got, resynthesise(w, t.neutral), atol=1e-4)


def test_a_failed_export_keeps_the_previous_file(takes, tmp_path, monkeypatch):
    path = tmp_path / "f.openface.csv"
    exports.write_file(path, "openface", takes[:1], 30.0)
    before = path.read_bytes()

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savetxt", boom)
    with pytest.raises(OSError, match="disk full"):
        exports.write_file(path, "openface", takes[1:2], 30.0)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary left


def test_export_kinds_and_names_are_checked(takes, tmp_path):
    with pytest.raises(InputError, match="unknown export kind 'fbx'"):
        exports.check_kinds(["gltf", "fbx"])
    assert exports.check_kinds(["aus", "gltf", "aus"]) == ["aus", "gltf"]
    for bad in ("../x", "a/b", ".hidden", "", "CON", "nul.txt", "a:b", "x\x00", "e" * 65):
        with pytest.raises(InputError, match="cannot be a file name"):
            exports.file_name(bad)
    assert exports.file_name("Zoë 2") == "Zoë 2"  # the scene loader's rule, not ASCII only


def test_hostile_or_colliding_take_names_write_nothing(takes, tmp_path):
    import dataclasses

    for names in (["bob", "../evil", "x"], ["bob", "Bob", "x"], ["lpt1", "a", "b"]):
        renamed = [dataclasses.replace(t, name=n) for t, n in zip(takes, names, strict=True)]
        with pytest.raises(InputError, match="file name|case-insensitive"):
            exports.write_exports(tmp_path / "out", ["aus", "openface"], renamed, 30.0)
        assert not (tmp_path / "out").exists() and not (tmp_path / "evil.csv").exists()
    written = exports.write_exports(tmp_path, ["openface", "livelink", "gltf", "aus"], takes, 30.0)
    names = sorted(str(p.relative_to(tmp_path)) for p in written)
    assert names == sorted(
        ["aus.npz", "faces.glb"]
        + [f"{k}/face{i}.csv" for k in ("livelink", "openface") for i in range(3)]
    )
    z = np.load(tmp_path / "aus.npz", allow_pickle=False)
    assert z["au_r"].shape == (3, takes[0].n_frames, 17) and z["arkit"].shape[-1] == 52


def test_glb_size_is_bounded(takes, monkeypatch):
    size = len(gltf.glb_bytes(takes))
    assert 0.8 < gltf.glb_size(takes) / size < 1.25  # the estimate the limit is checked on
    monkeypatch.setattr(gltf, "MAX_GLB_BYTES", size // 2)
    with pytest.raises(InputError, match="would take about .* GiB"):
        gltf.glb_bytes(takes)
