"""The position-only RSS baseline BAS of seed 001 (ref. 20, Sahin et al. 2015; spec §4.4).

Newton-Raphson (Gauss-Newton with backtracking) on r alone with the receiver assumed to point
straight up, R = I, started at the room centre; its orientation error is the rotation of R itself.
The same estimator with 50 iterations is the NRP baseline of seed 002 (``newton``).
"""

from __future__ import annotations

import numpy as np

from anchors.estimators.base import EstimateResult, PoseEstimator, PoseProblem
from anchors.estimators.manifold_ls import gauss_newton
from anchors.estimators.pose_result import flag_degenerate, pose_result
from anchors.estimators.spo_dlt import centre_start

__all__ = ["SpoBaseline", "NewtonRaphson"]


class SpoBaseline(PoseEstimator):
    """Position-only Gauss-Newton with R fixed to I.

    Parameters
    ----------
    max_iterations : iteration cap (30 for seed 001; seed 002's NRP uses 50).
    tol : stop when ||Delta|| < tol.
    record_history : keep per-iteration positions.
    """

    def __init__(self, *, max_iterations: int = 30, tol: float = 1e-10, record_history: bool = False) -> None:
        self.max_iterations = max_iterations
        self.tol = tol
        self.record_history = record_history

    def _estimate(self, y: np.ndarray, problem: PoseProblem, *, rng: np.random.Generator) -> EstimateResult:
        r0, R0 = centre_start(problem, len(y))
        p = gauss_newton(problem, y, r0, R0, columns=3, max_iterations=self.max_iterations, tol=self.tol,
                         record_history=self.record_history)
        return pose_result(p.r, p.R, cost=p.cost, iterations=p.iterations,
                           status=flag_degenerate(p.status, problem, y, 3), r_history=p.r_history,
                           R_history=p.R_history)


class NewtonRaphson(SpoBaseline):
    """Seed 002's NRP baseline [9]: the same position-only Gauss-Newton, u = e_z, 50 iterations."""

    def __init__(self, *, max_iterations: int = 50, tol: float = 1e-10, record_history: bool = False) -> None:
        super().__init__(max_iterations=max_iterations, tol=tol, record_history=record_history)
