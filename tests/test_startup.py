"""Start-up cost of the ``crowdface`` command: heavy modules load only where used.

Each check runs in a fresh interpreter (this test process has imported everything)
and looks at ``sys.modules``; no timings here (those are measured, not asserted).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

#: Modules of ~0.1-1 s each that no parser, help text or database summary needs.
HEAVY = ("scipy.signal", "scipy.sparse", "moderngl", "glfw", "tqdm")


def loaded_after(code: str, heavy: tuple[str, ...] = HEAVY) -> set[str]:
    """The modules of ``heavy`` (or below them) that ``code`` leaves in ``sys.modules``."""
    probe = (
        f"{code}\nimport json, sys\n"
        f"print(json.dumps(sorted(m for m in sys.modules if m.startswith({heavy!r}))))"
    )
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return set(json.loads(r.stdout.strip().splitlines()[-1]))


def test_building_the_parser_loads_nothing_heavy():
    assert loaded_after("import sim.cli; sim.cli.build_parser()") == set()


def test_db_info_loads_nothing_heavy():
    code = (
        "import contextlib, io, sim.cli\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert sim.cli.main(['db', 'info']) == 0"
    )
    assert loaded_after(code) == set()


@pytest.mark.parametrize(
    "module, heavy",
    [
        ("sim.data.prepare", {"scipy.signal"}),  # savgol_filter: only when preparing
        ("sim.data.sigmoid", {"scipy.signal", "scipy.sparse"}),
        ("sim.motion.cache", {"scipy.signal", "scipy.sparse"}),  # the builder: on first use
        ("sim.commands.graph", {"scipy.signal", "scipy.sparse"}),
        ("sim.commands.db", {"scipy.signal", "scipy.sparse"}),
    ],
)
def test_importing_loads_no_heavy_module(module, heavy):
    assert not loaded_after(f"import {module}") & heavy


def test_the_graph_cache_needs_no_numpy_on_import():
    # sim.commands.graph imports it at start-up to install the build bar.
    assert loaded_after("import sim.motion.cache", ("numpy", "scipy")) == set()


def test_the_lazy_modules_still_work():
    """The probe sees a heavy module when one is used (so the checks above can fail)."""
    code = (
        "from sim.data.builtin import generate\n"
        "from sim.data.prepare import prepare\n"
        "prepare(generate())"
    )
    assert "scipy.signal" in loaded_after(code)
