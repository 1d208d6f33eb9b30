"""The position-only RSS baseline BAS of Shen, Li, Steendam 2020 (their ref. 20, Sahin et al. 2015).

Newton-Raphson (Gauss-Newton with backtracking) on r alone with the receiver assumed to point
straight up, R = I, started at the room centre; its orientation error is the rotation of R itself.
The same estimator with 50 iterations is the NRP baseline of Zhou et al. 2018 (``newton``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anchors.estimators.base import EstimateResult, PoseEstimator, PoseProblem
from anchors.estimators.constraints import Interval
from anchors.estimators.spo.manifold_ls import gauss_newton
from anchors.estimators.pose_result import flag_degenerate, pose_result
from anchors.estimators.spo.dlt import centre_start

__all__ = ["SpoBaseline", "NewtonRaphson"]


@dataclass(frozen=True, kw_only=True)
class SpoBaseline(PoseEstimator):
    """Position-only Gauss-Newton with R fixed to I.

    Parameters
    ----------
    max_iterations : iteration cap (30 in Shen et al. 2020; the NRP of Zhou et al. 2018 uses 50).
    tol : stop when ||Delta|| < tol.
    record_history : keep per-iteration positions.
    """

    max_iterations: int = 30
    tol: float = 1e-10

    PARAMETER_CONSTRAINTS = {"max_iterations": Interval(int, 1, None), "tol": Interval(float, 0, None)}

    def _estimate(self, y: np.ndarray, problem: PoseProblem, *, rng: np.random.Generator) -> EstimateResult:
        r0, R0 = centre_start(problem, len(y))
        p = gauss_newton(problem, y, r0, R0, columns=3, max_iterations=self.max_iterations, tol=self.tol,
                         record_history=self.record_history)
        return pose_result(p.r, p.R, cost=p.cost, iterations=p.iterations,
                           status=flag_degenerate(p.status, problem, y, 3), r_history=p.r_history,
                           R_history=p.R_history)


@dataclass(frozen=True, kw_only=True)
class NewtonRaphson(SpoBaseline):
    """The NRP baseline [9] of Zhou et al. 2018: the same position-only Gauss-Newton, u = e_z, 50 iterations."""

    max_iterations: int = 50
