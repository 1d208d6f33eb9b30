"""Gauss-Newton on SO(3) x R^3 (Shen, Li, Steendam 2020, eqs. 11 and 15, after Taylor & Kriegman).

Runs ``manifold_ls.gauss_newton`` from the DLT and from {b/2, I} (and the yaw starts of
``spo_starts``) and keeps the best end per trial. [default] alpha = 1 halved until the cost decreases
(``halvings = 20``); ``halvings = 0`` is the paper's literal alpha = 1, which diverges often. No
box constraint (the paper attributes GN's outliers outside the room to this).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anchors.estimators.base import EstimateResult, PoseEstimator, PoseProblem
from anchors.estimators.constraints import Interval
from anchors.estimators.spo.manifold_ls import gauss_newton
from anchors.estimators.pose_result import flag_degenerate, pose_result
from anchors.estimators.spo.starts import keep_better, starts

__all__ = ["SpoGaussNewton"]


@dataclass(frozen=True, kw_only=True)
class SpoGaussNewton(PoseEstimator):
    """Joint position and rotation by Gauss-Newton with backtracking.

    Parameters
    ----------
    max_iterations : iteration cap (30).
    tol : stop when ||Delta|| < tol (1e-10).
    halvings : backtracking halvings of alpha (20); 0 for the pure alpha = 1 step.
    yaw_starts : centre starts {b/2, R_z(2 pi k / n)} beside the DLT (1: the paper's {b/2, I}).
    record_history : keep per-iteration positions and rotations.
    """

    max_iterations: int = 30
    tol: float = 1e-10
    halvings: int = 20
    yaw_starts: int = 2

    PARAMETER_CONSTRAINTS = {
        "max_iterations": Interval(int, 1, None),
        "tol": Interval(float, 0, None),
        "halvings": Interval(int, 0, None),
        "yaw_starts": Interval(int, 1, None),
    }

    def _estimate(self, y: np.ndarray, problem: PoseProblem, *, rng: np.random.Generator) -> EstimateResult:
        r0, R0, yy = starts(y, problem, self.yaw_starts)
        p = gauss_newton(problem, yy, r0, R0, max_iterations=self.max_iterations, tol=self.tol,
                         halvings=self.halvings, record_history=self.record_history)
        n = len(y)
        r, R, f, it, st = keep_better(p.cost, n, p.r, p.R, p.cost, p.iterations, p.status)
        hist = keep_better(p.cost, n, p.r_history, p.R_history, axis=1) if self.record_history else (None, None)
        return pose_result(r, R, cost=f, iterations=it, status=flag_degenerate(st, problem, y, 6),
                           r_history=hist[0], R_history=hist[1])
