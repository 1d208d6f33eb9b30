"""Fixtures for the agents specification tests (the thesis network itself is in tests/conftest.py)."""

import numpy as np
import pytest


@pytest.fixture
def init_2d() -> np.ndarray:
    """(units, 2) m start of every run: the closest connected ceiling LED, (1, 1) and (9, 9) (spec §4.4)."""
    return np.array([[1.0, 1.0], [9.0, 9.0]])
