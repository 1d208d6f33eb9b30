"""The scenario files shipped in the repository's ``scenarios/`` folder, found from one place."""

from __future__ import annotations

from pathlib import Path

__all__ = ["SCENARIOS_DIR", "DEFAULT_SCENARIO"]

SCENARIOS_DIR = Path(__file__).resolve().parents[2] / "scenarios"
DEFAULT_SCENARIO = SCENARIOS_DIR / "keskin2018.toml"  # the network of Keskin 2018, Fig. 5.2
