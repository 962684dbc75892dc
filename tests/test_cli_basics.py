"""The CLI as a user meets it: through a subprocess."""

from __future__ import annotations

import subprocess
import sys


def crowdface(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sim", *args], capture_output=True, text=True)


def test_help_lists_commands():
    r = crowdface("--help")
    assert r.returncode == 0
    assert "bench" in r.stdout


def test_unknown_command_is_one_line_exit_2():
    r = crowdface("frobnicate")
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
