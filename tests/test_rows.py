"""Row blocks: who each row is, with nothing kept per crowd member."""

from __future__ import annotations

import numpy as np
import pytest

from sim.names import crowd_member_name
from sim.rows import ByRow, PerBlock, RowBlock, Rows, Sparse


@pytest.fixture
def rows() -> Rows:
    return Rows(
        [
            RowBlock(0, 1, "bob", None, "m"),
            RowBlock(1, 2, "alice", None, "m"),
            RowBlock(2, 1202, "mob", "mob", "m", {"bob": np.ones(2)}),
            RowBlock(1202, 1204, "few", "few", "n"),
        ]
    )


def test_names_are_the_member_rule_and_made_when_read(rows):
    want = ["bob", "alice"]
    want += [crowd_member_name("mob", i, 1200) for i in range(1200)]
    want += [crowd_member_name("few", i, 2) for i in range(2)]
    names = rows.names
    assert len(names) == 1204 and list(names) == want and names == want
    assert [names[i] for i in (0, 1, 2, 1201, 1203, -1)] == [
        "bob",
        "alice",
        "mob-0001",
        "mob-1200",
        "few-002",
        "few-002",
    ]
    assert names[1:4] == want[1:4]
    assert np.array_equal(np.array(names, dtype=str), np.array(want, dtype=str))
    with pytest.raises(IndexError):
        names[1204]


def test_lookups_by_name_accept_only_the_worlds_names(rows):
    for row, name in enumerate(rows.names):
        assert rows.row_of(name) == row
    for bad in ("mob-001", "mob-1201", "mob-0000", "mob--001", "mob-0x01", "nobody", "few-3"):
        with pytest.raises(KeyError):
            rows.row_of(bad)
        assert rows.names.index(bad) == -1 and bad not in rows.names
    assert list(rows.crowd_rows("few")) == [1202, 1203]
    assert rows.crowd_rows("bob").size == 0 and rows.crowd_rows("nope").size == 0


def test_per_row_values_come_from_the_blocks(rows):
    assert rows.crowd_of() == ["", ""] + ["mob"] * 1200 + ["few"] * 2
    assert np.array_equal(rows.crowd_names(), np.array(rows.crowd_of()))
    ids = rows.per_row([0, 1, 2, 3], np.int16)
    assert ids.dtype == np.int16 and list(np.bincount(ids)) == [1, 1, 1200, 2]
    aff = PerBlock(rows, [b.affection for b in rows.blocks])
    assert aff[5] is aff[1000] is rows.blocks[2].affection and aff[0] == {}
    assert list(aff) == [aff[r] for r in range(rows.n)]
    made = []
    kept = Sparse(rows.n, lambda r: made.append(r) or {"row": r})
    assert kept[7] is kept[7] and made == [7]  # made once, then kept
    assert ByRow(rows.n, lambda r: r * 2)[600] == 1200
    for seq in (kept, ByRow(rows.n, int), aff):
        with pytest.raises(IndexError):
            seq[rows.n]


def test_event_targets_name_characters_members_and_crowds():
    from pathlib import Path

    from sim.assembly import event_targets
    from sim.layout import layout_rows
    from sim.scene import load_scene
    from sim.scene.schema import EventSpec, Target

    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "plaza.yaml")
    names = ("carl", "townsfolk-007", "townsfolk", "alice")
    scene.events = [EventSpec(0.0, "gift", Target(names=names), source="townsfolk-200")]
    layout = layout_rows(scene, np.random.default_rng(0))
    (rows,), (source,) = event_targets(scene, layout)
    assert rows.dtype == np.int64 and list(rows) == [0, 2, *range(5, 205)]
    assert source == 204 and layout.names[11] == "townsfolk-007"
