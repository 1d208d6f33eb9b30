"""The two starts of seed 001 (spec §4.3 step 7): the DLT and {b/2, I}; the better end wins.

The paper always adds {b/2, I} "to ensure convergence to the global optimum"; [default] the
iterative method runs from both and each trial keeps the result with the smaller cost.
"""

from __future__ import annotations

import numpy as np

from anchors.estimators.base import PoseProblem
from anchors.estimators.spo_dlt import SpoDlt, centre_start

__all__ = ["two_starts", "keep_better"]


def two_starts(y: np.ndarray, problem: PoseProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Starts (2 trials, 3), (2 trials, 3, 3) stacked [DLT; centre] and y repeated to match."""
    r_dlt, R_dlt, _ = SpoDlt.solve(y, problem)
    r_c, R_c = centre_start(problem, len(y))
    return np.concatenate([r_dlt, r_c]), np.concatenate([R_dlt, R_c]), np.concatenate([y, y])


def keep_better(cost: np.ndarray, *arrays: np.ndarray, axis: int = 0) -> list[np.ndarray]:
    """Per trial, the half (DLT or centre) of each stacked array with the smaller cost.

    arrays are stacked along ``axis`` as [DLT trials; centre trials]; cost is (2 trials,).
    """
    trials = len(cost) // 2
    second = cost[trials:] < cost[:trials]
    out = []
    for a in arrays:
        a = np.moveaxis(a, axis, 0)
        pick = second.reshape(-1, *([1] * (a.ndim - 1)))
        out.append(np.moveaxis(np.where(pick, a[trials:], a[:trials]), 0, axis))
    return out
