"""The peer benchmark's model is one model: numpy, esper and Mesa give the same moods."""

from __future__ import annotations

import numpy as np
import pytest

from sim.bench.peer_esper import EsperModel
from sim.bench.peer_model import NumpyModel, script, setup


def _run(cls, n: int, ticks: int):
    s = setup(n)
    model = cls(s)
    history = []
    for rows, stims in script(n, ticks):
        model.step(rows, stims)
        history.append(model.moods().copy())
    getattr(model, "close", lambda: None)()
    return s, np.stack(history)


@pytest.fixture(scope="module")
def reference():
    # 3 s at 30 ticks/s on 1,600 agents: scripted stimuli, two hops of contagion, decay
    return _run(NumpyModel, 1_600, 90)


def test_the_reference_model_spreads_and_decays(reference):
    s, moods = reference
    changed = (moods[-1] != s.personality).any(axis=1)
    # far more agents moved than the ~48 scripted ones: contagion reached neighbours
    assert changed.sum() > 200
    # and every mood stays in [0, 1]
    assert moods.min() >= 0.0 and moods.max() <= 1.0


def test_textbook_esper_matches_numpy_tick_for_tick(reference):
    _, want = reference
    _, got = _run(EsperModel, 1_600, 90)
    np.testing.assert_array_equal(got, want)


def test_mesa_matches_numpy_tick_for_tick(reference):
    pytest.importorskip("mesa")
    from sim.bench.peer_mesa import MesaModel

    _, want = reference
    _, got = _run(MesaModel, 1_600, 90)
    np.testing.assert_array_equal(got, want)


def test_a_different_script_gives_different_moods(reference):
    _, want = reference
    s = setup(1_600)
    model = NumpyModel(s)
    for rows, stims in script(1_600, 90, seed=2):
        model.step(rows, stims)
    assert not np.array_equal(model.moods(), want[-1])
