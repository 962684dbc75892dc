"""choose_actions (the stimulus system's batch) chooses as choose_action row by row."""

from __future__ import annotations

import numpy as np
from test_choose import MAP, mindmap

from sim.behaviour.choose import ActionChoice, choose_action, choose_actions

CALM = (
    MAP.replace("fuzziness: 0.05", "fuzziness: 0.0")
    .replace("gasp:", "sob:")
    .replace("emotion: surprise, weight: 0.5, then: smile", "emotion: sadness, weight: 0.4")
)


def test_batch_equals_row_by_row_with_the_same_draws():
    maps = [mindmap(), mindmap(CALM)]  # fuzzy ties (smile/grin) and none
    codes = [{}, {}]
    for mid, mm in enumerate(maps):
        for name in mm.actions:
            codes[mid][name] = 10 * mid + len(codes[mid])
    choices = [ActionChoice(mm, codes[mid]) for mid, mm in enumerate(maps)]
    data = np.random.default_rng(5)
    moods = data.random((400, 3)).astype(np.float32)
    moods[::7] = (0.32, 0.1, 0.1)  # happiness inside the smile/grin tie: drawn
    mids = data.integers(0, 2, 400)
    got = choose_actions(choices, mids, moods, np.random.default_rng(9))
    rng = np.random.default_rng(9)
    want = []
    for mid, mood in zip(mids.tolist(), moods, strict=True):
        action = choose_action(maps[mid], mood, rng, maps[mid].params.fuzziness)
        want.append(-1 if action is None else codes[mid][action.name])
    assert (got == -1).any() and len(set(got.tolist())) > 3
    np.testing.assert_array_equal(got, np.array(want, np.int32))
