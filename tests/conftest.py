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
