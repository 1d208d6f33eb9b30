"""Scenario files: the TOML schema, its checks, loading and ``--set`` overrides, the synthetic
grid generator, and a unit seen as a single-receiver pose problem."""
