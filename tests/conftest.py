"""Shared pytest fixtures: a seeded generator and the repository root."""

from pathlib import Path

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh, fixed-seed generator for each test (STYLE.md §6: no global seeding)."""
    return np.random.default_rng(12345)


@pytest.fixture
def repo_root() -> Path:
    """The repository root (the directory holding pyproject.toml)."""
    return Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def shen_setup():
    """The seed 001 scenario (7-PD receiver, 48 LEDs) as a pose problem with its truth."""
    from coordinator.pose_problem import pose_setup
    from coordinator.scenario import load_scenario

    return pose_setup(load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "shen2020.toml"))


@pytest.fixture(scope="session")
def zhou_setup():
    """The seed 002 scenario (one PD, 81 LEDs) as a pose problem with its truth."""
    from coordinator.pose_problem import pose_setup
    from coordinator.scenario import load_scenario

    return pose_setup(load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "zhou2018.toml"))


@pytest.fixture
def thesis(repo_root):
    """The default scenario (thesis Fig. 5.2 network, P_c = P_v = 1 W, Gaussian sigma 1.336e-8 W)."""
    from coordinator.scenario import load_scenario

    return load_scenario(repo_root / "scenarios" / "keskin2018.toml")


@pytest.fixture
def at_power(thesis):
    """Builder at_power(power_w, noise="gaussian"): the thesis scenario at that ceiling power."""

    def make(power_w: float, noise: str = "gaussian"):
        return thesis.with_overrides({"anchors.*.power_w": power_w, "noise.model": noise})

    return make
