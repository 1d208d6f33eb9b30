"""Fixtures of the agents tests: the thesis network (scenarios/keskin2018.toml) at a chosen power."""

from __future__ import annotations

import pytest

from coordinator.scenario import Scenario, load_scenario


@pytest.fixture
def thesis(repo_root) -> Scenario:
    """The default scenario (thesis Fig. 5.2 network, P_c = P_v = 1 W, Gaussian sigma 1.336e-8 W)."""
    return load_scenario(repo_root / "scenarios" / "keskin2018.toml")


@pytest.fixture
def at_power(thesis):
    """thesis at ceiling power p (W), optionally with another noise model."""

    def make(power_w: float, noise: str = "gaussian") -> Scenario:
        return thesis.with_overrides({"anchors.*.power_w": power_w, "noise.model": noise})

    return make
