"""Benchmarks for ``crowdface bench``: they print tables; they are not tests."""
