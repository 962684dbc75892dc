"""Shared fixtures.

GL fixtures live in tests/viewer/conftest.py; contexts come from sim.viewer.context.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# ../shared/data/real beside the checkout; CROWDFACE_REAL_DATA points elsewhere.
REAL_DATA = Path(os.environ.get("CROWDFACE_REAL_DATA", ROOT.parent / "shared" / "data" / "real"))


@pytest.fixture(scope="session")
def real_data() -> Path:
    """The folder of real tracker outputs, or skip when it is absent."""
    if not REAL_DATA.is_dir():
        pytest.skip(f"real landmark data not found at {REAL_DATA}")
    return REAL_DATA


@pytest.fixture(scope="session")
def builtin_graphs(tmp_path_factory):
    """The ``builtin`` graphs at 90% compression, built once per session (cached)."""
    from fakes import graph_cache

    from sim.motion.cache import graphs_for

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CROWDFACE_CACHE", str(graph_cache(tmp_path_factory)))
        yield graphs_for("builtin", compression=0.9)
