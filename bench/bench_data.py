"""Benchmarks of this area (none yet)."""

from __future__ import annotations

from bench.core import Bench

BENCHMARKS: list[Bench] = []
