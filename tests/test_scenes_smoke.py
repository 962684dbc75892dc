"""Every scene in scenes/ loads and runs, seeded (Mesa runs every example with seed=42)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fakes import graph_cache

from sim.assembly import build_world
from sim.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]
SCENES = sorted((ROOT / "scenes").glob("*.yaml"))


@pytest.fixture(scope="module")
def graphs(tmp_path_factory):
    from sim.motion.cache import graphs_for

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CROWDFACE_CACHE", str(graph_cache(tmp_path_factory)))
        yield graphs_for("builtin", compression=0.9)


def test_there_are_scenes():
    assert {p.name for p in SCENES} >= {"plaza.yaml", "crowd10k.yaml"}


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.name)
def test_scene_runs_seeded(path, graphs):
    scene = load_scene(path)
    first = min([e.at for e in scene.events] + [scene.duration])
    with build_world(scene, seed=42, graphs=graphs, record=True) as world:
        n = scene.n_characters
        assert world.poses.shape == (n, 68, 2) and world.moods.shape == (n, len(scene.emotions))
        world.run(min(first + 0.5, scene.duration))
        assert np.isfinite(world.poses).all() and np.isfinite(world.moods).all()
        assert ((world.moods >= 0) & (world.moods <= 1)).all()
        assert len(world.tracks) == world.tick
        if scene.events:
            assert world.events, "the first event should have landed"


def test_plaza_explosion_frightens_everyone_in_its_radius_and_no_one_outside(graphs):
    scene = load_scene(ROOT / "scenes" / "plaza.yaml")
    (ev,) = [e for e in scene.events if e.world]
    assert ev.stimulus == "explosion" and ev.target.radius > 0
    with build_world(scene, graphs=graphs) as world:
        world.run(ev.at + 2 * world.dt)
        d = np.linalg.norm(world.positions - np.asarray(ev.target.center), axis=1)
        inside = {world.names[i] for i in np.nonzero(d <= ev.target.radius)[0]}
        hit = [e for e in world.events if e["stimulus"] == "explosion"]
    assert len(inside) >= 10 and {e["target"] for e in hit} == inside
    assert all(e["how"] == "world" and e["tick"] == round(ev.at * scene.tick_rate) for e in hit)
    gain = [e["mood_after"]["fear"] - e["mood_before"]["fear"] for e in hit]
    assert min(gain) > 0.15, gain
    # frightened, not just less happy: fear dominates and they perform a fear action
    dominant = [max(e["mood_after"], key=e["mood_after"].get) for e in hit]
    assert dominant == ["fear"] * len(hit), dominant
    assert all(e["action"] is not None for e in hit)
