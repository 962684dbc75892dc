"""The mind map's ring layout: deterministic, complete, and in the paper's hierarchy."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.behaviour.mindmap_edit import MindMapEditor
from sim.behaviour.mindmap_yaml import load_mindmap_file
from sim.viewer.mindmap_layout import (
    ACTION,
    CHARACTER,
    E_CHAIN,
    E_STIMULUS,
    EMOTION,
    RINGS,
    STIMULUS,
    layout_mindmap,
    nearest_edge,
    nearest_node,
)

VILLAGER = Path(__file__).resolve().parents[1] / "scenes" / "mindmaps" / "villager.yaml"


def test_same_map_same_layout_bit_for_bit():
    a = layout_mindmap(load_mindmap_file(VILLAGER))
    b = layout_mindmap(load_mindmap_file(VILLAGER))  # a fresh load: no shared state
    assert a.names == b.names
    for field in ("kind", "pos", "edges", "weight", "edge_kind", "representative"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert a.pos.tobytes() == b.pos.tobytes()


def test_rings_hold_the_hierarchy_and_every_edge():
    mm = load_mindmap_file(VILLAGER)
    lay = layout_mindmap(mm)
    r = np.hypot(*lay.pos.T)
    assert lay.count(CHARACTER) == 1 and np.allclose(r[lay.kind == CHARACTER], 0)
    for kind, ring in zip((EMOTION, ACTION, STIMULUS), RINGS, strict=True):
        assert np.allclose(r[lay.kind == kind], ring)
    assert (lay.count(EMOTION), lay.count(ACTION), lay.count(STIMULUS)) == (7, 11, 8)
    n_stim_edges = sum(int((w > 0).sum()) for w in mm.stimuli.values())
    assert int((lay.edge_kind == E_STIMULUS).sum()) == n_stim_edges
    chains = {(lay.names[i], lay.names[j]) for i, j in lay.edges[lay.edge_kind == E_CHAIN]}
    assert chains == {("gasp", "smile"), ("startle", "cower")}
    flagged = {lay.names[i] for i in np.flatnonzero(lay.representative)}
    assert flagged == set(mm.representative.values())
    # no two nodes on top of each other
    d = np.hypot(*(lay.pos[:, None] - lay.pos[None]).transpose(2, 0, 1))
    assert d[~np.eye(len(d), dtype=bool)].min() > 0.1
    # an action sits in its emotion's direction (within its sector)
    for i in np.flatnonzero(lay.kind == ACTION):
        e = lay.pos[1 + lay.emotion_of[i]]
        cos = lay.pos[i] @ e / np.hypot(*lay.pos[i]) / np.hypot(*e)
        assert cos > np.cos(np.pi / 2), lay.names[i]


def test_copied_stimuli_become_marked_nodes_and_edits_move_nothing_else():
    mm = load_mindmap_file(VILLAGER)
    w = np.zeros(len(mm.emotions))
    w[mm.emotion_index("fear")] = 0.4
    lay = layout_mindmap(mm, [("rumour", w, "gus")])
    i = lay.index(STIMULUS, "rumour")
    assert lay.copied[i] == "gus" and lay.count(STIMULUS) == 9
    ed = MindMapEditor(mm)
    ed.set_action_weight("grin", 0.5)  # a weight edit changes thickness, not places
    after = layout_mindmap(ed.mindmap)
    assert np.array_equal(after.pos, layout_mindmap(mm).pos)


def test_picking_finds_the_nearest_node_and_edge():
    lay = layout_mindmap(load_mindmap_file(VILLAGER))
    k = lay.index(ACTION, "smile")
    assert nearest_node(lay, lay.pos[k] + 0.01)[0] == k
    e = lay.index(EMOTION, "happiness")
    mid = (lay.pos[e] + lay.pos[k]) / 2
    edge, dist = nearest_edge(lay, mid)
    assert tuple(lay.edges[edge]) == (e, k) and dist < 1e-9


def test_svg_has_a_shape_per_node_and_escapes_names(tmp_path):
    import subprocess
    import sys
    import xml.etree.ElementTree as ET

    mm = load_mindmap_file(VILLAGER)
    out = tmp_path / "v.svg"
    r = subprocess.run(
        [sys.executable, "-m", "sim", "mindmap", "show", str(VILLAGER), "--format", "svg"]
        + ["--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    root = ET.parse(out).getroot()
    ns = "{http://www.w3.org/2000/svg}"
    circles = root.findall(f"{ns}circle")
    # character, emotions, actions, plus a gold ring per representative action
    assert len(circles) == 1 + 7 + len(mm.actions) + len(mm.representative)
    assert len(root.findall(f"{ns}polygon")) == len(mm.stimuli)
    hostile = tmp_path / "odd.yaml"
    hostile.write_text('stimuli:\n  "a<script>": {fear: 0.5}\n')
    import dataclasses

    from sim.viewer.mindmap_svg import to_svg

    # a map's own name must be a safe file name when loaded (sim.names): set it directly
    odd = dataclasses.replace(load_mindmap_file(hostile), name="<b>&x")
    text = to_svg([odd])
    ET.fromstring(text)  # still well-formed
    assert "&lt;script&gt;" in text and "<script>" not in text


def _event(mm, stimulus, action, **after):
    zero = dict.fromkeys(mm.emotions, 0.0)
    return {
        "stimulus": stimulus,
        "how": "known",
        "mood_before": zero,
        "mood_after": {**zero, **after},
        "action": action,
    }


def test_a_reaction_lights_stimulus_emotions_action_and_chain_and_names_the_draw():
    from sim.viewer.mindmap_layout import E_ACTION
    from sim.viewer.mindmap_live import reaction_path

    mm = load_mindmap_file(VILLAGER)
    lay = layout_mindmap(mm)
    # happiness 0.40: smile (0.30) and grin (0.45) are within fuzziness 0.05 of the best
    path = reaction_path(lay, mm, _event(mm, "joke", "grin", happiness=0.4, surprise=0.1))
    assert path.text == "joke (known) -> happiness 0.40 -> drew grin of smile, grin"
    lit = {lay.names[i] for i in np.flatnonzero(path.nodes)}
    assert lit == {"joke", "happiness", "surprise", "grin"}
    kinds = sorted(lay.edge_kind[path.edges].tolist())
    assert kinds == [E_ACTION, E_STIMULUS, E_STIMULUS]  # joke -> 2 emotions, -> grin
    path = reaction_path(lay, mm, _event(mm, "gift", "gasp", surprise=0.35))
    assert path.text == "gift (known) -> surprise 0.35 -> gasp"
    chain = [tuple(lay.names[k] for k in lay.edges[e]) for e in np.flatnonzero(path.edges)]
    assert ("gasp", "smile") in chain and "smile" in {
        lay.names[i] for i in np.flatnonzero(path.nodes)
    }
