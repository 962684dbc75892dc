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


def test_an_error_keeps_its_parameter_apart_from_its_location():
    from sim.errors import SynthesisError

    e = SynthesisError("unknown label 'joy'", param="label")
    assert (e.where, e.param, str(e)) == (None, "label", "label: unknown label 'joy'")
    at = e.at_flag("--to")
    assert type(at) is SynthesisError and at.param == "label" and at.where == "--to"
    assert str(at) == "--to: unknown label 'joy'"
