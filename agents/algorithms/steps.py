"""The cooperative step functions by name, and the step sizes lambda^(0) they start from."""

from __future__ import annotations

import numpy as np

from agents.algorithms.ccgp import ccgp_step
from agents.algorithms.csgp import csgp_step

__all__ = ["STEPS", "initial_step_sizes"]

STEPS = {"csgp": csgp_step, "ccgp": ccgp_step}  # Alg. 5 and Alg. 4 of Keskin 2018, Sec. 5.4


def initial_step_sizes(algorithm: str, trials: int, units: int, lambda0: float) -> np.ndarray:
    """lambda^(0) for every unit: one per unit for CSGP, a (nc, c) pair for CCGP."""
    shape = (trials, units) if algorithm == "csgp" else (trials, units, 2)
    return np.full(shape, float(lambda0))
