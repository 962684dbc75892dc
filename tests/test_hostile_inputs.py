"""A corpus of hostile and broken inputs: every one is exit 2, one line, no traceback,
and nothing on disk changes (no file outside the output folder, nor the output folder).

Cases run in-process through ``sim.cli.main`` (what is tested is the command's
handling, not process start-up); a few representative ones also through a subprocess.
The sandbox puts ``--out`` four folders deep, so a name like ``../../../../victim``
that escaped would land inside the sandbox, where the snapshot sees it.
"""

from __future__ import annotations

import gzip
import io
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fakes import graph_cache

from sim.cli import main

ROOT = Path(__file__).resolve().parents[1]
OUT = "a/b/c/d/out"

BASE = """\
seed: 1
duration: {duration}
mindmaps:
  {mmkey}: {{stimuli: {{gift: {{happiness: 0.5}}}},
    actions: {{smile: {{emotion: happiness, weight: 0.3}}}}}}
characters:
  - {{name: {bob}, mindmap: {mmkey}, personality: {{happiness: 0.2}}}}
  - {{name: alice, mindmap: {mmkey}, position: [1, 0], personality: {{}}}}
{crowds}events:
  - {{at: {at}, stimulus: gift, from: alice, to: {to}}}
{extra}"""


def scene(**kw: str) -> str:
    values = {
        "duration": "1s",
        "mmkey": "m",
        "bob": "bob",
        "crowds": "",
        "at": "0.5s",
        "to": "bob",
        "extra": "",
    }
    values.update(kw)
    return BASE.format(**values)


def deep(n: int, open_: str, close: str) -> str:
    return open_ * n + close * n


def npz_bytes(**arrays: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def good_db_arrays() -> dict[str, np.ndarray]:
    frames = np.random.default_rng(0).uniform(100, 300, (20, 68, 2)).astype(np.float32)
    return {
        "format": np.array("crowdface-motiondb"),
        "version": np.array(1),
        "frames": frames,
        "lengths": np.array([10, 10]),
        "labels": np.array(["happiness", "anger"]),
        "subjects": np.array(["S1", "S2"]),
        "sources": np.array(["a", "b"]),
        "reversed": np.array([False, False]),
        "meta": np.array("{}"),
    }


def forged_header_npz() -> bytes:
    """A valid npz whose frames.npy header claims 1e11 x 68 x 2 float32."""
    data = npz_bytes(**good_db_arrays())
    src = zipfile.ZipFile(io.BytesIO(data))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            body = src.read(info)
            if info.filename == "frames.npy":
                head = np.lib.format.header_data_from_array_1_0(np.zeros((1, 68, 2), "<f4"))
                head["shape"] = (10**11, 68, 2)
                h = io.BytesIO()
                np.lib.format.write_array_header_1_0(h, head)
                body = h.getvalue() + body[-1000:]
            dst.writestr(info.filename, body)
    return out.getvalue()


def corrupt_deflate_npz() -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for key, value in good_db_arrays().items():
            b = io.BytesIO()
            np.lib.format.write_array(b, value)
            zf.writestr(f"{key}.npy", b.getvalue())
    data = bytearray(buf.getvalue())
    at = data.find(b"frames.npy") + 40  # inside the deflate stream of frames
    data[at : at + 64] = b"\xff" * 64
    return bytes(data)


def openface_csv(rows: list[str]) -> str:
    cols = ["frame", "success"] + [f"x_{i}" for i in range(68)] + [f"y_{i}" for i in range(68)]
    return ", ".join(cols) + "\n" + "".join(r + "\n" for r in rows)


ROW = "1, 1, " + ", ".join(["100"] * 136)
BOMB = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + "".join(
    f"{c}: &{c} [{', '.join(['*' + p] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi", strict=True)
)

# (id, files {relative path: text or bytes}, argv); "S" is the scene written as s.yaml
RUN = ["run", "s.yaml", "--out", OUT]
CASES: list[tuple[str, dict[str, str | bytes], list[str]]] = [
    # 1. names become paths
    ("name-traversal", {"s.yaml": scene(bob='"../../../../victim"')}, [*RUN, "--csv"]),
    ("name-slash", {"s.yaml": scene(bob='"a/b"')}, [*RUN, "--csv"]),
    ("name-empty", {"s.yaml": scene(bob='""')}, [*RUN, "--csv"]),
    ("name-backslash", {"s.yaml": scene(bob='"a\\\\b"')}, RUN),
    ("name-dotdot", {"s.yaml": scene(bob='".."')}, RUN),
    ("name-hidden", {"s.yaml": scene(bob='".bashrc"')}, RUN),
    ("name-device", {"s.yaml": scene(bob="CON")}, RUN),
    ("name-device-ext", {"s.yaml": scene(bob="nul.txt")}, RUN),
    ("name-control", {"s.yaml": scene(bob='"a\\tb"')}, RUN),
    ("name-nul", {"s.yaml": scene(bob='"a\\0b"')}, RUN),
    ("name-newline", {"s.yaml": scene(bob='"a\\nb"')}, RUN),
    ("name-too-long", {"s.yaml": scene(bob="x" * 300)}, RUN),
    ("name-colon", {"s.yaml": scene(bob='"c:evil"')}, RUN),
    ("name-trailing-dot", {"s.yaml": scene(bob='"bob."')}, RUN),
    ("name-not-a-string", {"s.yaml": scene(bob="[1, 2]")}, RUN),
    ("scene-name-traversal", {"s.yaml": scene(extra='name: "../../../../victim"\n')}, RUN),
    ("scene-name-slash", {"s.yaml": scene(extra='name: "x/y"\n')}, [*RUN, "--render", "png"]),
    ("scene-stem-hidden", {".s.yaml": scene()}, ["run", ".s.yaml", "--out", OUT]),
    (
        "crowd-name-traversal",
        {
            "s.yaml": scene(
                crowds='crowds: [{name: "../up", count: 2, mindmap: m, personality: {}}]\n'
            )
        },
        RUN,
    ),
    ("mindmap-key-slash", {"s.yaml": scene(mmkey='"m/x"')}, RUN),
    (
        "mindmap-own-name",
        {"s.yaml": scene(mmkey="m").replace("{stimuli:", '{name: "../x", stimuli:', 1)},
        RUN,
    ),
    # 7. names collide
    (
        "member-collision",
        {
            "s.yaml": scene(
                bob="mob-001",
                crowds="crowds: [{name: mob, count: 3, mindmap: m, personality: {}}]\n",
            )
        },
        RUN,
    ),
    (
        "member-collision-wide",
        {
            "s.yaml": scene(
                bob="mob-0999",
                crowds="crowds: [{name: mob, count: 1000, mindmap: m, personality: {}}]\n",
            )
        },
        RUN,
    ),
    ("case-collision", {"s.yaml": scene(bob="Alice")}, RUN),
    # 2. includes stay home
    (
        "include-escape",
        {
            "s.yaml": scene(mmkey="m").replace(
                "m: {stimuli", "m: {include: ../../../../etc/passwd}\n  n: {stimuli", 1
            )
        },
        RUN,
    ),
    (
        "include-absolute",
        {"s.yaml": scene().replace("m: {stimuli", "m: {include: /etc/passwd}\n  n: {stimuli", 1)},
        RUN,
    ),
    (
        "include-home",
        {"s.yaml": scene().replace("m: {stimuli", "m: {include: ~/x.yaml}\n  n: {stimuli", 1)},
        RUN,
    ),
    (
        "include-text-file",
        {
            "s.yaml": scene().replace("m: {stimuli", "m: {include: notes.txt}\n  n: {stimuli", 1),
            "notes.txt": "secret-content-that-must-not-be-echoed\n",
        },
        RUN,
    ),
    (
        "include-binary",
        {
            "s.yaml": scene().replace("m: {stimuli", "m: {include: blob.yaml}\n  n: {stimuli", 1),
            "blob.yaml": bytes(range(256)),
        },
        RUN,
    ),
    (
        "include-missing",
        {"s.yaml": scene().replace("m: {stimuli", "m: {include: nope.yaml}\n  n: {stimuli", 1)},
        RUN,
    ),
    (
        "include-self",
        {"s.yaml": scene().replace("m: {stimuli", "m: {include: s.yaml}\n  n: {stimuli", 1)},
        RUN,
    ),
    # 4. numbers that are not numbers
    ("duration-nan", {"s.yaml": scene(duration=".nan")}, RUN),
    ("duration-inf", {"s.yaml": scene(duration=".inf")}, RUN),
    ("duration-1e400s", {"s.yaml": scene(duration="1e400s")}, RUN),
    ("duration-huge", {"s.yaml": scene(duration="1e9s")}, RUN),
    ("duration-negative", {"s.yaml": scene(duration="-1s")}, RUN),
    ("tick-rate-huge", {"s.yaml": scene(extra="tick_rate: 1.0e+9\n")}, RUN),
    ("at-nan", {"s.yaml": scene(at=".nan")}, RUN),
    ("at-inf", {"s.yaml": scene(at=".inf")}, RUN),
    ("at-1e400", {"s.yaml": scene(at="1e400ms")}, RUN),
    ("refractory-nan", {"s.yaml": scene(extra="perception: {refractory: .nan}\n")}, RUN),
    (
        "decay-nan",
        {"s.yaml": scene().replace("{stimuli:", "{decay: {duration: .nan}, stimuli:", 1)},
        RUN,
    ),
    ("weight-nan", {"s.yaml": scene().replace("happiness: 0.5", "happiness: .nan", 1)}, RUN),
    ("position-inf", {"s.yaml": scene().replace("position: [1, 0]", "position: [.inf, 0]")}, RUN),
    (
        "crowd-count-huge",
        {
            "s.yaml": scene(
                crowds="crowds: [{name: mob, count: 1000000000, mindmap: m, personality: {}}]\n"
            )
        },
        RUN,
    ),
    # 4. wrong types and shapes
    ("to-nested-list", {"s.yaml": scene(to="[[bob]]")}, RUN),
    ("to-mapping-list", {"s.yaml": scene(to="[{a: 1}]")}, RUN),
    ("to-number", {"s.yaml": scene(to="5")}, RUN),
    ("characters-mapping", {"s.yaml": "mindmaps: {m: {}}\ncharacters: {a: 1}\n"}, RUN),
    ("scene-is-a-list", {"s.yaml": "- 1\n- 2\n"}, RUN),
    ("scene-empty", {"s.yaml": ""}, RUN),
    ("nesting-lists", {"s.yaml": "x: " + deep(3000, "[", "]") + "\n"}, RUN),
    ("nesting-maps", {"s.yaml": "x: " + deep(3000, "{a: ", "}") + "\n"}, RUN),
    ("alias-bomb", {"s.yaml": BOMB + scene().replace("characters:", "characters: *i\nx:")}, RUN),
    ("nul-byte", {"s.yaml": scene() + "\x00\n"}, RUN),
    ("not-utf8", {"s.yaml": scene().encode() + b"\n# \xff\xfe\n"}, RUN),
    ("duplicate-key", {"s.yaml": scene() + "seed: 2\n"}, RUN),
    ("long-value", {"s.yaml": scene(to="k" * 200_000)}, RUN),
    ("scene-too-big", {"s.yaml": scene(extra="# " + "x" * (2 * 2**20) + "\n")}, RUN),
    ("scene-missing", {}, RUN),
    # flags
    ("seconds-inf", {"s.yaml": scene()}, [*RUN, "--seconds", "inf"]),
    ("seconds-nan", {"s.yaml": scene()}, [*RUN, "--seconds", "nan"]),
    ("seconds-1e400", {"s.yaml": scene()}, [*RUN, "--seconds", "1e400"]),
    ("seconds-huge", {"s.yaml": scene()}, [*RUN, "--seconds", "1e12"]),
    ("stride-zero", {"s.yaml": scene()}, [*RUN, "--stride", "0"]),
    ("render-bogus", {"s.yaml": scene()}, [*RUN, "--render", "gif"]),
    # 5. outputs that cannot be written
    ("out-is-a-file", {"s.yaml": scene(), "f": "keep"}, ["run", "s.yaml", "--out", "f"]),
    ("out-below-a-file", {"s.yaml": scene(), "f": "keep"}, ["run", "s.yaml", "--out", "f/sub"]),
    ("out-is-cwd", {"s.yaml": scene()}, ["run", "s.yaml", "--out", "."]),
    (
        "out-not-a-run-folder",
        {"s.yaml": scene(), "docs/thesis.tex": "precious"},
        ["run", "s.yaml", "--out", "docs"],
    ),
    (
        "out-holds-the-scene",
        {"w/s.yaml": scene(), "w/.crowdface-run": "x"},
        ["run", "w/s.yaml", "--out", "w"],
    ),
    ("out-unwritable", {"s.yaml": scene()}, ["run", "s.yaml", "--out", "/proc/crowdface/out"]),
    # databases
    (
        "npz-version-array",
        {"db.npz": npz_bytes(**{**good_db_arrays(), "version": np.arange(3)})},
        ["db", "info", "--db", "npz:db.npz"],
    ),
    (
        "npz-version-string",
        {"db.npz": npz_bytes(**{**good_db_arrays(), "version": np.array("1")})},
        ["db", "info", "--db", "npz:db.npz"],
    ),
    ("npz-forged-header", {"db.npz": forged_header_npz()}, ["db", "info", "--db", "npz:db.npz"]),
    (
        "npz-corrupt-deflate",
        {"db.npz": corrupt_deflate_npz()},
        ["db", "info", "--db", "npz:db.npz"],
    ),
    ("npz-gzip", {"db.npz": gzip.compress(b"hello")}, ["db", "info", "--db", "npz:db.npz"]),
    (
        "npz-truncated",
        {"db.npz": npz_bytes(**good_db_arrays())[:300]},
        ["db", "info", "--db", "npz:db.npz"],
    ),
    (
        "npz-frames-strings",
        {"db.npz": npz_bytes(**{**good_db_arrays(), "frames": np.array(["a"] * 20)})},
        ["db", "info", "--db", "npz:db.npz"],
    ),
    (
        "csv-bad-number",
        {"t.csv": openface_csv([ROW, ROW.replace("100", "1O0", 1)])},
        ["db", "info", "--db", "openface:t.csv=happiness"],
    ),
    (
        "csv-wrong-width",
        {"t.csv": openface_csv([ROW, ROW + ", 7"])},
        ["db", "info", "--db", "openface:t.csv=happiness"],
    ),
    (
        "csv-inf",
        {"t.csv": openface_csv([ROW, ROW.replace("100", "inf", 3)])},
        ["db", "info", "--db", "openface:t.csv=happiness"],
    ),
    (
        "csv-nul",
        {"t.csv": openface_csv([ROW, "\x00" + ROW])},
        ["db", "info", "--db", "openface:t.csv=happiness"],
    ),
    (
        "csv-not-utf8",
        {"t.csv": openface_csv([ROW]).encode() + b"\xff\xfe\n"},
        ["db", "info", "--db", "openface:t.csv=happiness"],
    ),
    (
        "csv-header-only",
        {"t.csv": openface_csv([])},
        ["db", "info", "--db", "openface:t.csv=happiness"],
    ),
    (
        "csv-is-a-password-file",
        {"t.csv": "root:x:0:0:root:/root:/bin/bash\nfoo\n"},
        ["db", "info", "--db", "openface:t.csv=happiness"],
    ),
    ("db-spec-bogus", {}, ["db", "info", "--db", "bogus:x"]),
    ("export-out-file", {"f": "keep"}, ["db", "export", "--format", "ckplus", "--out", "f"]),
    (
        "export-out-foreign",
        {"docs/x.txt": "keep"},
        ["db", "export", "--format", "ckplus", "--out", "docs"],
    ),
    ("graph-info-garbage", {"g.npz": b"PK\x03\x04garbage"}, ["graph", "info", "g.npz"]),
    (
        "mindmap-show-escape",
        {"maps/m.yaml": "include: ../../../../etc/passwd\n"},
        ["mindmap", "show", "maps/m.yaml"],
    ),
    ("mindmap-show-name", {"m.yaml": "name: ../../x\n"}, ["mindmap", "show", "m.yaml"]),
]


#: What each case's one line must say (so a case fails for its own reason).
EXPECT = {
    "name-traversal": "7:12: name: a name must not contain '/'",
    "name-slash": "must not contain '/'",
    "name-empty": "expected a non-empty name",
    "name-backslash": "must not contain '\\\\'",
    "name-dotdot": "must not start with '.'",
    "name-hidden": "must not start with '.'",
    "name-device": "reserved device name",
    "name-device-ext": "reserved device name",
    "name-control": "control character '\\t'",
    "name-nul": "control character '\\x00'",
    "name-newline": "control character '\\n'",
    "name-too-long": "at most 64 characters, got 300",
    "name-colon": "must not contain ':'",
    "name-trailing-dot": "must not end with '.'",
    "name-not-a-string": "expected a string, got a list",
    "scene-name-traversal": "11:7: name: a name must not contain '/'",
    "scene-name-slash": "11:7: name: a name must not contain '/'",
    "scene-stem-hidden": "set name: in the scene",
    "crowd-name-traversal": "9:17: name: a name must not contain '/'",
    "mindmap-key-slash": "4:3: mindmaps: a name must not contain '/'",
    "mindmap-own-name": "4:13: name: a name must not contain '/'",
    "member-collision": "'mob-001' is also the name of a member of crowd 'mob'",
    "member-collision-wide": "'mob-0999' is also the name of a member of crowd 'mob'",
    "case-collision": "differs from 'Alice' only by case",
    "include-escape": "is outside the scene's folder",
    "include-absolute": "absolute paths are refused",
    "include-home": "absolute paths are refused",
    "include-text-file": "expected a mapping at the top, got a str value",
    "include-binary": "not UTF-8 text",
    "include-missing": "include: file not found",
    "include-self": "include cycle",
    "duration-nan": "2:11: duration: expected a finite time",
    "duration-inf": "2:11: duration: expected a finite time",
    "duration-1e400s": "2:11: duration: expected a finite time",
    "duration-huge": "more than 10,000,000 ticks",
    "duration-negative": "2:11: duration:",
    "tick-rate-huge": "tick_rate: expected a number <= 1000",
    "at-nan": "10:10: at: expected a finite time",
    "at-inf": "10:10: at: expected a finite time",
    "at-1e400": "10:10: at: expected a finite time",
    "refractory-nan": "refractory: expected a finite time",
    "decay-nan": "4:25: duration: expected a finite time",
    "weight-nan": "expected a finite number, got nan",
    "position-inf": "position[0]: expected a finite number",
    "crowd-count-huge": "count: the crowds total more than 1,000,000",
    "to-nested-list": "to: expected a name, got a list",
    "to-mapping-list": "to: expected a name, got a mapping",
    "to-number": "to: expected a name, a list of names",
    "characters-mapping": "characters: expected a list, got a mapping",
    "scene-is-a-list": "scene: expected a mapping, got a list",
    "scene-empty": "scene: expected a mapping, got nothing",
    "nesting-lists": "nesting deeper than 32 levels",
    "nesting-maps": "nesting deeper than 32 levels",
    "alias-bomb": "characters[0]: expected a mapping, got a list",
    "nul-byte": "s.yaml:11: invalid YAML: unprintable character",
    "not-utf8": "not UTF-8 text",
    "duplicate-key": "duplicate key 'seed'",
    "long-value": "...(200002 characters)",
    "scene-too-big": "larger than the limit of 1 MiB",
    "scene-missing": "s.yaml: file not found",
    "seconds-inf": "--seconds: expected a finite number",
    "seconds-nan": "--seconds: expected a finite number",
    "seconds-1e400": "--seconds: expected a finite number",
    "seconds-huge": "--seconds: 1e+12 s at 30 ticks/s is more than",
    "stride-zero": "--stride: expected a stride >= 1",
    "render-bogus": "invalid choice: 'gif'",
    "out-is-a-file": "--out f: expected a folder, found a file",
    "out-below-a-file": "--out f/sub: expected a folder, found the file",
    "out-is-cwd": "refusing to replace the current folder",
    "out-not-a-run-folder": "refusing to replace a folder that is not this output",
    "out-holds-the-scene": "refusing to replace the folder that holds the scene file",
    "out-unwritable": "--out /proc/crowdface/out: cannot write here",
    "npz-version-array": "version must be one integer",
    "npz-version-string": "version must be one integer",
    "npz-forged-header": "claims 54,400,000,000,000 bytes",
    "npz-corrupt-deflate": "damaged or unreadable npz database",
    "npz-gzip": "not an npz archive",
    "npz-truncated": "damaged or unreadable npz database",
    "npz-frames-strings": "frames must be numeric",
    "csv-bad-number": "t.csv:3: column x_0: expected a number, found '1O0'",
    "csv-wrong-width": "t.csv:3: expected 138 fields",
    "csv-inf": "t.csv:3: column x_0: landmark is not finite",
    "csv-nul": "t.csv:3: column frame: expected a number",
    "csv-not-utf8": "cannot read CSV file",
    "csv-header-only": "fewer than 2 usable frames",
    "db-spec-bogus": "unknown database SPEC",
    "csv-is-a-password-file": "found 1 field(s) that are not column names",
    "export-out-file": "expected a folder for the CK+ layout, found a file",
    "export-out-foreign": "refusing to replace a folder that is not a CK+ export",
    "graph-info-garbage": "not a readable npz graph file",
    "mindmap-show-escape": "is outside the scene's folder",
    "mindmap-show-name": "1:7: name: a name must not contain '/'",
}


def snapshot(root: Path) -> dict[str, tuple[int, int]]:
    return {
        str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
        if p.is_file()
        else (-1, 0)
        for p in root.rglob("*")
    }


@pytest.fixture(scope="module")
def cache_env(tmp_path_factory):
    return str(graph_cache(tmp_path_factory))


@pytest.mark.parametrize(("case", "files", "argv"), CASES, ids=[c[0] for c in CASES])
def test_hostile_input_is_one_line_exit_2_and_changes_nothing(
    case, files, argv, tmp_path, monkeypatch, capsys, cache_env
):
    box = tmp_path / "box"
    box.mkdir()
    for rel, content in files.items():
        p = box / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content, encoding="utf-8")
    (box / OUT).mkdir(parents=True)
    (box / OUT / "tracks.npz").write_bytes(b"previous run")  # the old output, to keep
    if case == "out-unwritable" and not Path("/proc/self").exists():
        pytest.skip("needs /proc")
    monkeypatch.chdir(box)
    monkeypatch.setenv("CROWDFACE_CACHE", cache_env)
    before = snapshot(tmp_path)
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's own usage errors
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and re.match(r"crowdface( [a-z]+)*: error: ", lines[0]), err
    assert "Traceback" not in err and len(err) < 800, err[:2000]
    assert EXPECT[case] in err, err
    assert "secret-content" not in err and "root:x" not in err
    assert snapshot(tmp_path) == before


def test_the_corpus_is_big_enough():
    assert len(CASES) >= 60 and set(EXPECT) == {c[0] for c in CASES}


@pytest.mark.parametrize(
    ("files", "argv"),
    [
        ({"s.yaml": "x: " + deep(3000, "[", "]") + "\n"}, RUN),
        ({"s.yaml": scene(bob='"../../../../victim"')}, [*RUN, "--csv"]),
        ({"db.npz": forged_header_npz()}, ["db", "info", "--db", "npz:db.npz"]),
        ({"s.yaml": scene()}, [*RUN, "--seconds", "inf"]),
    ],
    ids=["nesting", "name-traversal", "npz-forged-header", "seconds-inf"],
)
def test_through_a_real_process(files, argv, tmp_path):
    for rel, content in files.items():
        p = tmp_path / rel
        p.write_bytes(content) if isinstance(content, bytes) else p.write_text(content)
    before = snapshot(tmp_path)
    r = subprocess.run(
        [sys.executable, "-m", "sim", *argv],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.splitlines()) == 1 and "Traceback" not in r.stderr, r.stderr
    assert snapshot(tmp_path) == before
