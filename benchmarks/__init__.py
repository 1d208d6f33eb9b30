"""Benchmark suites of ``vlpnet bench``: each prints a rich table and returns its figures.

A suite is a function ``(console, *, trials, quick) -> dict`` registered under the entry-point
group ``vlpnet.bench`` in pyproject.toml, so the command line finds it without importing this
package until a suite runs. trials: the batch sizes asked for on the command line, or None for
the suite's defaults; quick: a small version that finishes in seconds. Its keys go flat into ``vlpnet bench --json``, so a suite
prefixes them with what they measure (``csgp_...``, ``runtime_...``). Figures are printed,
never asserted: tests only check that a suite runs and writes its keys.
"""
