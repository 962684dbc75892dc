"""Learning from a real recording, as a user meets it (subprocess CLI).

No long real recording ships with the project, so the test builds one from the real
py-feat news clips (../shared/data/real, skipped when absent): every clip in turn, with
30 copies of the most neutral row of all clips (by py-feat's own ``Neutral`` score)
before, between and after them. The clip attributes file says which clips carry good
news (``gn``: the actor smiles) and which bad news (``ists``).
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

CLIPS = ("008", "010", "011", "012", "016")
GAP = 30


def crowdface(env, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sim", *args], capture_output=True, text=True, env=env
    )


def assert_bad_input(r: subprocess.CompletedProcess, *fragments: str) -> str:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


def build_long_track(real: Path, out: Path) -> dict[str, tuple[int, int]]:
    """Write the long track; return clip -> (first, last) frame index in it."""
    header, clips, neutral, best = None, {}, None, -1.0
    for c in CLIPS:
        with open(real / f"pyfeat_news_{c}.csv", newline="") as fh:
            rows = list(csv.reader(fh))
        assert header is None or rows[0] == header
        header = rows[0]
        clips[c] = rows[1:]
        k = header.index("Neutral")
        for r in rows[1:]:
            if float(r[k]) > best:
                best, neutral = float(r[k]), r
    fi = header.index("frame")
    out_rows, spans = [], {}

    def put(row: list[str]) -> None:
        row = list(row)
        row[fi] = str(len(out_rows))
        out_rows.append(row)

    for c in CLIPS:
        for _ in range(GAP):
            put(neutral)
        spans[c] = (len(out_rows), len(out_rows) + len(clips[c]) - 1)
        for r in clips[c]:
            put(r)
    for _ in range(GAP):
        put(neutral)
    with open(out, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(out_rows)
    return spans


@pytest.fixture(scope="module")
def long_track(real_data, tmp_path_factory):
    path = tmp_path_factory.mktemp("recording") / "news_take.csv"
    return path, build_long_track(real_data, path)


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    return {**os.environ, "CROWDFACE_CACHE": str(tmp_path_factory.mktemp("cache"))}


@pytest.fixture(scope="module")
def news_class(real_data) -> dict[str, str]:
    with open(real_data / "pyfeat_news_clip_attrs.csv", newline="") as fh:
        return {row["clipN"]: row["class"] for row in csv.DictReader(fh)}


@pytest.fixture(scope="module")
def segmented(env, long_track):
    r = crowdface(env, "db", "segment", str(long_track[0]), "--json")
    assert r.returncode == 0, r.stderr
    (track,) = json.loads(r.stdout)["tracks"]
    return track


def iod(f):
    return np.linalg.norm(f[..., 42:48, :].mean(-2) - f[..., 36:42, :].mean(-2), axis=-1)


def mouth_width(f):
    return np.linalg.norm(f[..., 54, :] - f[..., 48, :], axis=-1) / iod(f)


def eye_opening(f):
    upper, lower = f[..., [37, 38, 43, 44], :], f[..., [41, 40, 47, 46], :]
    return np.linalg.norm(upper - lower, axis=-1).mean(-1) / iod(f)


def test_episodes_are_found_and_labelled_as_the_clip_attributes_say(
    segmented, long_track, news_class
):
    _, spans = long_track
    assert segmented["mode"] == "aus" and segmented["frames"] == 5 * GAP + GAP + 126
    episodes = segmented["episodes"]
    for clip, (first, last) in spans.items():
        inside = [e for e in episodes if first <= e["apex"] <= last]
        smiles = [e for e in inside if e["label"] == "happiness"]
        if news_class[clip] == "gn":  # good news: one smile, starting from neutral
            assert len(smiles) == 1, (clip, inside)
            assert smiles[0]["start"] == first - 1  # the last neutral frame before it
        else:
            assert not smiles, (clip, inside)
    for e in episodes:
        assert e["start"] < e["apex"] <= e["end"]
        assert e["label"] is not None and 0 < e["confidence"] <= 1
    assert {e["label"] for e in episodes} == {"happiness", "surprise"}


def test_write_dir_gives_episode_csvs_and_a_mapping_the_db_reads(env, long_track, tmp_path):
    track, _ = long_track
    out = tmp_path / "episodes"
    r = crowdface(env, "db", "segment", str(track), "--write", str(out), "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    episodes = report["tracks"][0]["episodes"]
    original = track.read_text().splitlines(keepends=True)
    with open(out / "labels.csv", newline="") as fh:
        listed = list(csv.DictReader(fh))
    assert [row["label"] for row in listed] == [e["label"] for e in episodes]
    for row, ep in zip(listed, episodes, strict=True):
        lines = (out / row["file"]).read_text().splitlines(keepends=True)
        assert lines[0] == original[0]  # the header, unmodified
        assert lines[1:] == original[1 + ep["start"] : 2 + ep["end"]]  # rows, unmodified
    info = json.loads(
        crowdface(env, "db", "info", "--db", f"openface:{out / 'labels.csv'}", "--json").stdout
    )
    assert info["labels"] == {"happiness": 2, "surprise": 2}
    assert info["label_sources"] == {"mapping": 4}
    # the cut clips go neutral -> apex -> neutral: cut at the apex, the returns counted
    assert info["dropped_rows"]["return to neutral after the apex"] > 0
    # a second --write onto the same folder refuses and keeps what is there
    again = crowdface(env, "db", "segment", str(track), "--write", str(out))
    assert_bad_input(again, f"--write {out}", "not an empty folder")
    assert (out / "labels.csv").is_file()
    # same track, same bytes
    twin = tmp_path / "twin"
    assert crowdface(env, "db", "segment", str(track), "--write", str(twin)).returncode == 0
    assert sorted(p.name for p in twin.iterdir()) == sorted(p.name for p in out.iterdir())
    for p in out.iterdir():
        assert (twin / p.name).read_bytes() == p.read_bytes()


def test_the_raw_recording_builds_graphs_whose_smile_matches_the_real_ones(
    env, long_track, real_data, news_class, tmp_path
):
    """``--db openface:TRACK.csv`` segments, learns; ``synth --to happiness`` widens the
    mouth within 25% of the real smiles (apex minus the clip's first, most neutral,
    frame: the measure behind the issue's "+0.18 IOD") and ends with open eyes."""
    from sim.data.tracks_csv import read_tracks

    track, spans = long_track
    widen, eyes = [], []
    for clip in (c for c in CLIPS if news_class[c] == "gn"):
        (real,) = read_tracks(real_data / f"pyfeat_news_{clip}.csv")
        widen.append(mouth_width(real.frames[-1]) - mouth_width(real.frames[0]))
        eyes.append(eye_opening(real.frames[-1]))
    real_widen, real_eyes = float(np.mean(widen)), float(np.mean(eyes))
    graphs = tmp_path / "graphs.npz"
    r = crowdface(env, "graph", "build", "--db", f"openface:{track}", "--out", str(graphs))
    assert r.returncode == 0, r.stderr
    out = tmp_path / "smile.csv"
    r = crowdface(env, "synth", "--graphs", str(graphs), "--to", "happiness", "--out", str(out))
    assert r.returncode == 0, r.stderr
    from sim.motion.graphfile import load_graphs
    from sim.motion.synth import Synthesizer

    synth = Synthesizer(load_graphs(graphs), fps=30.0)
    good = []
    for seed in range(5):  # in-process: what ``synth --seed N`` writes (seed 0 checked)
        f = synth.clip("happiness", np.random.default_rng(seed)).frames.astype(np.float64)
        if seed == 0:
            (written,) = read_tracks(out)
            assert np.allclose(written.frames, f, atol=1e-3)
        w = mouth_width(f[-1]) - mouth_width(f[0])
        good.append(
            abs(w - real_widen) <= 0.25 * real_widen and eye_opening(f[-1]) >= 0.75 * real_eyes
        )
    assert sum(good) >= 4, (good, real_widen, real_eyes)


def test_db_check_reports_the_recording(env, long_track):
    track, _ = long_track
    r = crowdface(env, "db", "check", "--db", f"openface:{track}", "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    rows = report["sequences"]
    assert [row["label"] for row in rows] == ["happiness", "happiness", "surprise", "surprise"]
    for row in rows:
        assert row["frames"] >= 2 and row["agrees"] is True
        assert 0 <= row["head_residual_iod"] < 0.2
        assert set(row["apex_iod"]) == {"eyebrows", "eyes", "nose", "mouth", "jaw"}
    smile = report["labels"]["happiness"]
    assert smile["sequences"] == 2 and smile["apex_mean_iod"]["mouth"] > 0.05
    assert smile["apex_std_iod"]["mouth"] >= 0
    text = crowdface(env, "db", "check", "--db", f"openface:{track}").stdout
    assert "per label" in text and "happiness" in text


def test_warning_lines_for_doubtful_clips(env, real_data):
    """A neutral clip labelled as a smile, and a surprise clip whose AUs peak elsewhere:
    one warning line each on stderr, the database still loads, db info counts them."""
    spec = (
        f"openface:{real_data / 'openface1_neutral_100f.csv'}=happiness,"
        f"{real_data / 'pyfeat_news_008.csv'}=happiness,"
        f"{real_data / 'pyfeat_news_016.csv'}=surprise"
    )
    r = crowdface(env, "db", "info", "--db", spec, "--json")
    assert r.returncode == 0, r.stderr
    warnings = [ln for ln in r.stderr.splitlines() if ln]
    assert len(warnings) == 2, r.stderr
    assert warnings[0].startswith("crowdface: warning: ")
    assert "openface1_neutral_100f.csv: clip labelled happiness never leaves neutral" in warnings[0]
    assert "pyfeat_news_016.csv: clip labelled surprise peaks (frame" in warnings[1]
    info = json.loads(r.stdout)
    assert info["warnings"] == {"apex disagrees with label": 1, "never leaves neutral": 1}
    assert info["sequences"] == 3


def test_bad_inputs_exit_2_with_one_line(env, real_data, tmp_path):
    short = tmp_path / "short.csv"
    lines = (real_data / "pyfeat_news_008.csv").read_text().splitlines(keepends=True)
    short.write_text("".join(lines[:6]))
    assert_bad_input(
        crowdface(env, "db", "segment", str(short)), str(short), "too few frames to segment: 5"
    )
    assert_bad_input(
        crowdface(env, "db", "info", "--db", f"openface:{short},segment=on"),
        "too few frames to segment",
    )
    # no AU columns and no labels: nothing to learn from
    bare = tmp_path / "bare.csv"
    with open(real_data / "pyfeat_news_008.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    keep = [i for i, c in enumerate(rows[0]) if c.startswith(("x_", "y_"))]
    with open(bare, "w", newline="") as fh:
        csv.writer(fh).writerows([[r[i] for i in keep] for r in rows])
    assert_bad_input(
        crowdface(env, "db", "info", "--db", f"openface:{bare}"), str(bare), "no label"
    )
    assert_bad_input(
        crowdface(env, "db", "segment", str(bare), "--mode", "aus"), "has no AU intensity columns"
    )
    # thresholds out of range: the flag, or the SPEC option, is named
    assert_bad_input(crowdface(env, "db", "segment", str(bare), "--on", "0"), "--on: expected")
    assert_bad_input(
        crowdface(env, "db", "segment", str(bare), "--neutral", "0.5"), "--neutral: expected"
    )
    assert_bad_input(
        crowdface(env, "db", "info", "--db", f"openface:{bare},segment.max_rotation=200"),
        "segment option max_rotation: expected in (0, 90]",
    )
