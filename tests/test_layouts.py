"""Crowd layouts: scatter (Poisson disc), clusters, jittered rows; through the loader."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sim import crowd_layouts as layouts
from sim.errors import SceneError
from sim.scene import load_scene


def _nearest(p: np.ndarray) -> np.ndarray:
    return cKDTree(p).query(p, 2)[0][:, 1]


def test_scatter_is_seeded_spaced_and_inside_its_box():
    a = layouts.scatter(200, (0, -5), (19, 9), np.random.default_rng(1))
    b = layouts.scatter(200, (0, -5), (19, 9), np.random.default_rng(1))
    c = layouts.scatter(200, (0, -5), (19, 9), np.random.default_rng(2))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert a.shape == (200, 2)
    assert (a[:, 0] >= -9.5).all() and (a[:, 0] <= 9.5).all()
    assert (a[:, 1] >= -9.5).all() and (a[:, 1] <= -0.5).all()
    pitch = np.sqrt(19 * 9 / 200)
    assert _nearest(a).min() > 0.45 * pitch  # nobody on top of anybody
    assert np.ptp(np.diff(np.sort(a[:, 0]))) > 0  # not a grid


def test_clusters_make_groups_and_rows_are_jittered():
    rng = np.random.default_rng(0)
    c = layouts.clusters(120, (0, 0), (30, 20), rng, groups=5)
    assert c.shape == (120, 2) and _nearest(c).min() > 0.3
    # groups: most people stand much closer to a neighbour than a uniform crowd would
    assert np.median(_nearest(c)) < 0.5 * np.sqrt(30 * 20 / 120)
    r = layouts.rows(60, (0, 0), (12, 5), rng, jitter=0.15)
    g = layouts.grid(60, (0, 0), (12, 5))
    assert r.shape == g.shape and 0 < np.abs(r - g).max() < 1.5


def test_depth_scale_shrinks_the_back_rows():
    s = layouts.depth_scale(np.array([0.0, 5.0, 10.0]), 0.4)
    np.testing.assert_allclose(s, [1.0, 0.8, 0.6])


SCENE = """\
mindmaps:
  folk: {stimuli: {gift: {happiness: 0.5}}, actions: {smile: {emotion: happiness, weight: 0.3}}}
crowds:
  - {name: folk, count: 30, mindmap: folk, layout: LAYOUT, size: [10, 6],
     personality: {happiness: 0.2}}
"""


@pytest.mark.parametrize("layout", ["scatter", "clusters", "rows"])
def test_layouts_load_from_a_scene(tmp_path, layout):
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(SCENE).replace("LAYOUT", layout))
    assert load_scene(path).crowds[0].layout == layout


def test_unknown_layout_names_the_place(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(SCENE).replace("LAYOUT", "blob"))
    with pytest.raises(SceneError, match=r"s.yaml:4:\d+: layout: expected one of .*scatter"):
        load_scene(path)


def test_view_depth_loads_and_bad_values_name_the_place(tmp_path):
    path = tmp_path / "s.yaml"
    text = textwrap.dedent(SCENE).replace("LAYOUT", "scatter")
    path.write_text(text + "view: {depth: 0.35}\n")
    assert load_scene(path).depth == pytest.approx(0.35)
    path.write_text(text + "view: {depth: 2}\n")
    with pytest.raises(SceneError, match=r"s.yaml:\d+:\d+: depth: expected a number <= 0.8"):
        load_scene(path)


@pytest.mark.gl
def test_poster_draws_the_back_rows_smaller(tmp_path):
    from viewer.viewer_helpers import fake_tracks, ink_mask

    from sim.viewer.offscreen import render_outputs
    from sim.viewer.png import read_png

    t = fake_tracks(N=4)
    t["positions"] = np.array([[0, 0], [2, 0], [0, 2], [2, 2]], np.float32)  # front, back
    ratio = []
    for depth in (0.0, 0.5):
        t["depth"] = np.float64(depth)
        img = read_png(render_outputs(t, tmp_path / str(depth), "p", "png")[0])
        ink = ink_mask(img[40:-40])
        half = ink.shape[0] // 2
        ratio.append(ink[:half].sum() / ink[half:].sum())  # back row (top) over front
    assert ratio[1] < 0.75 * ratio[0]
