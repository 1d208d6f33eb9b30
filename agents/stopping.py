"""The stopping rule of every iterative estimator: sum_j ||x_j^(n+1) - x_j^(n)||^2 < delta.

Keskin 2018, Sec. 5.5 (the rule behind eq. 5.103's residual): an iteration stops once the squared
step summed over the units falls below delta [m^2]. The batched engine, the csgp-ml refinement,
the distributed collector and each agent's idle test all decide with these two functions.
"""

from __future__ import annotations

import numpy as np

__all__ = ["squared_step", "delta_reached"]


def squared_step(x_new: np.ndarray, x_old: np.ndarray) -> np.ndarray:
    """sum_j ||x_j^(n+1) - x_j^(n)||^2 over the last two axes: (..., units, dim) -> (...,) m^2."""
    return np.sum((np.asarray(x_new) - np.asarray(x_old)) ** 2, axis=(-2, -1))


def delta_reached(step_sq: np.ndarray | float, delta: float) -> np.ndarray | bool:
    """True where the squared step is below delta (strictly, as the thesis's rule reads)."""
    return np.asarray(step_sq) < delta
