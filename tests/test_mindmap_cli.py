"""``crowdface mindmap show`` as a user meets it: through a subprocess."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VILLAGER = ROOT / "scenes" / "mindmaps" / "villager.yaml"


def crowdface(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sim", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
    )


def test_show_text_tree():
    r = crowdface("mindmap", "show", VILLAGER)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith("villager: ")
    # character -> emotion -> actions / stimuli, with weights
    i = lines.index("  surprise")
    block = lines[i : i + 10]
    assert "    actions" in block and "    stimuli" in block
    assert any(re.fullmatch(r"      gasp +0\.35  \[surprise\]  then smile", s) for s in block)
    assert any(re.fullmatch(r"      gift +0\.90", s) for s in block)
    assert any("smile" in s and "(representative)" in s for s in lines)


def test_show_dot_has_weighted_edges():
    r = crowdface("mindmap", "show", VILLAGER, "--format", "dot")
    assert r.returncode == 0, r.stderr
    dot = r.stdout
    assert dot.startswith('digraph "villager" {') and dot.rstrip().endswith("}")
    assert '"c:villager" -> "e:happiness";' in dot
    assert '"e:happiness" -> "a:laugh" [label="0.60"];' in dot
    assert '"e:surprise" -> "s:gift" [label="0.90", dir=back];' in dot
    assert '"a:gasp" -> "a:smile" [label="then"' in dot
    assert dot.count("{") == dot.count("}")


def test_show_json_and_out_file(tmp_path):
    r = crowdface("mindmap", "show", VILLAGER, "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["stimuli"]["gift"] == {"happiness": 0.7, "surprise": 0.9}
    assert data["actions"]["gasp"]["then"] == "smile"
    out = tmp_path / "v.dot"
    r = crowdface("mindmap", "show", VILLAGER, "--format", "dot", "--out", out)
    assert r.returncode == 0 and r.stdout == ""
    assert out.read_text().startswith('digraph "villager"')
    blocked = tmp_path / "v.dot" / "x.dot"  # under a file: cannot be written
    r = crowdface("mindmap", "show", VILLAGER, "--out", blocked)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert r.stderr.startswith(f"crowdface: error: --out {blocked}: cannot write"), r.stderr


def test_include_relative_to_the_file_not_the_cwd(tmp_path):
    (tmp_path / "shared").mkdir()
    child = ROOT / "scenes" / "mindmaps" / "child.yaml"
    (tmp_path / "shared" / "child.yaml").write_text(child.read_text())
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "kid.yaml").write_text("include: ../shared/child.yaml\nfuzziness: 0\n")
    (tmp_path / "maps" / "mine.yaml").write_text("include: kid.yaml\n")
    r = crowdface("mindmap", "show", "maps/mine.yaml", cwd=tmp_path)
    assert r.returncode == 2 and "outside the scene's folder" in r.stderr, r.stderr
    r = crowdface("mindmap", "show", "maps/mine.yaml", "--allow-include-outside", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "fuzziness: 0\n" in r.stdout and "giggle" in r.stdout


BAD = [
    ("unknown emotion", "stimuli:\n  gift: {happines: 0.5}\n", ":2:10:", "unknown emotion"),
    ("weight outside [0, 1]", "stimuli:\n  gift: {anger: 1.2}\n", ":2:17:", r"\[0, 1\]"),
    (
        "chain cycle",
        "actions:\n"
        "  gasp: {emotion: surprise, weight: 0.5, then: smile}\n"
        "  smile: {emotion: happiness, weight: 0.3, then: gasp}\n",
        ":2:48:",
        "chain cycle gasp -> smile -> gasp",
    ),
    (
        "representative from another emotion",
        "actions:\n  smile: {emotion: happiness, weight: 0.3}\nrepresentative: {fear: smile}\n",
        ":3:24:",
        "hangs from 'happiness'",
    ),
    (
        "label the database lacks",
        "actions:\n  smirk: {label: smirk, emotion: contempt, weight: 0.3}\n",
        ":2:18:",
        "expression label 'smirk' is not in the database",
    ),
    ("duplicate key", "fuzziness: 0.1\nfuzziness: 0.2\n", ":2:1:", "duplicate key 'fuzziness'"),
    ("unknown key", "stimuli: {}\nfuzzyness: 0.1\n", ":2:1:", "unknown key 'fuzzyness'"),
]


@pytest.mark.parametrize(("case", "text", "where", "what"), BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_one_line_with_file_line_column_exit_2(tmp_path, case, text, where, what):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    r = crowdface("mindmap", "show", path)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"crowdface: error: {path}{where} "), lines[0]
    assert re.search(what, lines[0]), lines[0]


def test_missing_file_and_bad_flag(tmp_path):
    r = crowdface("mindmap", "show", tmp_path / "nope.yaml")
    assert r.returncode == 2 and "file not found" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = crowdface("mindmap", "show", VILLAGER, "--format", "pdf")
    assert r.returncode == 2 and "invalid choice" in r.stderr


def test_show_a_scenes_mind_maps():
    plaza = ROOT / "scenes" / "plaza.yaml"
    r = crowdface("mindmap", "show", plaza, "--name", "villager")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("villager: ")
    r = crowdface("mindmap", "show", plaza, "--json")
    assert r.returncode == 0, r.stderr
    assert {"villager", "guard"} <= set(json.loads(r.stdout)["mindmaps"])
    r = crowdface("mindmap", "show", plaza, "--format", "dot")
    assert r.returncode == 0, r.stderr
    dot = r.stdout
    # one graph for the whole scene (dot renders only the first of several)
    assert dot.count("digraph") == 1 and dot.count("{") == dot.count("}")
    # ids prefixed by map: the villager's and the guard's `startle` stay two nodes
    assert '"villager/a:startle" [' in dot and '"guard/a:startle" [' in dot
    assert '"villager/a:startle" -> "villager/a:cower" [label="then"' in dot
    r = crowdface("mindmap", "show", plaza, "--name", "nobody")
    assert r.returncode == 2 and "no mind map 'nobody'" in r.stderr
    r = crowdface("mindmap", "show", VILLAGER, "--name", "villager")
    assert r.returncode == 2 and "not a scene" in r.stderr


def test_render_marks_empty_emotions_and_escapes_dot():
    from sim.behaviour.mindmap import Action, MindMap
    from sim.behaviour.render import to_dot, to_text

    mm = MindMap(
        'say "hi"',
        ("joy", "dread"),
        stimuli={"wave": [0.5, 0.0], "shrug": [0.0, 0.0]},
        actions={"beam": Action("beam", "happiness", "joy", 0.25)},
    )
    text = to_text(mm)
    assert "  dread  (no actions or stimuli)" in text
    assert "      beam   0.25  [happiness]" in text
    assert text.endswith("\n  stimuli with no weights: shrug\n")  # not silently hidden
    dot = to_dot(mm)
    assert dot.startswith('digraph "say \\"hi\\"" {')
    assert '"e:joy" -> "s:wave" [label="0.50", dir=back];' in dot


def test_dot_output_renders_with_graphviz(tmp_path):
    if shutil.which("dot") is None:
        pytest.skip("Graphviz `dot` is not installed")
    for src in (VILLAGER, ROOT / "scenes" / "plaza.yaml"):
        r = crowdface("mindmap", "show", src, "--format", "dot")
        assert r.returncode == 0, r.stderr
        svg = subprocess.run(["dot", "-Tsvg"], input=r.stdout, capture_output=True, text=True)
        assert svg.returncode == 0 and not svg.stderr, svg.stderr
        assert "<svg" in svg.stdout
