"""Benchmark suites of ``vlpnet bench``: each prints a rich table and returns its figures.

A suite is a module in this package with ``run(console, *, trials, quick) -> dict`` (trials: the
batch sizes asked for on the command line, or None for the suite's defaults; quick: a small
version that finishes in seconds). Its keys go flat into ``vlpnet bench --json``, so a suite
prefixes them with what they measure (``csgp_...``, ``runtime_...``). Figures are printed,
never asserted: tests only check that a suite runs and writes its keys.
"""

from __future__ import annotations

from benchmarks import engine_bench, playback_bench, runtime_bench

__all__ = ["SUITES"]

SUITES = {"engine": engine_bench.run, "runtime": runtime_bench.run, "playback": playback_bench.suite}
