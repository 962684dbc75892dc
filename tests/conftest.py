"""Shared fixtures. GL contexts are created only in tests/gl_fixtures.py (see there)."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REAL_DATA = ROOT.parent / "shared" / "data" / "real"


@pytest.fixture(scope="session")
def real_data() -> Path:
    """The folder of real tracker outputs, or skip when it is absent."""
    if not REAL_DATA.is_dir():
        pytest.skip(f"real landmark data not found at {REAL_DATA}")
    return REAL_DATA
