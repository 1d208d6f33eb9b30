"""The starts of the Shen, Li, Steendam 2020 iterations (Sec. IV): the DLT and {b/2, R}; the best end wins.

The paper always adds {b/2, I} "to ensure convergence to the global optimum" and runs from both
[default: the result with the smaller cost is kept]. The DLT is coarse at the paper's SNRs (median
2.3 m at 20 dB), so a receiver whose yaw is far from I can end in the local minimum
of a yaw flip (the 6-PD ring is symmetric under yaw by multiples of 60 deg; we measured a 172 deg
outlier at theta_r ~ 110 deg). [choice] ``yaw_starts = n`` spreads the centre start over the yaws
2 pi k / n; n = 1 is the paper's literal {b/2, I}, the default n = 2 adds {b/2, R_z(pi)}.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from anchors.estimators.base import PoseProblem
from anchors.estimators.spo.dlt import SpoDlt, centre_start

__all__ = ["starts", "keep_better"]


def starts(y: np.ndarray, problem: PoseProblem, yaw_starts: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Starts ((1 + yaw_starts) trials, 3), (..., 3, 3) stacked [DLT; centre yaw 0; ...] and y to match."""
    r_dlt, R_dlt, _ = SpoDlt.solve(y, problem)
    r_c, _ = centre_start(problem, len(y))
    yaws = Rotation.from_rotvec(np.outer(2 * np.pi * np.arange(yaw_starts) / yaw_starts, [0.0, 0.0, 1.0])).as_matrix()
    rs = [r_dlt] + [r_c] * yaw_starts
    Rs = [R_dlt] + [np.broadcast_to(Y, R_dlt.shape) for Y in yaws]
    return np.concatenate(rs), np.concatenate(Rs), np.concatenate([y] * (1 + yaw_starts))


def keep_better(cost: np.ndarray, trials: int, *arrays: np.ndarray, axis: int = 0) -> list[np.ndarray]:
    """Per trial, the block (one per start) of each stacked array with the smallest cost.

    arrays are stacked along ``axis`` as [start 0 trials; start 1 trials; ...]; cost is (starts * trials,).
    """
    best = np.argmin(cost.reshape(-1, trials), axis=0)  # (trials,) index of the winning start
    out = []
    for a in arrays:
        a = np.moveaxis(a, axis, 0)
        blocks = a.reshape(-1, trials, *a.shape[1:])
        out.append(np.moveaxis(blocks[best, np.arange(trials)], 0, axis))
    return out
